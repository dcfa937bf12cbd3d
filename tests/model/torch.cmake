# libtorch parity of the whole GMAP network (test oracle only: tests/model/torch_gmap.hpp holds
# the libtorch re-implementation, shared with benchmarks/model). Built only with
# -DGMAP_WITH_TORCH=ON and libtorch found; skipped cleanly otherwise.
if(GMAP_WITH_TORCH)
  find_package(Torch QUIET)
  if(Torch_FOUND OR TORCH_FOUND)
    gmap_add_test(test_model_torch_parity torch_parity.cpp LIBS ${TORCH_LIBRARIES})
    target_compile_options(test_model_torch_parity PRIVATE -Wno-unused-parameter)
  else()
    gmap_optional_missing("libtorch not found; model libtorch parity test skipped")
  endif()
endif()
