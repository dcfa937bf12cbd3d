# Geometry benchmarks with their anchors in the same binary (nanoflann when installed, a plain
# classic FPS loop always; PCL and Open3D behind options that default OFF since Debian 12 here
# has neither installed).
option(GMAP_BENCH_PCL "Add PCL's FarthestPointSampling as an FPS anchor (needs libpcl-dev)" OFF)
option(GMAP_BENCH_OPEN3D "Add Open3D's FarthestPointDownSample as an FPS anchor (needs libopen3d-dev)" OFF)

set(_geo_libs)
if(TARGET gmap::nanoflann)
  list(APPEND _geo_libs gmap::nanoflann)
endif()
gmap_add_benchmark(bench_geometry geometry.cpp LIBS ${_geo_libs})
if(GMAP_BENCH_PCL)
  find_package(PCL REQUIRED COMPONENTS common filters)
  target_link_libraries(bench_geometry PRIVATE ${PCL_LIBRARIES})
  target_include_directories(bench_geometry PRIVATE ${PCL_INCLUDE_DIRS})
  target_compile_definitions(bench_geometry PRIVATE GMAP_BENCH_PCL=1)
endif()
if(GMAP_BENCH_OPEN3D)
  find_package(Open3D REQUIRED)
  target_link_libraries(bench_geometry PRIVATE Open3D::Open3D)
  target_compile_definitions(bench_geometry PRIVATE GMAP_BENCH_OPEN3D=1)
endif()
