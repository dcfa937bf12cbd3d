# Pipeline examples (need FCL: gmap::collision exists only when it was found).
if(TARGET gmap::collision)
  gmap_add_example(07_pipeline_with_your_perception
    ${CMAKE_CURRENT_LIST_DIR}/07_pipeline_with_your_perception.cpp LIBS gmap::collision)
endif()
