# The package test: every exported target, consumed from an installed tree and as a subdirectory.
set(_gmap_optional_targets)
foreach(t collision nanoflann tinyobjloader embree stb)
  if(TARGET gmap::${t})
    list(APPEND _gmap_optional_targets ${t})
  endif()
endforeach()
string(REPLACE ";" "," _gmap_optional_csv "${_gmap_optional_targets}")
add_test(NAME package_consumer
  COMMAND ${CMAKE_COMMAND} -DGMAP_SOURCE=${PROJECT_SOURCE_DIR}
          -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer-work
          "-DTARGETS=${_gmap_optional_csv}" -P
          ${CMAKE_CURRENT_SOURCE_DIR}/check_consumer.cmake)
