// Fuzz target: gmap::io::parse_safetensors. Properties: only gmap::runtime_error escapes;
// whatever parses serializes again and re-parses to the same tensors and metadata.
#include <cmath>
#include <span>

#include "fuzz/fuzz_target.hpp"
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

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  gmap::io::TensorMap map;
  gmap::io::Metadata meta;
  try {
    map = gmap::io::parse_safetensors(std::span<const std::uint8_t>(data, size), &meta);
  } catch (const gmap::runtime_error&) {
    return 0;
  }
  const std::vector<std::uint8_t> bytes = gmap::io::serialize_safetensors(map, meta);
  gmap::io::Metadata meta2;
  const gmap::io::TensorMap again = gmap::io::parse_safetensors(bytes, &meta2);
  GMAP_FUZZ_CHECK(same(map, again) && meta == meta2, "round trip changed the tensors");
  return 1;
}
