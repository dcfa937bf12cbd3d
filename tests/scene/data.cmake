# Scene data tests (generator, camera, ray casting, point-cloud samples), included by
# tests/scene/CMakeLists.txt. The Embree-based ones need gmap::embree.
gmap_add_test(test_scene_procedural_generator procedural_generator.cpp)
gmap_add_test(test_scene_depth_camera depth_camera.cpp)
if(TARGET gmap::embree)
  gmap_add_test(test_scene_raycast_embree raycast_embree.cpp LIBS gmap::embree)
  gmap_add_test(test_scene_point_cloud_sample point_cloud_sample.cpp LIBS gmap::embree)
endif()
