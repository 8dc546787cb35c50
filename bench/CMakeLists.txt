# Benchmarks and measurement tools: built, never run by ctest (see bench/README.md).
add_executable(geodesic_accuracy geodesic_accuracy.cpp)
target_link_libraries(geodesic_accuracy PRIVATE canomap_prepare canomap_core CGAL::CGAL)
add_executable(prepare_bench prepare_bench.cpp)
target_link_libraries(prepare_bench PRIVATE canomap_prepare canomap_core)
add_executable(raycast_bench raycast_bench.cpp)
target_link_libraries(raycast_bench PRIVATE canomap_annotator canomap_core embree)
# Debian's Embree needs ray masks set; Open3D 0.16 leaves them 0 and misses every ray. This shim,
# preloaded into the Open3D run of run_raycast_bench.py only, sets them (see bench/README.md).
add_library(embree_mask_shim SHARED embree_mask_shim.c)
target_link_libraries(embree_mask_shim PRIVATE ${CMAKE_DL_LIBS})
add_executable(matching_bench matching_bench.cpp)
target_link_libraries(matching_bench PRIVATE canomap_inference canomap_core BLAS::BLAS)
target_include_directories(matching_bench PRIVATE ${PROJECT_SOURCE_DIR}/inference/src)
add_executable(mesh_corpus mesh_corpus.cpp)
target_link_libraries(mesh_corpus PRIVATE canomap_prepare canomap_core)
# The fused embedding loss against libtorch's tensor ops (bench/README.md).
add_executable(loss_bench loss_bench.cpp)
target_link_libraries(loss_bench PRIVATE canomap_trainer ${TORCH_LIBRARIES})
target_include_directories(loss_bench PRIVATE ${PROJECT_SOURCE_DIR}/trainer/src)
target_include_directories(loss_bench SYSTEM PRIVATE ${TORCH_INCLUDE_DIRS})
