# nn/ layer tests: one executable per layer header, except that the parameter-free layers share
# three executables (elementwise: relu/gelu/softmax/dropout; pooling: max/mean pool, concat,
# gather; model_ops: sigmoid, l2_normalize, rotation_6d, segment_mean, broadcast_rows, drop_path,
# propagation) and mlp/transformer_block/transformer_encoder share one, to keep compile time down
# on 2 cores.
# Other engineers' nn tests register themselves in tests/nn/*.cmake fragments (e.g. optim.cmake),
# included below.
set(_gmap_nn_layer_tests linear layer_norm batch_norm elementwise pooling multi_head_attention
    transformer mini_pointnet model_ops)
foreach(t ${_gmap_nn_layer_tests})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${t}.cpp)
    gmap_add_test(test_nn_${t} ${t}.cpp)
  endif()
endforeach()

# The same layer tests built with -march=native, so that the AVX-512 paths of backend::Cpu
# (packed GEMM, fused attention, vectorized GELU/LayerNorm) run under the same oracles; the
# default test flags select the portable Eigen paths.
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native GMAP_CXX_ACCEPTS_MARCH_NATIVE)
if(GMAP_CXX_ACCEPTS_MARCH_NATIVE)
  foreach(t linear layer_norm elementwise multi_head_attention transformer)
    gmap_add_test(test_nn_${t}_native ${t}.cpp)
    # -Wno-*uninitialized: GCC 12 false positives inside its avx512fintrin.h (Eigen's kernels).
    target_compile_options(test_nn_${t}_native PRIVATE -march=native -Wno-maybe-uninitialized
                           -Wno-uninitialized)
  endforeach()
endif()

# libtorch parity (test oracle only); skipped cleanly when libtorch is absent.
if(GMAP_WITH_TORCH)
  find_package(Torch QUIET)
  if((Torch_FOUND OR TORCH_FOUND) AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/torch_parity.cpp)
    gmap_add_test(test_nn_torch_parity torch_parity.cpp LIBS ${TORCH_LIBRARIES})
    target_compile_options(test_nn_torch_parity PRIVATE -Wno-unused-parameter)
    if(GMAP_CXX_ACCEPTS_MARCH_NATIVE)  # the AVX-512 GEMM, attention and GELU against libtorch
      gmap_add_test(test_nn_torch_parity_native torch_parity.cpp LIBS ${TORCH_LIBRARIES})
      target_compile_options(test_nn_torch_parity_native PRIVATE -Wno-unused-parameter
                             -march=native -Wno-maybe-uninitialized -Wno-uninitialized)
    endif()
  else()
    gmap_optional_missing("libtorch not found; nn libtorch parity tests skipped")
  endif()
endif()

file(GLOB _gmap_nn_test_fragments ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${_gmap_nn_test_fragments})
  include(${f})
endforeach()
