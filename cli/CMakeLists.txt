add_executable(canomap main.cpp)
target_link_libraries(canomap PRIVATE canomap_inference canomap_trainer canomap_generator canomap_annotator canomap_core CLI11::CLI11)
