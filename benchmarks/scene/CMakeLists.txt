# Scene benchmarks: gmap-data generate throughput (8192-point clouds from 640×480 depth).
if(TARGET gmap::embree AND TARGET gmap::collision)
  gmap_add_benchmark(bench_scene_generate generate.cpp LIBS gmap::embree gmap::collision)
  target_include_directories(bench_scene_generate PRIVATE ${PROJECT_SOURCE_DIR}/apps/gmap_data)
endif()
