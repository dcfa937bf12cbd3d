# Scene area: optional INTERFACE targets for the opt-in scene loaders (included by the top-level
# CMakeLists.txt, which installs and exports everything listed in _gmap_targets).

# gmap::tinyobjloader: gmap/scene/obj_loader.hpp reads OBJ files with Debian's tinyobjloader
# (libtinyobjloader-dev, float build). Without it obj_loader.hpp falls back to gmap's own
# minimal OBJ reader (v/f records only).
find_package(tinyobjloader QUIET)
if(TARGET tinyobjloader::tinyobjloader AND NOT TARGET gmap_tinyobjloader)
  add_library(gmap_tinyobjloader INTERFACE)
  add_library(gmap::tinyobjloader ALIAS gmap_tinyobjloader)
  set_target_properties(gmap_tinyobjloader PROPERTIES EXPORT_NAME tinyobjloader)
  target_link_libraries(gmap_tinyobjloader INTERFACE gmap tinyobjloader::tinyobjloader)
  target_compile_definitions(gmap_tinyobjloader INTERFACE GMAP_HAS_TINYOBJLOADER=1)
  list(APPEND _gmap_targets gmap_tinyobjloader)
endif()
