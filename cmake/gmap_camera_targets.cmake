# gmap::embree: the Embree 3 ray caster of the virtual depth camera (scene/raycast_embree.hpp),
# from Debian's libembree-dev. Optional: absent when Embree 3 is not installed.
find_package(embree 3 QUIET)
if(embree_FOUND AND TARGET embree)
  add_library(gmap_embree INTERFACE)
  add_library(gmap::embree ALIAS gmap_embree)
  set_target_properties(gmap_embree PROPERTIES EXPORT_NAME embree)
  target_link_libraries(gmap_embree INTERFACE gmap embree)
  target_compile_definitions(gmap_embree INTERFACE GMAP_HAS_EMBREE=1)
  list(APPEND _gmap_targets gmap_embree)
else()
  gmap_optional_missing("Embree 3 not found; gmap::embree, gmap-data and the camera tests are skipped")
endif()
