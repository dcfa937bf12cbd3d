# Concurrency: gmap's entry points called from several user threads at once give the serial
# results. Labelled "concurrency": scripts/test_sanitizers.sh builds and runs them under TSan.
gmap_add_test(test_concurrency_thread_pool thread_pool.cpp LABELS concurrency)
gmap_add_test(test_concurrency_geometry geometry.cpp LABELS concurrency)
if(TARGET gmap::collision)
  gmap_add_test(test_concurrency_pipeline pipeline.cpp LIBS gmap::collision LABELS concurrency)
  target_compile_options(test_concurrency_pipeline PRIVATE -Wno-array-bounds
                         -Wno-maybe-uninitialized)
endif()
