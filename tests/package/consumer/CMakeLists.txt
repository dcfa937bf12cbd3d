# A tiny project that uses gmap the way a user would: through find_package(gmap CONFIG) after
# `cmake --install`, or through add_subdirectory(<gmap source>) (GMAP_CONSUME=subdirectory).
# `consumer` uses the core target; consumer_<name> each optional exported target gmap::<name>
# that the installed package provides (check_consumer.cmake runs every one and fails when one
# the gmap build had is missing).
cmake_minimum_required(VERSION 3.20)
project(gmap_consumer LANGUAGES CXX)
set(GMAP_CONSUME "package" CACHE STRING "package or subdirectory")
if(GMAP_CONSUME STREQUAL "subdirectory")
  add_subdirectory(${GMAP_SOURCE} gmap-build)
else()
  find_package(gmap 0.1 CONFIG REQUIRED)
endif()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE gmap::gmap)
foreach(t collision nanoflann tinyobjloader embree stb)
  if(TARGET gmap::${t})
    add_executable(consumer_${t} ${t}.cpp)
    target_link_libraries(consumer_${t} PRIVATE gmap::${t})
  endif()
endforeach()
