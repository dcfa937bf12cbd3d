# End-to-end tests of the command-line tools (tests/apps/<tool>.cpp). The tool targets are
# defined later (apps/ is added after tests/), so their paths reach the tests as generator
# expressions and the same conditions as apps/<tool>/CMakeLists.txt decide whether they exist.
find_package(CLI11 QUIET CONFIG)
# gmap-data's part collision check, a header of the tool (needs FCL only).
if(TARGET gmap::collision)
  gmap_add_test(test_apps_part_collisions part_collisions.cpp LIBS gmap::collision)
  target_include_directories(test_apps_part_collisions PRIVATE ${PROJECT_SOURCE_DIR}/apps/gmap_data)
endif()
if(TARGET gmap::embree AND CLI11_FOUND AND GMAP_BUILD_APPS AND TARGET gmap::collision)
  gmap_add_test(test_apps_gmap_data gmap_data.cpp)
  target_compile_definitions(test_apps_gmap_data PRIVATE GMAP_DATA_EXE="$<TARGET_FILE:gmap-data>")
  add_dependencies(test_apps_gmap_data gmap-data)
endif()
# gmap-train end to end on a micro network and samples made by gmap-data.
if(TARGET gmap::embree AND CLI11_FOUND AND GMAP_BUILD_APPS AND TARGET gmap::collision)
  gmap_add_test(test_apps_gmap_train gmap_train.cpp)
  target_compile_definitions(test_apps_gmap_train PRIVATE
    GMAP_TRAIN_EXE="$<TARGET_FILE:gmap-train>" GMAP_DATA_EXE="$<TARGET_FILE:gmap-data>")
  add_dependencies(test_apps_gmap_train gmap-train gmap-data)
endif()
# The gmap tool (it needs gmap::embree, gmap::collision and CLI11; stb for depth PNGs and pictures).
if(TARGET gmap::embree AND CLI11_FOUND AND GMAP_BUILD_APPS AND TARGET gmap::collision)
  if(TARGET gmap::stb)
    set(_gmap_tool_stb 1)
  else()
    set(_gmap_tool_stb 0)
  endif()
  # `gmap demo`'s refusals and exit codes.
  gmap_add_test(test_apps_gmap_demo gmap_demo.cpp)
  target_compile_definitions(test_apps_gmap_demo PRIVATE GMAP_TOOL_EXE="$<TARGET_FILE:gmap-tool>"
    GMAP_TOOL_HAS_STB=${_gmap_tool_stb})
  add_dependencies(test_apps_gmap_demo gmap-tool)
  # `gmap perceive` on clouds, depth images and camera poses (samples made by gmap-data).
  gmap_add_test(test_apps_gmap_tool gmap_tool.cpp)
  target_compile_definitions(test_apps_gmap_tool PRIVATE GMAP_TOOL_EXE="$<TARGET_FILE:gmap-tool>"
    GMAP_DATA_EXE="$<TARGET_FILE:gmap-data>" GMAP_TOOL_HAS_DEPTH=${_gmap_tool_stb})
  add_dependencies(test_apps_gmap_tool gmap-tool gmap-data)
  # `gmap plan`: depth images, camera poses, pictures (read back with stb), perceptions reused.
  if(TARGET gmap::stb)
    gmap_add_test(test_apps_gmap_plan gmap_plan.cpp LIBS gmap::stb)
    target_compile_definitions(test_apps_gmap_plan PRIVATE GMAP_TOOL_EXE="$<TARGET_FILE:gmap-tool>"
      GMAP_DATA_EXE="$<TARGET_FILE:gmap-data>")
    add_dependencies(test_apps_gmap_plan gmap-tool gmap-data)
  endif()
endif()
