// Tests of gmap/io/depth_png.hpp: 16-bit grayscale PNGs written here by an encoder built from the
// PNG and zlib specifications alone (stored deflate blocks, CRC-32, Adler-32; independent of
// stb), decoded back exactly; back-projection of a decoded image with librealsense-style
// intrinsics against the pinhole formula computed directly; and every refusal.
#include "gmap/io/depth_png.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "error_check.hpp"
#include "gmap/backend/backend.hpp"
#include "gmap/io/camera_intrinsics.hpp"
#include "gmap/scene/depth_camera.hpp"
#include "png_writer.hpp"

using gmap::test::depth_png;
using gmap::test::make_png;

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

// encode_depth_png against the PNG specification, checked piece by piece with this test's own
// CRC-32: the signature, IHDR (16-bit gray, no interlace), an IDAT whose inflated bytes are the
// filter-0 scanlines of big-endian samples, IEND; and stb decodes it back to the same values.
TEST(DepthPng, EncodesWhatTheSpecificationSaysAndDecodesBack) {
  gmap::io::DepthPng png;
  png.width = 37, png.height = 11;
  std::mt19937 rng(5);
  for (int i = 0; i < png.width * png.height; ++i)
    png.raw.push_back(i % 7 == 0 ? 0 : std::uint16_t(rng()));
  const std::string bytes = gmap::io::encode_depth_png(png);
  ASSERT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  std::size_t at = 8;
  std::vector<std::string> types;
  std::string idat;
  auto be32 = [&](std::size_t i) {
    return std::uint32_t(std::uint8_t(bytes[i])) << 24 |
           std::uint32_t(std::uint8_t(bytes[i + 1])) << 16 |
           std::uint32_t(std::uint8_t(bytes[i + 2])) << 8 |
           std::uint32_t(std::uint8_t(bytes[i + 3]));
  };
  while (at < bytes.size()) {
    ASSERT_LE(at + 12, bytes.size());
    const std::uint32_t n = be32(at);
    const std::string type = bytes.substr(at + 4, 4), data = bytes.substr(at + 8, n);
    EXPECT_EQ(be32(at + 8 + n), gmap::test::crc32(type + data)) << type;
    types.push_back(type);
    if (type == "IHDR") {
      ASSERT_EQ(n, 13u);
      EXPECT_EQ(be32(at + 8), 37u);
      EXPECT_EQ(be32(at + 12), 11u);
      EXPECT_EQ(data.substr(8), std::string("\x10\0\0\0\0", 5));  // 16-bit, gray, 0, 0, 0
    }
    if (type == "IDAT") idat += data;
    at += 12 + n;
  }
  EXPECT_EQ(types, (std::vector<std::string>{"IHDR", "IDAT", "IEND"}));
  int len = 0;
  char* raw = stbi_zlib_decode_malloc(idat.data(), int(idat.size()), &len);
  ASSERT_NE(raw, nullptr);
  std::string expected;
  for (int v = 0; v < png.height; ++v) {
    expected += '\0';
    for (int u = 0; u < png.width; ++u) {
      const std::uint16_t d = png.raw[std::size_t(v * png.width + u)];
      expected += char(d >> 8), expected += char(d & 0xff);
    }
  }
  EXPECT_EQ(std::string(raw, std::size_t(len)), expected);
  std::free(raw);  // stb allocates with malloc
  const auto back = gmap::io::parse_depth_png(bytes);
  EXPECT_EQ(back.width, png.width);
  EXPECT_EQ(back.height, png.height);
  EXPECT_EQ(back.raw, png.raw);
  // And through a file.
  const auto path = std::filesystem::temp_directory_path() / "gmap_test_depth_png_write.png";
  gmap::io::write_depth_png(path, png);
  EXPECT_EQ(gmap::io::read_depth_png(path).raw, png.raw);
  std::filesystem::remove(path);
}

TEST(DepthPng, RefusesToEncodeAnImageOfTheWrongSize) {
  gmap::io::DepthPng png;
  png.width = 4, png.height = 3;
  png.raw.assign(11, 1);
  gmap::test::expect_error<gmap::invalid_argument>(
      [&] { gmap::io::encode_depth_png(png); }, "encode_depth_png",
      "raw holds 11 values for a 4×3 image; pass width · height depth units");
  png.width = 0;
  gmap::test::expect_error<gmap::invalid_argument>([&] { gmap::io::encode_depth_png(png); },
                                                   "encode_depth_png",
                                                   "image size 0×3 is outside 1..16384");
}
