cmake_minimum_required(VERSION 3.20)
file(READ "${CMAKE_CURRENT_SOURCE_DIR}/include/gmap/version.hpp" _gmap_version_hpp)
string(REGEX MATCH "GMAP_VERSION_STRING \"([0-9]+\\.[0-9]+\\.[0-9]+)\"" _ "${_gmap_version_hpp}")
project(gmap VERSION ${CMAKE_MATCH_1} LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

option(GMAP_BUILD_TESTS "Build gmap's tests" ${PROJECT_IS_TOP_LEVEL})
option(GMAP_BUILD_BENCHMARKS "Build gmap's benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(GMAP_BUILD_EXAMPLES "Build gmap's examples" ${PROJECT_IS_TOP_LEVEL})
option(GMAP_BUILD_APPS "Build gmap's command-line tools" ${PROJECT_IS_TOP_LEVEL})
option(GMAP_WITH_TORCH "Build the libtorch parity tests (needs libtorch-dev)" ON)
option(GMAP_INSTALL "Install gmap" ${PROJECT_IS_TOP_LEVEL})
# Under CI (CI=true when first configured) every optional dependency that scripts/install_deps.sh
# installs is required: a missing one fails the configure instead of silently dropping tests.
if("$ENV{CI}" STREQUAL "true")
  set(_gmap_in_ci ON)
else()
  set(_gmap_in_ci OFF)
endif()
option(GMAP_REQUIRE_OPTIONAL "Fail the configure when an optional dependency is missing"
       ${_gmap_in_ci})
# Reports an optional part left out because `what` is missing: a status line, or a fatal error
# with GMAP_REQUIRE_OPTIONAL.
function(gmap_optional_missing what)
  string(JOIN "" what ${what} ${ARGN})
  if(GMAP_REQUIRE_OPTIONAL)
    message(FATAL_ERROR "gmap: ${what}. GMAP_REQUIRE_OPTIONAL is ON (as under CI=true): install "
                        "the dependencies with scripts/install_deps.sh")
  else()
    message(STATUS "gmap: ${what}")
  endif()
endfunction()

if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# ---- the core: Eigen only ----
if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()
add_library(gmap INTERFACE)
add_library(gmap::gmap ALIAS gmap)
target_include_directories(gmap INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(gmap INTERFACE cxx_std_20)
find_package(Threads REQUIRED)
target_link_libraries(gmap INTERFACE Eigen3::Eigen Threads::Threads)
set(_gmap_targets gmap)

# ---- optional integrations, each its own INTERFACE target ----
find_package(fcl QUIET)
find_package(ccd QUIET)
if(fcl_FOUND)
  add_library(gmap_collision INTERFACE)
  add_library(gmap::collision ALIAS gmap_collision)
  set_target_properties(gmap_collision PROPERTIES EXPORT_NAME collision)
  target_link_libraries(gmap_collision INTERFACE gmap fcl)
  if(TARGET ccd)
    target_link_libraries(gmap_collision INTERFACE ccd)
  endif()
  list(APPEND _gmap_targets gmap_collision)
else()
  gmap_optional_missing("FCL not found; gmap::collision, the planner checks and their tests are skipped")
endif()

find_package(nanoflann QUIET)
if(nanoflann_FOUND)
  add_library(gmap_nanoflann INTERFACE)
  add_library(gmap::nanoflann ALIAS gmap_nanoflann)
  set_target_properties(gmap_nanoflann PROPERTIES EXPORT_NAME nanoflann)
  target_link_libraries(gmap_nanoflann INTERFACE gmap nanoflann::nanoflann)
  target_compile_definitions(gmap_nanoflann INTERFACE GMAP_HAS_NANOFLANN=1)
  list(APPEND _gmap_targets gmap_nanoflann)
else()
  gmap_optional_missing("nanoflann not found; gmap::nanoflann and its oracle tests are skipped")
endif()

# Area CMake fragments cmake/gmap_<area>_targets.cmake add their own optional INTERFACE targets
# (scene: tinyobjloader, Embree) and append them to _gmap_targets for install/export.
file(GLOB _gmap_target_fragments ${CMAKE_CURRENT_SOURCE_DIR}/cmake/gmap_*_targets.cmake)
foreach(f ${_gmap_target_fragments})
  include(${f})
endforeach()

if(PROJECT_IS_TOP_LEVEL)
  find_program(GMAP_CCACHE ccache)
  if(GMAP_CCACHE)
    set(CMAKE_CXX_COMPILER_LAUNCHER ${GMAP_CCACHE})
  endif()
endif()

if(GMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GMAP_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(GMAP_BUILD_EXAMPLES)
  if(NOT GMAP_BUILD_TESTS)
    enable_testing()
  endif()
  add_subdirectory(examples)
endif()
if(GMAP_BUILD_APPS)
  add_subdirectory(apps)
endif()

# ---- install and export ----
if(GMAP_INSTALL)
  install(DIRECTORY include/gmap DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS ${_gmap_targets} EXPORT gmapTargets)
  install(EXPORT gmapTargets NAMESPACE gmap:: DESTINATION ${CMAKE_INSTALL_DATADIR}/gmap/cmake)
  configure_package_config_file(cmake/gmapConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/gmapConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/gmap/cmake)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gmapConfigVersion.cmake
    COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gmapConfig.cmake
    ${CMAKE_CURRENT_BINARY_DIR}/gmapConfigVersion.cmake
    DESTINATION ${CMAKE_INSTALL_DATADIR}/gmap/cmake)
endif()
