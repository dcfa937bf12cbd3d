// Fuzz target: gmap::io::parse_npy. Properties: only gmap::runtime_error escapes; an accepted
// array holds exactly numel · itemsize bytes (never more than the input), converts to double
// without error, and to int64 either exactly or with gmap::runtime_error.
#include <cmath>

#include "fuzz/fuzz_target.hpp"
#include "gmap/io/npy.hpp"

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  gmap::io::NpyArray a;
  try {
    a = gmap::io::parse_npy(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz");
  } catch (const gmap::runtime_error&) {
    return 0;
  }
  GMAP_FUZZ_CHECK(a.data.size() <= size, "more data than input");
  const std::int64_t n = a.numel();
  GMAP_FUZZ_CHECK(a.data.size() == std::size_t(n) * gmap::io::detail::npy_itemsize(a.dtype),
                  "data size is not numel · itemsize");
  const std::vector<double> v = a.values<double>();
  GMAP_FUZZ_CHECK(v.size() == std::size_t(n), "values<double> size");
  try {
    const std::vector<std::int64_t> k = a.values<std::int64_t>();
    for (std::size_t i = 0; i < k.size(); ++i)
      if (a.dtype != gmap::io::NpyDType::i64)  // int64 → double may round; others are exact
        GMAP_FUZZ_CHECK(double(k[i]) == v[i], "int64 conversion is not exact");
  } catch (const gmap::runtime_error&) {
  }
  return 1;
}
