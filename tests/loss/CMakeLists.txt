# One test per loss/ header (tests/loss/<header>.cpp -> test_loss_<header>), and the libtorch
# parity of all of them (a test oracle only; needs GMAP_WITH_TORCH and Debian's libtorch-dev).
foreach(stem classification joint_axis min_of_n chamfer)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${stem}.cpp)
    gmap_add_test(test_loss_${stem} ${stem}.cpp)
    # GCC 12 reports a false -Warray-bounds inside Eigen's SSE loads of fixed 3-vectors of float.
    target_compile_options(test_loss_${stem} PRIVATE -Wno-array-bounds)
  endif()
endforeach()

if(GMAP_WITH_TORCH)
  find_package(Torch QUIET)
  if(Torch_FOUND OR TORCH_FOUND)
    gmap_add_test(test_loss_torch_parity torch_parity.cpp LIBS ${TORCH_LIBRARIES} UNSANITIZED)
    target_compile_options(test_loss_torch_parity PRIVATE -Wno-unused-parameter)
  else()
    gmap_optional_missing("libtorch not found; loss libtorch parity test skipped")
  endif()
endif()
