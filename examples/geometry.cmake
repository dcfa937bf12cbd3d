# Geometry examples (included by examples/CMakeLists.txt; paths are relative to examples/).
gmap_add_example(01_fps_and_knn_grouping 01_fps_and_knn_grouping.cpp)
# The interim demo runs as a test too (it writes out/patch_centers.ply in the build folder).
# apps/ is configured after examples/, so test on the option rather than on the target.
if(GMAP_BUILD_APPS)
  add_test(NAME example_gmap_demo COMMAND gmap-demo --points 4096
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
