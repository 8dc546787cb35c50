add_library(canomap_generator
  src/blender_worker.cpp
  src/generate.cpp
  src/placement.cpp
  src/randomizer.cpp
  src/scene_config.cpp
  src/sensor_depth.cpp)
target_include_directories(canomap_generator PUBLIC include PRIVATE src)
target_link_libraries(canomap_generator
  PUBLIC canomap_core
  PRIVATE canomap_annotator CGAL::CGAL nlohmann_json::nlohmann_json TBB::tbb Threads::Threads)
target_compile_definitions(canomap_generator PRIVATE CANOMAP_SOURCE_SCENES_DIR="${PROJECT_SOURCE_DIR}/scenes")
