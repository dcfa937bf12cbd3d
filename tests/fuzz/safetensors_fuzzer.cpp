// libFuzzer target for the safetensors parser (built only with -DGMAP_BUILD_FUZZERS=ON, by
// clang++ -fsanitize=fuzzer,address). Properties checked on every input:
//  - parse_safetensors either returns or throws gmap::runtime_error (anything else, a crash or
//    a sanitizer report is a bug);
//  - whatever parses can be serialized again, and re-parses to the same tensors and metadata.
//
// Run:  build/tests/fuzz/fuzz_safetensors -max_total_time=60 NEW_DIR tests/fuzz/corpus
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "gmap/io/safetensors.hpp"

namespace {

bool same_value(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

bool same(const gmap::io::TensorMap& a, const gmap::io::TensorMap& b) {
  if (a.size() != b.size()) return false;
  for (auto ia = a.begin(), ib = b.begin(); ia != a.end(); ++ia, ++ib) {
    if (ia->first != ib->first || ia->second.dtype != ib->second.dtype ||
        ia->second.shape != ib->second.shape ||
        ia->second.values.size() != ib->second.values.size())
      return false;
    for (std::size_t k = 0; k < ia->second.values.size(); ++k)
      if (!same_value(ia->second.values[k], ib->second.values[k])) return false;
  }
  return true;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  gmap::io::TensorMap map;
  gmap::io::Metadata meta;
  try {
    map = gmap::io::parse_safetensors(std::span<const std::uint8_t>(data, size), &meta);
  } catch (const gmap::runtime_error&) {
    return 0;  // rejected cleanly
  }
  const std::vector<std::uint8_t> bytes = gmap::io::serialize_safetensors(map, meta);
  gmap::io::Metadata meta2;
  const gmap::io::TensorMap again = gmap::io::parse_safetensors(bytes, &meta2);
  if (!same(map, again) || meta != meta2) __builtin_trap();
  return 0;
}
