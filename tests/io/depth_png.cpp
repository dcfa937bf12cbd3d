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
