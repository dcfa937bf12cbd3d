// Tests of gmap/io/camera_intrinsics.hpp: the librealsense and Open3D layouts written by hand
// (values read back exactly), the conversion to scene::PinholeCamera, and every refusal.
#include "gmap/io/camera_intrinsics.hpp"

#include <gtest/gtest.h>

#include <string>

#include "error_check.hpp"
#include "gmap/scene/depth_camera.hpp"

TEST(CameraIntrinsics, ReadsLibrealsenseAndOpen3dLayouts) {
  const auto rs = gmap::io::parse_camera_intrinsics(
      R"({"width": 848, "height": 480, "ppx": 421.5, "ppy": 239.25, "fx": 426.1, "fy": 425.9,
          "model": "Brown Conrady", "coeffs": [0, 0, 0, 0, 0], "depth_scale": 0.0001})");
  EXPECT_EQ(rs.width, 848);
  EXPECT_EQ(rs.height, 480);
  EXPECT_EQ(rs.fx, 426.1);
  EXPECT_EQ(rs.fy, 425.9);
  EXPECT_EQ(rs.cx, 421.5);
  EXPECT_EQ(rs.cy, 239.25);
  EXPECT_EQ(rs.depth_scale, 0.0001);
  // Nested under "intrinsics" with the scale beside it, cx/cy spelling, default scale.
  const auto nested = gmap::io::parse_camera_intrinsics(
      R"({"intrinsics": {"width": 640, "height": 480, "fx": 615, "fy": 616, "cx": 319.5,
          "cy": 239.5}, "depth_scale": 0.00025})");
  EXPECT_EQ(nested.fy, 616.0);
  EXPECT_EQ(nested.depth_scale, 0.00025);
  EXPECT_EQ(gmap::io::parse_camera_intrinsics(
                R"({"width": 1, "height": 1, "fx": 1, "fy": 1, "cx": 0, "cy": 0})")
                .depth_scale,
            0.001);
  // Open3D: column-major [fx 0 0 0 fy 0 cx cy 1].
  const auto o3d = gmap::io::parse_camera_intrinsics(
      R"({"width": 640, "height": 480,
          "intrinsic_matrix": [617.0, 0.0, 0.0, 0.0, 618.5, 0.0, 318.25, 241.75, 1.0]})");
  EXPECT_EQ(o3d.fx, 617.0);
  EXPECT_EQ(o3d.fy, 618.5);
  EXPECT_EQ(o3d.cx, 318.25);
  EXPECT_EQ(o3d.cy, 241.75);
  const auto cam = gmap::io::as_camera<gmap::scene::PinholeCamera<double>>(o3d);
  EXPECT_EQ(cam.width, 640);
  EXPECT_EQ(cam.cx, 318.25);
  EXPECT_NO_THROW(cam.validate());
}

TEST(CameraIntrinsics, RefusalsNameTheKeyAndTheLayouts) {
  auto expect_bad = [](const std::string& text, const std::string& what) {
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { gmap::io::parse_camera_intrinsics(text, "k.json"); }, "read_camera_intrinsics",
        "'k.json': " + what);
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { gmap::io::parse_camera_intrinsics(text, "k.json"); }, "read_camera_intrinsics",
        "; expected librealsense's intrinsics (width, height, fx, fy, ppx, ppy, depth_scale)");
  };
  const std::string wh = R"("width": 640, "height": 480, )";
  expect_bad("{", "not valid JSON: ");
  expect_bad("[1]", "the top level must be an object");
  expect_bad(R"({"height": 480})", "missing key 'width'");
  expect_bad(R"({"width": 640.5, "height": 480})",
             "key 'width' must be a whole number in [1, 16384]");
  expect_bad(R"({"width": 0, "height": 480})", "key 'width' must be a whole number");
  expect_bad(R"({"width": "640", "height": 480})", "key 'width' must be a finite number");
  expect_bad("{" + wh + R"("fx": 600, "fy": 600, "ppx": 320})", "missing key 'ppy'");
  expect_bad("{" + wh + R"("fx": -600, "fy": 600, "cx": 320, "cy": 240})",
             "the focal lengths must be positive");
  expect_bad("{" + wh + R"("fx": 1e400, "fy": 600, "cx": 320, "cy": 240})",
             "key 'fx' must be a finite number");
  expect_bad("{" + wh + R"("fx": 600, "fy": 600, "cx": 320, "cy": 240, "coeffs": [0.1, 0, 0]})",
             "distortion 'coeffs' must all be 0");
  expect_bad("{" + wh + R"("fx": 600, "fy": 600, "cx": 320, "cy": 240, "depth_scale": 0})",
             "'depth_scale' must be positive");
  expect_bad("{" + wh + R"("intrinsic_matrix": [1, 0, 0, 0, 1, 0, 0, 0]})",
             "'intrinsic_matrix' must hold 9 numbers");
  expect_bad("{" + wh + R"("intrinsic_matrix": [600, 0, 320, 0, 600, 240, 0, 0, 1]})",
             "'intrinsic_matrix' is not [fx 0 0 0 fy 0 cx cy 1]");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::read_camera_intrinsics("/nonexistent/k.json"); }, "read_camera_intrinsics",
      "cannot open '/nonexistent/k.json'");
}
