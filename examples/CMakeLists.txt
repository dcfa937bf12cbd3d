# gmap_add_example(<name> <source> [LIBS <targets...>] [ARGS <args...>])
# Every example is built and run as a test (STYLE R15); it runs in a scratch folder of the build
# tree so its output files do not land in the source tree.
function(gmap_add_example name source)
  cmake_parse_arguments(E "" "" "LIBS;ARGS" ${ARGN})
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE gmap::gmap ${E_LIBS})
  target_compile_definitions(${name} PRIVATE GMAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  set(work ${CMAKE_CURRENT_BINARY_DIR}/run_${name})
  file(MAKE_DIRECTORY ${work})
  add_test(NAME example_${name} COMMAND ${name} ${E_ARGS} WORKING_DIRECTORY ${work})
endfunction()

file(GLOB _gmap_example_fragments ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(f ${_gmap_example_fragments})
  include(${f})
endforeach()
