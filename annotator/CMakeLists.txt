add_library(canomap_annotator
  src/annotate.cpp
  src/annotate_dataset.cpp
  src/block_lanczos.cpp
  src/bundle.cpp
  src/frame.cpp
  src/geodesics.cpp
  src/laplacian.cpp
  src/lbo.cpp
  src/mesh_cleanup.cpp
  src/prepare.cpp
  src/raycast.cpp
  src/preview.cpp
  src/simplify.cpp
  src/symmetry.cpp)
target_include_directories(canomap_annotator PUBLIC include PRIVATE src)
target_link_libraries(canomap_annotator
  PUBLIC canomap_core
  PRIVATE CGAL::CGAL embree canomap_cholmod BLAS::BLAS LAPACK::LAPACK nlohmann_json::nlohmann_json TBB::tbb Threads::Threads)
