# gmap-data: dataset generation (procedural objects and PartNet-Mobility) in the GMAP layout.
# Needs Embree (gmap::embree) and CLI11 (Debian libcli11-dev).
find_package(CLI11 QUIET CONFIG)
# FCL (gmap::collision) keeps the drawn joint states free of intersecting parts.
if(NOT TARGET gmap::embree OR NOT CLI11_FOUND OR NOT TARGET gmap::collision)
  gmap_optional_missing("gmap-data skipped (needs gmap::embree, CLI11 and gmap::collision)")
  return()
endif()
add_executable(gmap-data main.cpp)
target_link_libraries(gmap-data PRIVATE gmap::gmap gmap::embree gmap::collision CLI11::CLI11)
# The PartNet-Mobility loader's optional OBJ backend (gmap/scene/partnet_mobility.hpp).
foreach(t gmap::tinyobjloader gmap::urdfdom gmap::partnet_mobility)
  if(TARGET ${t})
    target_link_libraries(gmap-data PRIVATE ${t})
  endif()
endforeach()
target_compile_options(gmap-data PRIVATE -Wall -Wextra)
if(GMAP_INSTALL)
  # OPTIONAL: `cmake --install` of a tree whose tools were never built installs the library and
  # its CMake package, and the tool only when it exists.
  install(TARGETS gmap-data RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} OPTIONAL)
endif()
