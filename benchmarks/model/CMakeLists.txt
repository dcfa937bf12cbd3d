# The GMAP network: GMAP-B inference gmap vs libtorch (the libtorch re-implementation in
# tests/model/torch_gmap.hpp), per-stage GFLOP/s, GMAP-Tiny training steps. Needs libtorch-dev
# (-DGMAP_WITH_TORCH=ON); skipped without it.
if(GMAP_WITH_TORCH)
  find_package(Torch QUIET)
endif()
if(Torch_FOUND OR TORCH_FOUND)
  gmap_add_benchmark(bench_model model.cpp LIBS ${TORCH_LIBRARIES} benchmark::benchmark_main)
  target_include_directories(bench_model PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(bench_model PRIVATE -Wno-unused-parameter)
else()
  gmap_optional_missing("libtorch not found; bench_model skipped")
endif()
