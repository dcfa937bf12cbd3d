# gmap-train: training and evaluation of GMAP's networks (CLI11).
find_package(CLI11 QUIET CONFIG)
if(NOT CLI11_FOUND OR NOT TARGET gmap::collision)
  gmap_optional_missing("gmap-train skipped (needs CLI11 and gmap::collision for Afford-Net's labels)")
  return()
endif()
add_executable(gmap-train main.cpp)
target_link_libraries(gmap-train PRIVATE gmap::gmap gmap::collision CLI11::CLI11)
target_compile_options(gmap-train PRIVATE -Wall -Wextra)
# The GEMMs dominate training: build the tool for this machine's vector units when the compiler
# can (the AVX-512 paths of backend::Cpu where the CPU has them).
option(GMAP_TRAIN_NATIVE "Build gmap-train with -march=native" ON)
include(CheckCXXCompilerFlag)
check_cxx_compiler_flag(-march=native GMAP_TRAIN_MARCH_NATIVE)
if(GMAP_TRAIN_MARCH_NATIVE AND GMAP_TRAIN_NATIVE)
  target_compile_options(gmap-train PRIVATE -march=native -Wno-maybe-uninitialized
                         -Wno-uninitialized -Wno-array-bounds)
endif()
if(GMAP_INSTALL)
  # OPTIONAL: `cmake --install` of a tree whose tools were never built installs the library and
  # its CMake package, and the tool only when it exists.
  install(TARGETS gmap-train RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} OPTIONAL)
endif()
