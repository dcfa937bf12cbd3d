# model/ tests: the GMAP networks (one executable for the module tree and its gradients, one for
# the overfit test that must fail if learning is broken).
gmap_add_test(test_model_gmap gmap.cpp)
gmap_add_test(test_model_pretrain pretrain.cpp)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/overfit.cpp)
  gmap_add_test(test_model_overfit overfit.cpp)
endif()
file(GLOB _gmap_model_test_fragments ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${_gmap_model_test_fragments})
  include(${f})
endforeach()
