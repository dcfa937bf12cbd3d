# Pipeline benchmark: gmap::Pipeline::run on the demo's default object and view (needs the Embree
# camera and FCL).
if(TARGET gmap::embree AND TARGET gmap::collision)
  gmap_add_benchmark(bench_pipeline pipeline.cpp LIBS gmap::embree gmap::collision)
endif()
