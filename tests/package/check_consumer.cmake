# Runs with cmake -P: installs gmap into a scratch prefix, then builds and runs the consumer
# project twice, through find_package and through add_subdirectory.
foreach(v GMAP_SOURCE WORK)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "check_consumer.cmake: pass -D${v}=...")
  endif()
endforeach()
file(REMOVE_RECURSE ${WORK})
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "command failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
set(gen_opts -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} -S ${GMAP_SOURCE} -B ${WORK}/gmap-build ${gen_opts}
    -DGMAP_BUILD_TESTS=OFF -DGMAP_BUILD_BENCHMARKS=OFF -DGMAP_BUILD_EXAMPLES=OFF
    -DGMAP_BUILD_APPS=OFF -DGMAP_INSTALL=ON -DCMAKE_INSTALL_PREFIX=${WORK}/prefix)
run(${CMAKE_COMMAND} --install ${WORK}/gmap-build)
run(${CMAKE_COMMAND} -S ${GMAP_SOURCE}/tests/package/consumer -B ${WORK}/by-package ${gen_opts}
    -DCMAKE_PREFIX_PATH=${WORK}/prefix)
run(${CMAKE_COMMAND} --build ${WORK}/by-package)
run(${WORK}/by-package/consumer)
run(${CMAKE_COMMAND} -S ${GMAP_SOURCE}/tests/package/consumer -B ${WORK}/by-subdirectory
    ${gen_opts} -DGMAP_CONSUME=subdirectory -DGMAP_SOURCE=${GMAP_SOURCE})
run(${CMAKE_COMMAND} --build ${WORK}/by-subdirectory)
run(${WORK}/by-subdirectory/consumer)
