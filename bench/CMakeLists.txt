# Benchmarks and measurement tools: built, never run by ctest (see bench/README.md).
add_executable(geodesic_accuracy geodesic_accuracy.cpp)
target_link_libraries(geodesic_accuracy PRIVATE canomap_annotator canomap_core CGAL::CGAL)
add_executable(prepare_bench prepare_bench.cpp)
target_link_libraries(prepare_bench PRIVATE canomap_annotator canomap_core)
