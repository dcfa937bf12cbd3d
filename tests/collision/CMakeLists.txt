# Collision tests (need FCL; gmap::collision exists only when FCL was found).
if(NOT TARGET gmap::collision)
  message(STATUS "gmap: FCL not found; collision tests skipped")
  return()
endif()
gmap_add_test(test_collision_gripper gripper.cpp LIBS gmap::collision)
gmap_add_test(test_collision_static_scene static_scene.cpp LIBS gmap::collision)
gmap_add_test(test_collision_plan_check plan_check.cpp LIBS gmap::collision)
gmap_add_test(test_collision_select_contact select_contact.cpp LIBS gmap::collision)
