# Geometry examples (included by examples/CMakeLists.txt; paths are relative to examples/).
gmap_add_example(01_fps_and_knn_grouping 01_fps_and_knn_grouping.cpp)
gmap_add_example(05_multi_scale_patching 05_multi_scale_patching.cpp ARGS --points 4096)
