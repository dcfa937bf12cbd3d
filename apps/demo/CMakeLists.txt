# gmap-demo: the main job. GMAP end to end on a generated object seen by the virtual depth camera:
# patches (eq. 1–2), command → part, contact selection with FCL, the eq. 18–19 plan.
# Needs gmap::embree (the camera) and gmap::collision (FCL).
if(NOT TARGET gmap::embree OR NOT TARGET gmap::collision)
  gmap_optional_missing("gmap-demo skipped (needs gmap::embree and gmap::collision)")
  return()
endif()
add_executable(gmap-demo main.cpp)
target_link_libraries(gmap-demo PRIVATE gmap::gmap gmap::embree gmap::collision)
target_compile_options(gmap-demo PRIVATE -Wall -Wextra -Wno-array-bounds -Wno-maybe-uninitialized)
# The shipped GMAP-Tiny weights (gmap-train export; see data/weights/README.md).
target_compile_definitions(gmap-demo PRIVATE
  GMAP_DEFAULT_WEIGHTS="${PROJECT_SOURCE_DIR}/data/weights/gmap-tiny.safetensors")
if(GMAP_BUILD_TESTS)
  # The main job runs in the test suite: exit 0 means a collision-free plan was found and written.
  add_test(NAME demo_gmap COMMAND gmap-demo --out ${CMAKE_CURRENT_BINARY_DIR}/out)
  add_test(NAME demo_gmap_ground_truth COMMAND gmap-demo --ground-truth
    --out ${CMAKE_CURRENT_BINARY_DIR}/out_gt)
  add_test(NAME demo_gmap_drawer COMMAND gmap-demo --category table --seed 3
    --command "open the drawer to 50%" --out ${CMAKE_CURRENT_BINARY_DIR}/out_drawer)
endif()
