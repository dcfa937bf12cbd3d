if(NOT TARGET gmap::collision)
  return()
endif()
gmap_add_benchmark(bench_collision_plan_check plan_check.cpp LIBS gmap::collision)
