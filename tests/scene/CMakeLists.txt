# Scene tests: one executable per header (STYLE R10). Loader tests link gmap::tinyobjloader when
# it exists; without it they exercise the built-in OBJ reader.
set(_gmap_scene_obj_libs "")
if(TARGET gmap::tinyobjloader)
  set(_gmap_scene_obj_libs gmap::tinyobjloader)
endif()

gmap_add_test(test_scene_articulated_object articulated_object.cpp)
gmap_add_test(test_scene_forward_kinematics forward_kinematics.cpp)
gmap_add_test(test_scene_joint_ground_truth joint_ground_truth.cpp)
gmap_add_test(test_scene_urdf_loader urdf_loader.cpp)
gmap_add_test(test_scene_obj_loader obj_loader.cpp LIBS ${_gmap_scene_obj_libs})
gmap_add_test(test_scene_mesh_sampling mesh_sampling.cpp)
# The PartNet-Mobility test cross-checks FK with urdfdom's independent parser when available.
gmap_add_test(test_scene_partnet_mobility partnet_mobility.cpp LIBS ${_gmap_scene_obj_libs})
find_package(urdfdom QUIET)
if(TARGET urdfdom::urdfdom_model)
  target_link_libraries(test_scene_partnet_mobility PRIVATE urdfdom::urdfdom_model)
  target_compile_definitions(test_scene_partnet_mobility PRIVATE GMAP_TEST_HAS_URDFDOM=1)
endif()

# Other scene fragments (e.g. data.cmake for the generator, camera and dataset tests).
file(GLOB _gmap_scene_test_fragments ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${_gmap_scene_test_fragments})
  include(${f})
endforeach()
