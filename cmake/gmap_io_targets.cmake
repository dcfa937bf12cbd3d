# io area: optional INTERFACE targets (included by the top-level CMakeLists.txt, which installs and
# exports everything listed in _gmap_targets).

# gmap::stb: gmap/io/depth_png.hpp decodes 16-bit depth PNGs with Debian's stb (libstb-dev:
# headers in <prefix>/include/stb, the implementation compiled into libstb).
find_path(GMAP_STB_INCLUDE_DIR stb_image.h PATH_SUFFIXES stb)
find_library(GMAP_STB_LIBRARY stb)
if(GMAP_STB_INCLUDE_DIR AND GMAP_STB_LIBRARY AND NOT TARGET gmap_stb)
  add_library(gmap_stb INTERFACE)
  add_library(gmap::stb ALIAS gmap_stb)
  set_target_properties(gmap_stb PROPERTIES EXPORT_NAME stb)
  target_include_directories(gmap_stb SYSTEM INTERFACE ${GMAP_STB_INCLUDE_DIR})
  target_link_libraries(gmap_stb INTERFACE gmap ${GMAP_STB_LIBRARY})
  target_compile_definitions(gmap_stb INTERFACE GMAP_HAS_STB=1)
  list(APPEND _gmap_targets gmap_stb)
elseif(NOT TARGET gmap_stb)
  gmap_optional_missing("stb (libstb-dev) not found; gmap::stb (16-bit depth PNG input) and its "
                        "tests are skipped")
endif()
