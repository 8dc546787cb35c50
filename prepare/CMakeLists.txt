# prepare: a scanned mesh -> an object bundle (clean-up, canonical frame, simplification, Laplacian,
# Laplace-Beltrami basis, heat geodesics, symmetry, preview).
add_library(canomap_prepare
  src/block_lanczos.cpp
  src/bundle.cpp
  src/frame.cpp
  src/geodesics.cpp
  src/laplacian.cpp
  src/lbo.cpp
  src/mesh_cleanup.cpp
  src/prepare.cpp
  src/preview.cpp
  src/simplify.cpp
  src/symmetry.cpp
  src/wrap.cpp)
target_include_directories(canomap_prepare PUBLIC include PRIVATE src)
target_link_libraries(canomap_prepare
  PUBLIC canomap_core
  PRIVATE CGAL::CGAL canomap_cholmod BLAS::BLAS LAPACK::LAPACK nlohmann_json::nlohmann_json TBB::tbb Threads::Threads)
