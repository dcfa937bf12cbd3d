# nn/ layer tests: one executable per layer header, except that the parameter-free layers share
# two executables (elementwise: relu/gelu/softmax/dropout; pooling: max/mean pool, concat, gather)
# and mlp/transformer_block/transformer_encoder share one, to keep compile time down on 2 cores.
# Other engineers' nn tests register themselves in tests/nn/*.cmake fragments (e.g. optim.cmake),
# included below.
set(_gmap_nn_layer_tests linear layer_norm batch_norm elementwise pooling multi_head_attention
    transformer mini_pointnet)
foreach(t ${_gmap_nn_layer_tests})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${t}.cpp)
    gmap_add_test(test_nn_${t} ${t}.cpp)
  endif()
endforeach()

# libtorch parity (test oracle only); skipped cleanly when libtorch is absent.
if(GMAP_WITH_TORCH)
  find_package(Torch QUIET)
  if((Torch_FOUND OR TORCH_FOUND) AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/torch_parity.cpp)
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
