gmap_add_test(test_backend_gemm gemm.cpp)

# The AVX-512 GEMM is only compiled for targets that have it, and the default test flags do not
# ask for one: this variant builds the GEMM tests with -march=native so that the SIMD path runs.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native GMAP_CXX_ACCEPTS_MARCH_NATIVE)
if(GMAP_CXX_ACCEPTS_MARCH_NATIVE)
  foreach(t gemm attention)
    gmap_add_test(test_backend_${t}_native ${t}_native.cpp)
    # -Wno-*uninitialized: GCC 12 false positives inside its avx512fintrin.h (Eigen's kernels).
    target_compile_options(test_backend_${t}_native PRIVATE -march=native
                           -Wno-maybe-uninitialized -Wno-uninitialized)
  endforeach()
endif()
