# objects: the default object (a plush-turtle-like scan), made by code and tested.
add_library(canomap_objects src/turtle.cpp)
target_include_directories(canomap_objects PUBLIC include PRIVATE src)
target_link_libraries(canomap_objects PUBLIC canomap_core PRIVATE canomap_prepare nlohmann_json::nlohmann_json TBB::tbb)

# The default object's files, made on request (`make demo` builds this target; ~1 minute of alpha
# wrapping on 2 cores): build/objects/turtle/{turtle.obj,.mtl,.jpg, turtle.glb, parts.json}.
set(CANOMAP_TURTLE_DIR ${CMAKE_BINARY_DIR}/objects/turtle)
add_custom_command(
  OUTPUT ${CANOMAP_TURTLE_DIR}/turtle.glb ${CANOMAP_TURTLE_DIR}/turtle.obj ${CANOMAP_TURTLE_DIR}/parts.json
  COMMAND $<TARGET_FILE:canomap> turtle -o ${CANOMAP_TURTLE_DIR}
  DEPENDS canomap
  COMMENT "canomap turtle: the default object")
add_custom_target(default_object DEPENDS ${CANOMAP_TURTLE_DIR}/turtle.glb)
