# Collision examples (need FCL: gmap::collision exists only when it was found).
if(TARGET gmap::collision)
  gmap_add_example(04_collision_check ${CMAKE_CURRENT_LIST_DIR}/04_collision_check.cpp
    LIBS gmap::collision)
endif()
