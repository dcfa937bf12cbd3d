# A tiny project that uses gmap the way a user would: through find_package(gmap CONFIG) after
# `cmake --install`, or through add_subdirectory(<gmap source>) (GMAP_CONSUME=subdirectory).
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
