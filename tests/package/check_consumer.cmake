# Runs with cmake -P: installs gmap into a scratch prefix, then builds and runs the consumer
# project twice, through find_package and through add_subdirectory. TARGETS lists the optional
# targets (collision, nanoflann, tinyobjloader, embree) the gmap build has: each one's consumer
# must be built and must run in both ways.
foreach(v GMAP_SOURCE WORK)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "check_consumer.cmake: pass -D${v}=...")
  endif()
endforeach()
file(REMOVE_RECURSE ${WORK})
string(REPLACE "," ";" TARGETS "${TARGETS}")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
set(gen_opts -DCMAKE_BUILD_TYPE=Release)
# README's install: `cmake -S . -B build && cmake --install build`, default options (tools,
# tests, examples on) and nothing built: the headers and the CMake package are installed, the
# tools (never built) are not. GMAP_REQUIRE_OPTIONAL=OFF as on a user's machine (CI=true, which
# this test inherits under CI, would make every optional part mandatory).
run(${CMAKE_COMMAND} -S ${GMAP_SOURCE} -B ${WORK}/gmap-build ${gen_opts} -DGMAP_WITH_TORCH=OFF
    -DGMAP_REQUIRE_OPTIONAL=OFF -DCMAKE_INSTALL_PREFIX=${WORK}/prefix)
run(${CMAKE_COMMAND} --install ${WORK}/gmap-build)
foreach(f include/gmap/gmap.hpp share/gmap/cmake/gmapConfig.cmake)
  if(NOT EXISTS ${WORK}/prefix/${f})
    message(FATAL_ERROR "cmake --install did not install ${f}")
  endif()
endforeach()
if(EXISTS ${WORK}/prefix/bin/gmap-data)
  message(FATAL_ERROR "cmake --install installed a gmap-data that was never built")
endif()
run(${CMAKE_COMMAND} -S ${GMAP_SOURCE}/tests/package/consumer -B ${WORK}/by-package ${gen_opts}
    -DCMAKE_PREFIX_PATH=${WORK}/prefix)
run(${CMAKE_COMMAND} --build ${WORK}/by-package)
run(${WORK}/by-package/consumer)
foreach(t IN LISTS TARGETS)
  if(NOT EXISTS ${WORK}/by-package/consumer_${t})
    message(FATAL_ERROR "the installed package has no gmap::${t} (the build has it)")
  endif()
  run(${WORK}/by-package/consumer_${t})
endforeach()
run(${CMAKE_COMMAND} -S ${GMAP_SOURCE}/tests/package/consumer -B ${WORK}/by-subdirectory
    ${gen_opts} -DGMAP_CONSUME=subdirectory -DGMAP_SOURCE=${GMAP_SOURCE})
run(${CMAKE_COMMAND} --build ${WORK}/by-subdirectory)
run(${WORK}/by-subdirectory/consumer)
foreach(t IN LISTS TARGETS)
  run(${WORK}/by-subdirectory/consumer_${t})
endforeach()
