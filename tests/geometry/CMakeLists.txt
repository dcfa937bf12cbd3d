# One test per geometry header (STYLE R10).
gmap_add_test(test_geometry_normalize normalize.cpp)
gmap_add_test(test_geometry_farthest_point_sampling farthest_point_sampling.cpp)
gmap_add_test(test_geometry_knn knn.cpp)
gmap_add_test(test_geometry_multi_scale_patches multi_scale_patches.cpp)
gmap_add_test(test_geometry_feature_propagation feature_propagation.cpp)
gmap_add_test(test_geometry_normal_estimation normal_estimation.cpp)
# steady_state.cpp replaces malloc to count allocations, which a sanitizer's own allocator
# forbids: it is left out of the sanitized builds (GMAP_SANITIZED, set by test_sanitizers.sh).
gmap_add_test(test_geometry_steady_state steady_state.cpp UNSANITIZED)
if(TARGET gmap::nanoflann)
  gmap_add_test(test_geometry_knn_nanoflann knn_nanoflann.cpp LIBS gmap::nanoflann)
endif()

# The same tests built for this CPU (-march=native): on an AVX-512 machine they exercise the
# AVX-512 kernels (knn_avx512.hpp, the propagation sums), which the portable build above never
# compiles. -ffp-contract=off keeps the oracles' dx·dx + dy·dy + dz·dz unfused, as the contract
# defines it.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native GMAP_HAS_MARCH_NATIVE)
if(GMAP_HAS_MARCH_NATIVE)
  foreach(t farthest_point_sampling knn feature_propagation multi_scale_patches normal_estimation
      steady_state)
    if(t STREQUAL "steady_state")
      gmap_add_test(test_geometry_${t}_native ${t}.cpp UNSANITIZED)
    else()
      gmap_add_test(test_geometry_${t}_native ${t}.cpp)
    endif()
    # GCC 12 + Eigen in AVX-512 report false -Wmaybe-uninitialized and -Warray-bounds.
    target_compile_options(test_geometry_${t}_native PRIVATE -march=native -ffp-contract=off
      -Wno-maybe-uninitialized -Wno-array-bounds)
  endforeach()
endif()
