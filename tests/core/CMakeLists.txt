gmap_add_test(test_core_error error.cpp)
gmap_add_test(test_core_tolerance tolerance.cpp)
gmap_add_test(test_core_parallel parallel.cpp)
