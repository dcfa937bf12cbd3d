gmap_add_test(test_backend_gemm gemm.cpp)

# The AVX-512 GEMM is only compiled for targets that have it, and the default test flags do not
# ask for one: this variant builds the GEMM tests with -march=native so that the SIMD path runs.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native GMAP_CXX_ACCEPTS_MARCH_NATIVE)
# The attention kernels exist only in AVX-512: their native test is built only where this CPU
# has it (a binary that would hold no test must not pass as one that ran).
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS -march=native)
check_cxx_source_compiles("#ifndef __AVX512F__\n#error no AVX-512\n#endif\nint main() {}"
                          GMAP_NATIVE_HAS_AVX512)
unset(CMAKE_REQUIRED_FLAGS)
set(_gmap_native_tests gemm)
if(GMAP_NATIVE_HAS_AVX512)
  list(APPEND _gmap_native_tests attention)
else()
  message(STATUS "gmap: this CPU has no AVX-512; test_backend_attention_native (AVX-512 kernels "
                 "only) is not built")
endif()
if(GMAP_CXX_ACCEPTS_MARCH_NATIVE)
  foreach(t IN LISTS _gmap_native_tests)
    gmap_add_test(test_backend_${t}_native ${t}_native.cpp)
    # -Wno-*uninitialized: GCC 12 false positives inside its avx512fintrin.h (Eigen's kernels).
    target_compile_options(test_backend_${t}_native PRIVATE -march=native
                           -Wno-maybe-uninitialized -Wno-uninitialized)
  endforeach()
endif()
