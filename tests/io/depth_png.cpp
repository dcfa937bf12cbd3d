// Tests of gmap/io/depth_png.hpp: 16-bit grayscale PNGs written here by an encoder built from the
// PNG and zlib specifications alone (stored deflate blocks, CRC-32, Adler-32; independent of
// stb), decoded back exactly; back-projection of a decoded image with librealsense-style
// intrinsics against the pinhole formula computed directly; and every refusal.
#include "gmap/io/depth_png.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "error_check.hpp"
#include "gmap/backend/backend.hpp"
#include "gmap/io/camera_intrinsics.hpp"
#include "gmap/scene/depth_camera.hpp"

namespace {

void put_be32(std::string& s, std::uint32_t v) {
  for (int k = 3; k >= 0; --k) s += char((v >> (8 * k)) & 0xff);
}

std::uint32_t crc32(const std::string& bytes) {  // PNG's CRC (ISO 3309, reflected 0xEDB88320)
  std::uint32_t c = 0xffffffffu;
  for (unsigned char b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return c ^ 0xffffffffu;
}

void chunk(std::string& png, const char* type, const std::string& data) {
  put_be32(png, std::uint32_t(data.size()));
  const std::string td = std::string(type, 4) + data;
  png += td;
  put_be32(png, crc32(td));
}

// A PNG of `bit_depth` (8 or 16) and `color_type` (0 gray, 2 RGB) with one byte-string row per
// scanline, compressed with stored (uncompressed) deflate blocks.
std::string make_png(int w, int h, int bit_depth, int color_type,
                     const std::vector<std::string>& rows) {
  std::string raw;
  for (const auto& r : rows) raw += '\0' + r;  // filter type 0 (None)
  std::string z = "\x78\x01";                  // zlib header: deflate, 32K window, check bits
  for (std::size_t i = 0; i < raw.size() || i == 0; i += 65535) {
    const std::size_t n = std::min<std::size_t>(65535, raw.size() - i);
    z += char(i + n >= raw.size() ? 1 : 0);  // BFINAL, BTYPE = 00 (stored)
    z += char(n & 0xff);
    z += char(n >> 8);
    z += char(~n & 0xff);
    z += char((~n >> 8) & 0xff);
    z += raw.substr(i, n);
    if (raw.empty()) break;
  }
  std::uint32_t a = 1, b = 0;  // Adler-32
  for (unsigned char c : raw) a = (a + c) % 65521, b = (b + a) % 65521;
  put_be32(z, (b << 16) | a);
  std::string png = "\x89PNG\r\n\x1a\n";
  std::string ihdr;
  put_be32(ihdr, std::uint32_t(w));
  put_be32(ihdr, std::uint32_t(h));
  ihdr += char(bit_depth);
  ihdr += char(color_type);
  ihdr += std::string(3, '\0');  // compression, filter, interlace
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", z);
  chunk(png, "IEND", "");
  return png;
}

std::string depth_png(int w, int h, const std::vector<std::uint16_t>& units) {
  std::vector<std::string> rows(static_cast<std::size_t>(h));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const std::uint16_t d = units[std::size_t(v * w + u)];
      rows[std::size_t(v)] += char(d >> 8);  // PNG samples are big-endian
      rows[std::size_t(v)] += char(d & 0xff);
    }
  return make_png(w, h, 16, 0, rows);
}

}  // namespace

TEST(DepthPng, DecodesEveryValueOfA16BitGrayscaleImage) {
  const int w = 37, h = 11;  // rows longer than 64 bytes, odd sizes
  std::mt19937 rng(3);
  std::vector<std::uint16_t> units(std::size_t(w * h));
  for (auto& d : units) d = std::uint16_t(rng());
  units[0] = 0, units[1] = 65535;
  const auto d = gmap::io::parse_depth_png(depth_png(w, h, units), "d.png");
  EXPECT_EQ(d.width, w);
  EXPECT_EQ(d.height, h);
  EXPECT_EQ(d.raw, units);
}

TEST(DepthPng, BackProjectionMatchesThePinholeFormula) {
  const int w = 8, h = 6;
  std::vector<std::uint16_t> units(std::size_t(w * h));
  for (int i = 0; i < w * h; ++i)
    units[std::size_t(i)] = std::uint16_t(i % 5 == 0 ? 0 : 900 + 7 * i);
  const auto png = gmap::io::parse_depth_png(depth_png(w, h, units), "d.png");
  const auto k = gmap::io::parse_camera_intrinsics(
      R"({"width": 8, "height": 6, "fx": 5.5, "fy": 6.25, "ppx": 3.75, "ppy": 2.5,
          "depth_scale": 0.00025})");
  const auto camera = gmap::io::as_camera<gmap::scene::PinholeCamera<double>>(k);
  gmap::scene::DepthImage image;
  image.resize(w, h);
  image.depth = gmap::io::depth_metres(png, k.depth_scale);
  gmap::RowMatrix<double> P;
  std::vector<int> pixel;
  gmap::scene::back_project(image, camera, P, pixel);
  std::size_t valid = 0;
  for (int i = 0; i < w * h; ++i) valid += units[std::size_t(i)] != 0;
  ASSERT_EQ(P.rows(), Eigen::Index(valid));
  for (Eigen::Index r = 0; r < P.rows(); ++r) {
    const int i = pixel[std::size_t(r)], u = i % w, v = i / w;
    const double z = double(float(units[std::size_t(i)] * 0.00025));  // stored as float metres
    EXPECT_DOUBLE_EQ(P(r, 2), z);
    EXPECT_NEAR(P(r, 0), z * (u - 3.75) / 5.5, 1e-15);
    EXPECT_NEAR(P(r, 1), z * (v - 2.5) / 6.25, 1e-15);
  }
}

TEST(DepthPng, RefusesWhatIsNotA16BitDepthImage) {
  auto expect_bad = [](const std::string& bytes, const std::string& what) {
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { gmap::io::parse_depth_png(bytes, "x.png"); }, "read_depth_png", "'x.png': " + what);
  };
  expect_bad("", "is not a PNG file (no PNG signature)");
  expect_bad("\xff\xd8\xff\xe0 a JPEG", "is not a PNG file");
  expect_bad(make_png(2, 1, 8, 0, {std::string("\x10\x20", 2)}), "is an 8-bit image");
  expect_bad(make_png(1, 1, 16, 2, {std::string(6, '\x01')}),
             "has 3 channels; a depth PNG has one");
  std::string cut = depth_png(4, 4, std::vector<std::uint16_t>(16, 7));
  cut.resize(cut.size() / 2);
  expect_bad(cut, "does not decode (stb: ");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::read_depth_png("/nonexistent/d.png"); }, "read_depth_png",
      "cannot open '/nonexistent/d.png'");
  gmap::io::DepthPng png;
  png.raw = {1, 2};
  gmap::test::expect_error([&] { gmap::io::depth_metres(png, 0.0); }, "depth_metres",
                           "depth scale 0 is not in (0, 1000) metres per unit");
  gmap::test::expect_error([&] { gmap::io::depth_metres(png, NAN); }, "depth_metres",
                           "is not in (0, 1000)");
}
