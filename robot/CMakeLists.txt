# robot: grasp frames (Eq. 1-2), strategies, hand-off, URScript, the table plane, and the MuJoCo
# physics check. Gripper profiles are data (robot/grippers/*.json), compiled in.
find_package(mujoco REQUIRED)  # libmujoco-dev (2.2.2)

file(GLOB GRIPPER_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/grippers/*.json)
set(GRIPPER_ENTRIES "")
foreach(f ${GRIPPER_FILES})
  get_filename_component(stem ${f} NAME_WE)
  file(READ ${f} text)
  string(APPEND GRIPPER_ENTRIES "    {\"${stem}\", R\"canomap_json(${text})canomap_json\"},\n")
endforeach()
configure_file(src/grippers.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/grippers.cpp @ONLY)

add_library(canomap_robot
  src/grasp.cpp
  src/simulate.cpp
  src/urscript.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/grippers.cpp)
target_include_directories(canomap_robot PUBLIC include PRIVATE src)
target_link_libraries(canomap_robot PUBLIC canomap_core PRIVATE mujoco::mujoco nlohmann_json::nlohmann_json)
