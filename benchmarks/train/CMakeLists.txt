# gmap-train's stages per sample (loader, Afford-Net labels, a training and an evaluation
# example of GMAP-Tiny) on a gmap-data dataset folder (datasets/procedural or $GMAP_BENCH_DATA).
if(TARGET gmap::collision)
  gmap_add_benchmark(bench_train train.cpp LIBS gmap::collision)
  target_include_directories(bench_train PRIVATE ${PROJECT_SOURCE_DIR}/apps/gmap_train)
  target_compile_options(bench_train PRIVATE -Wno-maybe-uninitialized -Wno-array-bounds)
endif()
