# Model examples (Eigen only).
gmap_add_example(08_gmap_network ${CMAKE_CURRENT_LIST_DIR}/08_gmap_network.cpp)
