// Fuzz target: gmap::io::parse_pcd (ascii, binary, binary_compressed with LZF). Properties: only
// gmap::runtime_error escapes; an accepted file has WIDTH × HEIGHT points, no more than its
// bytes can describe (LZF expands at most 88×), colours for every point or none, and parses to
// the same positions as float and as double (up to the float rounding).
#include <cmath>

#include "fuzz/fuzz_target.hpp"
#include "gmap/io/pcd.hpp"

extern "C" int gmap_fuzz_one(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  gmap::io::PcdCloud<double> d;
  try {
    d = gmap::io::parse_pcd<double>(bytes, "fuzz.pcd");
  } catch (const gmap::runtime_error&) {
    return 0;
  }
  GMAP_FUZZ_CHECK(d.points.rows() == d.width * d.height, "POINTS is not WIDTH x HEIGHT");
  GMAP_FUZZ_CHECK(std::size_t(d.points.rows()) <= 88 * size + 32, "more points than bytes");
  GMAP_FUZZ_CHECK(d.colors.rows() == 0 || d.colors.rows() == d.points.rows(), "colour rows");
  const auto f = gmap::io::parse_pcd<float>(bytes, "fuzz.pcd");  // must accept it too
  GMAP_FUZZ_CHECK(f.points.rows() == d.points.rows(), "float and double disagree on the count");
  for (Eigen::Index i = 0; i < f.points.size(); ++i) {
    const double a = double(f.points.data()[i]), b = double(float(d.points.data()[i]));
    GMAP_FUZZ_CHECK(a == b || (std::isnan(a) && std::isnan(b)), "float and double disagree");
  }
  return 1;
}
