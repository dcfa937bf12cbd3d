# pipeline/ tests: part selection needs Eigen only; the pipeline itself needs FCL (gmap::collision).
gmap_add_test(test_pipeline_part_selection part_selection.cpp)
if(TARGET gmap::collision)
  gmap_add_test(test_pipeline_pipeline pipeline.cpp LIBS gmap::collision)
  # GCC 12 reports a false -Warray-bounds inside Eigen's SSE loads of fixed 3-vectors of float.
  # FCL 0.7's libccd solver headers trip -Wmaybe-uninitialized for float.
  target_compile_options(test_pipeline_pipeline PRIVATE -Wno-array-bounds -Wno-maybe-uninitialized)
  gmap_add_test(test_pipeline_gmap_perception gmap_perception.cpp LIBS gmap::collision)
  target_compile_options(test_pipeline_gmap_perception PRIVATE -Wno-array-bounds
                         -Wno-maybe-uninitialized)
  gmap_add_test(test_pipeline_interaction_outcome interaction_outcome.cpp LIBS gmap::collision)
  target_compile_options(test_pipeline_interaction_outcome PRIVATE -Wno-array-bounds
                         -Wno-maybe-uninitialized)
  if(NOT GMAP_SANITIZED)  # replaces malloc to count allocations (see tests/geometry)
    gmap_add_test(test_pipeline_long_run long_run.cpp LIBS gmap::collision)
    target_compile_options(test_pipeline_long_run PRIVATE -Wno-array-bounds
                           -Wno-maybe-uninitialized)
  endif()
else()
  gmap_optional_missing("FCL not found; pipeline test skipped")
endif()
