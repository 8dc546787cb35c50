# annotate: exact labels of rendered frames by ray casting (Embree), and the BOP and COCO writers.
add_library(canomap_annotator
  src/annotate.cpp
  src/annotate_dataset.cpp
  src/raycast.cpp)
target_include_directories(canomap_annotator PUBLIC include PRIVATE src)
target_link_libraries(canomap_annotator
  PUBLIC canomap_core
  PRIVATE embree nlohmann_json::nlohmann_json TBB::tbb Threads::Threads)
