# Tests of the parameter-set tools of nn/ (optimizer, schedule, clipping, init, state_dict,
# training state): one executable per header, test_nn_<stem>. Included by tests/nn/CMakeLists.txt.
file(GLOB _gmap_nn_optim_tests CONFIGURE_DEPENDS
  ${CMAKE_CURRENT_SOURCE_DIR}/optim*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/init*.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/state_dict*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/training_state*.cpp)
list(FILTER _gmap_nn_optim_tests EXCLUDE REGEX "optim_torch\\.cpp$")
foreach(src ${_gmap_nn_optim_tests})
  get_filename_component(stem ${src} NAME_WE)
  gmap_add_test(test_nn_${stem} ${src})
endforeach()

# libtorch parity of AdamW / clipping and loading a safetensors file written from libtorch
# tensors (one TU: libtorch headers compile slowly).
if(GMAP_WITH_TORCH AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/optim_torch.cpp)
  if(NOT (Torch_FOUND OR TORCH_FOUND))
    find_package(Torch QUIET)
  endif()
  if(Torch_FOUND OR TORCH_FOUND)
    gmap_add_test(test_nn_optim_torch optim_torch.cpp LIBS ${TORCH_LIBRARIES})
    target_include_directories(test_nn_optim_torch PRIVATE ${PROJECT_SOURCE_DIR}/tools)
    target_compile_options(test_nn_optim_torch PRIVATE -Wno-unused-parameter)
  else()
    gmap_optional_missing("libtorch not found; AdamW/safetensors libtorch parity test skipped")
  endif()
endif()

# tools/torch_safetensors/export_state_dict: a python-free producer of libtorch-written
# safetensors files (not part of `all`; build it with --target gmap_export_state_dict).
if(GMAP_WITH_TORCH AND (Torch_FOUND OR TORCH_FOUND))
  add_executable(gmap_export_state_dict EXCLUDE_FROM_ALL
    ${PROJECT_SOURCE_DIR}/tools/torch_safetensors/export_state_dict.cpp)
  target_include_directories(gmap_export_state_dict PRIVATE ${PROJECT_SOURCE_DIR}/tools)
  target_link_libraries(gmap_export_state_dict PRIVATE ${TORCH_LIBRARIES})
endif()
