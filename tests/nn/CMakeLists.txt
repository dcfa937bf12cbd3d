# nn/ layer tests: one executable per header (STYLE R10). Other engineers' nn tests register
# themselves in tests/nn/*.cmake fragments (e.g. optim.cmake), included below.
set(_gmap_nn_layer_tests linear layer_norm batch_norm relu gelu softmax dropout max_pool
    mean_pool concat gather multi_head_attention mlp transformer_block transformer_encoder
    mini_pointnet)
foreach(t ${_gmap_nn_layer_tests})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${t}.cpp)
    gmap_add_test(test_nn_${t} ${t}.cpp)
  endif()
endforeach()

# libtorch parity (test oracle only); skipped cleanly when libtorch is absent.
if(GMAP_WITH_TORCH)
  find_package(Torch QUIET)
  if(Torch_FOUND OR TORCH_FOUND)
    gmap_add_test(test_nn_torch_parity torch_parity.cpp LIBS ${TORCH_LIBRARIES})
    target_compile_options(test_nn_torch_parity PRIVATE -Wno-unused-parameter)
  else()
    message(STATUS "gmap: libtorch not found; nn libtorch parity tests skipped")
  endif()
endif()

file(GLOB _gmap_nn_test_fragments ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${_gmap_nn_test_fragments})
  include(${f})
endforeach()
