# nn examples (STYLE R15): built and run as tests.
gmap_add_example(02_layer_gradient_check 02_layer_gradient_check.cpp)
