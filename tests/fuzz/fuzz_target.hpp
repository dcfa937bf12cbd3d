// The shape of every fuzz target in tests/fuzz/targets/: a target defines
//   int gmap_fuzz_one(const std::uint8_t* data, std::size_t size)
// which feeds the bytes to one parser, returns 1 if the parser accepted them and 0 if it refused
// them with its documented error, and calls gmap_fuzz_fail (abort) when a property is violated:
// another exception type, an accepted result that breaks an invariant, a failed round trip.
// Crashes and undefined behaviour are caught by the sanitizers the fuzzers are built with.
//
// The same target is linked two ways:
//  - into a libFuzzer binary (clang++ -fsanitize=fuzzer,address,undefined), through
//    LLVMFuzzerTestOneInput below (GMAP_FUZZ_LIBFUZZER);
//  - into test_fuzz_<name>_corpus with replay.cpp, which runs the committed seed corpus and real
//    files read in place under the regular compiler, as an ordinary ctest.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size);

/// Reports a violated property and aborts (libFuzzer saves the input as a crash).
[[noreturn]] inline void gmap_fuzz_fail(const char* what, std::string_view detail = {}) {
  std::fprintf(stderr, "gmap fuzz property violated: %s %.*s\n", what, int(detail.size()),
               detail.data());
  std::abort();
}

#define GMAP_FUZZ_CHECK(cond, what)           \
  do {                                        \
    if (!(cond)) gmap_fuzz_fail(what, #cond); \
  } while (0)

#ifdef GMAP_FUZZ_LIBFUZZER
extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gmap_fuzz_one(data, size);
  return 0;
}
#endif
