# Pipeline examples (need FCL: gmap::collision exists only when it was found).
if(TARGET gmap::collision)
  gmap_add_example(07_pipeline_with_your_perception
    ${CMAKE_CURRENT_LIST_DIR}/07_pipeline_with_your_perception.cpp LIBS gmap::collision)
endif()
# A depth PNG and its intrinsics through the API to a plan (renders its input with Embree).
if(TARGET gmap::collision AND TARGET gmap::embree AND TARGET gmap::stb)
  gmap_add_example(09_depth_image_to_plan ${CMAKE_CURRENT_LIST_DIR}/09_depth_image_to_plan.cpp
    LIBS gmap::collision gmap::embree gmap::stb)
endif()
