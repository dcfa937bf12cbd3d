add_test(NAME package_consumer
  COMMAND ${CMAKE_COMMAND} -DGMAP_SOURCE=${PROJECT_SOURCE_DIR}
          -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer-work -P
          ${CMAKE_CURRENT_SOURCE_DIR}/check_consumer.cmake)
