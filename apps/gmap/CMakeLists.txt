# gmap: GMAP on a robot's own clouds and depth images (issue 20): `gmap perceive`, `gmap plan`.
# Needs CLI11 and gmap::collision (FCL); depth PNG input and pictures need gmap::stb (libstb-dev).
# The target is gmap-tool (the library target is `gmap`); the binary is bin/gmap.
find_package(CLI11 QUIET CONFIG)
if(NOT CLI11_FOUND OR NOT TARGET gmap::collision)
  gmap_optional_missing("the gmap tool skipped (needs CLI11 and gmap::collision)")
  return()
endif()
add_executable(gmap-tool main.cpp)
set_target_properties(gmap-tool PROPERTIES OUTPUT_NAME gmap)
target_link_libraries(gmap-tool PRIVATE gmap::gmap gmap::collision CLI11::CLI11)
if(TARGET gmap::stb)
  target_link_libraries(gmap-tool PRIVATE gmap::stb)
endif()
# `gmap demo` renders its object with Embree; PartNet-Mobility folders (--urdf) load through the
# optional OBJ/URDF backends.
if(TARGET gmap::embree)
  target_link_libraries(gmap-tool PRIVATE gmap::embree)
  target_compile_definitions(gmap-tool PRIVATE GMAP_TOOL_HAS_DEMO=1)
  foreach(t gmap::tinyobjloader gmap::urdfdom gmap::partnet_mobility)
    if(TARGET ${t})
      target_link_libraries(gmap-tool PRIVATE ${t})
    endif()
  endforeach()
else()
  gmap_optional_missing("`gmap demo` disabled (needs gmap::embree)")
endif()
target_compile_options(gmap-tool PRIVATE -Wall -Wextra -Wno-array-bounds -Wno-maybe-uninitialized)
target_compile_definitions(gmap-tool PRIVATE
  GMAP_DEFAULT_WEIGHTS="${PROJECT_SOURCE_DIR}/data/weights/gmap-tiny.safetensors")
if(GMAP_INSTALL)
  install(TARGETS gmap-tool RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} OPTIONAL)
endif()
if(GMAP_BUILD_TESTS AND TARGET gmap::embree)
  # The main job runs in the test suite: exit 0 means a collision-free plan was found and written.
  add_test(NAME demo_gmap COMMAND gmap-tool demo --out ${CMAKE_CURRENT_BINARY_DIR}/out)
  add_test(NAME demo_gmap_ground_truth COMMAND gmap-tool demo --ground-truth
    --out ${CMAKE_CURRENT_BINARY_DIR}/out_gt)
  add_test(NAME demo_gmap_drawer COMMAND gmap-tool demo --category table --seed 3
    --command "open the drawer to 50%" --out ${CMAKE_CURRENT_BINARY_DIR}/out_drawer)
endif()
