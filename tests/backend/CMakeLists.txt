gmap_add_test(test_backend_gemm gemm.cpp)
