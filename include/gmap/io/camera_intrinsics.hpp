/// @file
/// Pinhole camera intrinsics from the JSON files depth cameras' tools write, for back-projecting
/// a depth image: `gmap::io::parse_camera_intrinsics` / `read_camera_intrinsics`. Two layouts are
/// read (at the top level or under an "intrinsics" object):
///  - librealsense's `rs2_intrinsics` as dumped by its tools and wrappers: "width", "height",
///    "fx", "fy", "ppx", "ppy" (or "cx", "cy"), optional "model" and "coeffs" (the distortion,
///    which must be all zero: a depth stream's is), and the depth sensor's "depth_scale" (metres
///    per depth unit);
///  - Open3D's PinholeCameraIntrinsic (written by its RealSense recorder): "width", "height" and
///    "intrinsic_matrix", the 3×3 matrix in column-major order [fx 0 0 0 fy 0 cx cy 1].
/// "depth_scale" defaults to 0.001 (millimetres, the D400 series' default). Thread-safe.
#pragma once

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/io/detail/json.hpp"

namespace gmap::io {

/// A pinhole camera's intrinsics and its depth unit. Pixel (u, v) looks along
/// ((u − cx)/fx, (v − cy)/fy, 1) in the camera's optical frame (x right, y down, z forward).
struct CameraIntrinsics {
  int width = 0, height = 0;   ///< image size in pixels
  double fx = 0, fy = 0;       ///< focal lengths in pixels
  double cx = 0, cy = 0;       ///< principal point in pixels
  double depth_scale = 0.001;  ///< metres per depth unit (a raw value of 0 is invalid)
};

/// The intrinsics as another camera type with members width, height, fx, fy, cx, cy, e.g.
/// `as_camera<gmap::scene::PinholeCamera<double>>(k)`.
template <class Camera>
Camera as_camera(const CameraIntrinsics& k) {
  Camera c;
  c.width = k.width;
  c.height = k.height;
  c.fx = decltype(c.fx)(k.fx);
  c.fy = decltype(c.fy)(k.fy);
  c.cx = decltype(c.cx)(k.cx);
  c.cy = decltype(c.cy)(k.cy);
  return c;
}

namespace detail {

[[noreturn]] inline void intrinsics_bad(const std::string& name, const std::string& what) {
  gmap::detail::raise<runtime_error>(
      "read_camera_intrinsics", "'", name, "': ", what,
      "; expected librealsense's intrinsics (width, height, fx, fy, ppx, ppy, depth_scale) or "
      "Open3D's (width, height, intrinsic_matrix)");
}

inline double intrinsics_number(const gmap::detail::json::Value& o, std::string_view key,
                                const std::string& name) {
  const gmap::detail::json::Value* v = o.find(key);
  if (v == nullptr) intrinsics_bad(name, "missing key '" + std::string(key) + "'");
  double x = 0;
  if (!v->is_number() || !v->as_double(x) || !std::isfinite(x))
    intrinsics_bad(name, "key '" + std::string(key) + "' must be a finite number");
  return x;
}

}  // namespace detail

/// Parses camera intrinsics JSON (the layouts of the file comment).
/// @param[in] text  the JSON document
/// @param[in] name  what the errors call it (the file's path)
/// @return the intrinsics, checked: size in [1, 16384]², positive finite focal lengths, finite
///         principal point, positive finite depth scale
/// @throws gmap::runtime_error "[gmap] read_camera_intrinsics: '<name>': …" for invalid JSON, a
///         missing or mistyped key, a value out of range or non-zero distortion coefficients
inline CameraIntrinsics parse_camera_intrinsics(std::string_view text,
                                                const std::string& name = "<memory>") {
  namespace json = gmap::detail::json;
  json::Value root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    detail::intrinsics_bad(name, std::string("not valid JSON: ") + e.what());
  }
  if (!root.is_object()) detail::intrinsics_bad(name, "the top level must be an object");
  const json::Value* k = &root;
  if (const json::Value* nested = root.find("intrinsics"); nested && nested->is_object())
    k = nested;
  CameraIntrinsics c;
  auto size = [&](std::string_view key) {
    const double x = detail::intrinsics_number(*k, key, name);
    if (!(x >= 1 && x <= 16384) || x != std::floor(x))
      detail::intrinsics_bad(name,
                             "key '" + std::string(key) + "' must be a whole number in [1, 16384]");
    return int(x);
  };
  c.width = size("width");
  c.height = size("height");
  if (const json::Value* m = k->find("intrinsic_matrix")) {
    if (!m->is_array() || m->array.size() != 9)
      detail::intrinsics_bad(name, "'intrinsic_matrix' must hold 9 numbers (column-major 3×3)");
    double a[9];
    for (int i = 0; i < 9; ++i)
      if (!m->array[std::size_t(i)].is_number() || !m->array[std::size_t(i)].as_double(a[i]) ||
          !std::isfinite(a[i]))
        detail::intrinsics_bad(name, "'intrinsic_matrix' must hold 9 finite numbers");
    // Column-major: a = [K00 K10 K20 K01 K11 K21 K02 K12 K22].
    if (a[1] != 0 || a[2] != 0 || a[3] != 0 || a[5] != 0 || a[8] != 1)
      detail::intrinsics_bad(name,
                             "'intrinsic_matrix' is not [fx 0 0 0 fy 0 cx cy 1] (a skewed or "
                             "row-major matrix?)");
    c.fx = a[0], c.fy = a[4], c.cx = a[6], c.cy = a[7];
  } else {
    c.fx = detail::intrinsics_number(*k, "fx", name);
    c.fy = detail::intrinsics_number(*k, "fy", name);
    const bool rs = k->find("ppx") != nullptr;
    c.cx = detail::intrinsics_number(*k, rs ? "ppx" : "cx", name);
    c.cy = detail::intrinsics_number(*k, rs ? "ppy" : "cy", name);
  }
  if (!(c.fx > 0) || !(c.fy > 0))
    detail::intrinsics_bad(name, "the focal lengths must be positive");
  if (const json::Value* coeffs = k->find("coeffs")) {
    if (!coeffs->is_array()) detail::intrinsics_bad(name, "'coeffs' must be an array");
    for (const json::Value& v : coeffs->array) {
      double x = 0;
      if (!v.is_number() || !v.as_double(x) || x != 0)
        detail::intrinsics_bad(name,
                               "distortion 'coeffs' must all be 0 (gmap back-projects undistorted "
                               "depth images; undistort the image or use the depth stream's "
                               "intrinsics)");
    }
  }
  if (root.find("depth_scale") || k->find("depth_scale")) {
    const json::Value& holder = k->find("depth_scale") ? *k : root;
    c.depth_scale = detail::intrinsics_number(holder, "depth_scale", name);
    if (!(c.depth_scale > 0)) detail::intrinsics_bad(name, "'depth_scale' must be positive");
  }
  return c;
}

/// Reads camera intrinsics from a JSON file (see parse_camera_intrinsics).
/// @throws gmap::runtime_error naming the file if it cannot be read or is not valid intrinsics
inline CameraIntrinsics read_camera_intrinsics(const std::filesystem::path& path) {
  return parse_camera_intrinsics(gmap::detail::read_file(path, "read_camera_intrinsics"),
                                 path.string());
}

}  // namespace gmap::io
