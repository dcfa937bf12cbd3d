# One test per metrics header (STYLE R10): tests/metrics/<header>.cpp.
gmap_add_test(test_metrics_segmentation_iou segmentation_iou.cpp)
gmap_add_test(test_metrics_joint_errors joint_errors.cpp)
# GCC 12 reports a false -Warray-bounds inside Eigen's SSE loads of fixed 3-vectors of float.
target_compile_options(test_metrics_joint_errors PRIVATE -Wno-array-bounds)
gmap_add_test(test_metrics_instance_iou instance_iou.cpp)
