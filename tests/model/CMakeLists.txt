# model/ tests: the GMAP networks (one executable for the module tree and its gradients, one for
# the overfit test that must fail if learning is broken).
gmap_add_test(test_model_gmap gmap.cpp)
gmap_add_test(test_model_pretrain pretrain.cpp)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/overfit.cpp)
  gmap_add_test(test_model_overfit overfit.cpp)
endif()
file(GLOB _gmap_model_test_fragments ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${_gmap_model_test_fragments})
  include(${f})
endforeach()
# The shipped weights' regression guard: rendered samples need Embree. The bounds are the
# measures of the shipped step (data/weights/README.md) with a margin: storage furniture mIoU
# 0.419 and axis 70.7°, microwaves 0.960 and 7.3° (trunk at seg step 3231, session 11).
if(TARGET gmap::embree AND EXISTS ${PROJECT_SOURCE_DIR}/data/weights/gmap-tiny.safetensors)
  gmap_add_test(test_model_shipped_weights shipped_weights.cpp LIBS gmap::embree)
  target_compile_options(test_model_shipped_weights PRIVATE -Wno-array-bounds
                         -Wno-maybe-uninitialized)
  target_compile_definitions(test_model_shipped_weights PRIVATE
    GMAP_SHIPPED_MIN_MIOU_STORAGE=0.33 GMAP_SHIPPED_MAX_AXIS_STORAGE=80.0
    GMAP_SHIPPED_MIN_MIOU_MICROWAVE=0.85 GMAP_SHIPPED_MAX_AXIS_MICROWAVE=15.0)
endif()
