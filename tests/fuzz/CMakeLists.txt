# Fuzzing of the file parsers.
#  - test_fuzz_safetensors_corpus (always): replays tests/fuzz/corpus/ through the parser with
#    the regular compiler.
#  - fuzz_safetensors (GMAP_BUILD_FUZZERS=ON): the libFuzzer target, compiled by clang++ with
#    -fsanitize=fuzzer,address (Debian's clang ships libFuzzer), plus a short ctest smoke run.
gmap_add_test(test_fuzz_safetensors_corpus safetensors_corpus.cpp)

option(GMAP_BUILD_FUZZERS "Build the libFuzzer targets (needs clang++ with libFuzzer)" OFF)
if(NOT GMAP_BUILD_FUZZERS)
  return()
endif()

set(_gmap_fuzz_src ${CMAKE_CURRENT_SOURCE_DIR}/safetensors_fuzzer.cpp)
set(_gmap_fuzz_flags -std=c++20 -g -O1 -fsanitize=fuzzer,address,undefined
    -fno-sanitize-recover=undefined)
if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_safetensors ${_gmap_fuzz_src})
  target_link_libraries(fuzz_safetensors PRIVATE gmap::gmap)
  target_compile_options(fuzz_safetensors PRIVATE ${_gmap_fuzz_flags})
  target_link_options(fuzz_safetensors PRIVATE -fsanitize=fuzzer,address,undefined)
  set(_gmap_fuzzer $<TARGET_FILE:fuzz_safetensors>)
else()
  # The project is built with another compiler (GCC): drive clang++ directly for this target.
  find_program(GMAP_CLANGXX NAMES clang++ clang++-16 clang++-15 clang++-14)
  if(NOT GMAP_CLANGXX)
    message(WARNING "gmap: GMAP_BUILD_FUZZERS is ON but clang++ was not found; fuzzers skipped")
    return()
  endif()
  get_target_property(_gmap_eigen_inc Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  set(_gmap_fuzzer ${CMAKE_CURRENT_BINARY_DIR}/fuzz_safetensors)
  add_custom_command(OUTPUT ${_gmap_fuzzer}
    COMMAND ${GMAP_CLANGXX} ${_gmap_fuzz_flags} -I${PROJECT_SOURCE_DIR}/include
            -isystem ${_gmap_eigen_inc} ${_gmap_fuzz_src} -o ${_gmap_fuzzer}
    DEPENDS ${_gmap_fuzz_src} ${PROJECT_SOURCE_DIR}/include/gmap/io/safetensors.hpp
            ${PROJECT_SOURCE_DIR}/include/gmap/io/detail/json.hpp
            ${PROJECT_SOURCE_DIR}/include/gmap/io/tensor.hpp
    COMMENT "clang++ -fsanitize=fuzzer,address: fuzz_safetensors" VERBATIM)
  add_custom_target(fuzz_safetensors ALL DEPENDS ${_gmap_fuzzer})
endif()
# A short, deterministic smoke run; new inputs go to a scratch folder, never into the corpus.
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz_scratch)
add_test(NAME fuzz_safetensors_smoke
  COMMAND ${_gmap_fuzzer} -seed=1 -runs=20000 -max_len=4096
          ${CMAKE_CURRENT_BINARY_DIR}/fuzz_scratch ${CMAKE_CURRENT_SOURCE_DIR}/corpus)
