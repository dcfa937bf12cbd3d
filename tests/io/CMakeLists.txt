# One test per io header: tests/io/<header>.cpp becomes test_io_<header>.
file(GLOB _gmap_io_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${_gmap_io_tests})
  get_filename_component(stem ${src} NAME_WE)
  gmap_add_test(test_io_${stem} ${src})
endforeach()
