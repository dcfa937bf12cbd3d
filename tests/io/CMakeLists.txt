# One test per io header: tests/io/<header>.cpp becomes test_io_<header>.
# depth_png.cpp needs gmap::stb (libstb-dev) and is added below.
file(GLOB _gmap_io_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(REMOVE_ITEM _gmap_io_tests ${CMAKE_CURRENT_SOURCE_DIR}/depth_png.cpp)
foreach(src ${_gmap_io_tests})
  get_filename_component(stem ${src} NAME_WE)
  gmap_add_test(test_io_${stem} ${src})
endforeach()
if(TARGET gmap::stb)
  gmap_add_test(test_io_depth_png depth_png.cpp LIBS gmap::stb)
endif()
