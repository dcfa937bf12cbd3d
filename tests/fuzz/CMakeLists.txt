# Fuzzing of every parser gmap exposes to files from strangers (tests/fuzz/README.md).
#  - test_fuzz_<name>_corpus (always): the target of targets/<name>.cpp linked with replay.cpp
#    and run, with the regular compiler, over the committed seeds corpus/<name>/ (valid_* must be
#    accepted, bad_* refused) and, for URDF and OBJ, over the real files of ../shared/data read
#    in place (their terms forbid copies; every one must be accepted; missing data fails under
#    CI=true).
#  - fuzz_<name> (GMAP_BUILD_FUZZERS=ON): the same target as a libFuzzer binary, built by clang++
#    with -fsanitize=fuzzer,address,undefined, plus a short deterministic ctest smoke run.
set(GMAP_FUZZ_TARGETS ply pcd npy safetensors json joint_params command xml urdf obj)
set(_gmap_shared ${PROJECT_SOURCE_DIR}/../shared/data)
# 3763's URDF carries upper="-z0.008…" (tests/scene/urdf_loader.cpp): it must be refused.
set(_gmap_real_urdf --refused=partnet_mobility/3763/mobility.urdf --real --ext=.urdf
    ${_gmap_shared}/partnet_mobility
    ${_gmap_shared}/partnet_mobility_train)
set(_gmap_real_obj --real --ext=.obj ${_gmap_shared}/pretrain_shapes
    ${_gmap_shared}/partnet_mobility ${_gmap_shared}/partnet_mobility_train)

if(GMAP_ONLY_UNSANITIZED)
  return()  # the corpora replay in the sanitized tree (tests/CMakeLists.txt)
endif()
# replay.cpp (main) is compiled once and linked into every target.
add_library(gmap_fuzz_replay STATIC replay.cpp)
target_include_directories(gmap_fuzz_replay PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_options(gmap_fuzz_replay PRIVATE -Wall -Wextra)
foreach(t IN LISTS GMAP_FUZZ_TARGETS)
  add_executable(test_fuzz_${t}_corpus targets/${t}.cpp)
  target_link_libraries(test_fuzz_${t}_corpus PRIVATE gmap::gmap gmap_fuzz_replay)
  target_include_directories(test_fuzz_${t}_corpus PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_options(test_fuzz_${t}_corpus PRIVATE -Wall -Wextra)
  add_test(NAME test_fuzz_${t}_corpus
    COMMAND test_fuzz_${t}_corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t} ${_gmap_real_${t}}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endforeach()

option(GMAP_BUILD_FUZZERS "Build the libFuzzer targets (needs clang++ with libFuzzer)" OFF)
if(NOT GMAP_BUILD_FUZZERS)
  return()
endif()

set(_gmap_fuzz_flags -std=c++20 -g -O1 -DGMAP_FUZZ_LIBFUZZER=1
    -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  # The project is built with another compiler (GCC): drive clang++ directly for these targets.
  find_program(GMAP_CLANGXX NAMES clang++ clang++-16 clang++-15 clang++-14)
  if(NOT GMAP_CLANGXX)
    message(FATAL_ERROR "gmap: GMAP_BUILD_FUZZERS is ON but clang++ was not found; "
                        "apt-get install clang")
  endif()
  get_target_property(_gmap_eigen_inc Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
endif()
file(GLOB_RECURSE _gmap_headers ${PROJECT_SOURCE_DIR}/include/gmap/*.hpp)
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_scratch)
foreach(t IN LISTS GMAP_FUZZ_TARGETS)
  set(_src ${CMAKE_CURRENT_SOURCE_DIR}/targets/${t}.cpp)
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    add_executable(fuzz_${t} ${_src})
    target_link_libraries(fuzz_${t} PRIVATE gmap::gmap)
    target_include_directories(fuzz_${t} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
    target_compile_options(fuzz_${t} PRIVATE ${_gmap_fuzz_flags})
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
    set(_bin $<TARGET_FILE:fuzz_${t}>)
  else()
    set(_bin ${CMAKE_CURRENT_BINARY_DIR}/fuzz_${t})
    add_custom_command(OUTPUT ${_bin}
      COMMAND ${GMAP_CLANGXX} ${_gmap_fuzz_flags} -I${PROJECT_SOURCE_DIR}/include
              -I${PROJECT_SOURCE_DIR}/tests -isystem ${_gmap_eigen_inc} ${_src} -o ${_bin}
      DEPENDS ${_src} ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_target.hpp ${_gmap_headers}
      COMMENT "clang++ -fsanitize=fuzzer,address,undefined: fuzz_${t}" VERBATIM)
    add_custom_target(fuzz_${t} ALL DEPENDS ${_bin})
  endif()
  # A short, deterministic smoke run; new inputs go to a scratch folder, never into the corpus.
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_scratch/${t})
  add_test(NAME fuzz_${t}_smoke
    COMMAND ${_bin} -seed=1 -runs=20000 -max_len=4096 ${CMAKE_CURRENT_BINARY_DIR}/fuzz_scratch/${t}
            ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
endforeach()
