// The gmap tool's inputs (issue 20, §1): a cloud file or a depth PNG with its intrinsics (an
// optional mask or region of interest), an optional user segmentation, the camera pose.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "gmap/io/npy.hpp"
#include "gmap/io/pcd.hpp"
#include "gmap/io/ply.hpp"
#include "gmap/scene/depth_camera.hpp"
#include "picture.hpp"
#if defined(GMAP_HAS_STB)
#include <stb_image.h>

#include "gmap/io/camera_intrinsics.hpp"
#include "gmap/io/depth_png.hpp"
#endif

namespace gmap_tool {

namespace fs = std::filesystem;
using Points = gmap::RowMatrix<double>;

/// The tool's refusals of its inputs: exit code 1, the message names the flag and the fix.
[[noreturn]] inline void bad(const std::string& what) {
  throw gmap::invalid_argument("[gmap] gmap: " + what);
}

/// Where the points come from (the flags shared by every verb).
struct Source {
  std::string cloud, depth, intrinsics, mask, roi, labels, pose;
};

/// The input cloud: every point of the file, which of them are used (finite, inside the mask or
/// region), for a depth image each point's pixel and the camera, and the user's labels.
struct Input {
  Points points;
  std::vector<char> valid;
  std::vector<std::int64_t> pixels;
  std::optional<View> camera;            ///< the depth camera (depth input)
  std::vector<std::int64_t> user_label;  ///< --labels: one per point, 0 static, k part k
};

inline Input read_cloud(const std::string& path) {
  const std::string ext = fs::path(path).extension().string();
  Input in;
  if (ext == ".ply")
    in.points = gmap::io::read_ply<double>(path).points;
  else if (ext == ".pcd")
    in.points = gmap::io::read_pcd<double>(path).points;
  else if (ext == ".npy")
    in.points = gmap::io::read_npy_matrix<double>(path, 3);
  else
    bad("--cloud '" + path + "': unknown extension '" + ext + "'; pass a .ply, .pcd or .npy (N×3)");
  in.valid.resize(std::size_t(in.points.rows()));
  for (Eigen::Index i = 0; i < in.points.rows(); ++i)
    in.valid[std::size_t(i)] = in.points.row(i).allFinite() ? 1 : 0;
  return in;
}

/// --roi "u0,v0,u1,v1": the pixels u0 ≤ u < u1, v0 ≤ v < v1 of a width × height image.
inline std::array<int, 4> parse_roi(const std::string& text, int width, int height) {
  std::array<int, 4> r{};
  std::string s = text;
  std::replace(s.begin(), s.end(), ',', ' ');
  std::istringstream in(s);
  int n = 0;
  for (std::string tok; in >> tok; ++n) {
    int x = 0;
    const auto res = std::from_chars(tok.data(), tok.data() + tok.size(), x);
    if (n >= 4 || res.ec != std::errc() || res.ptr != tok.data() + tok.size())
      bad("--roi '" + text + "': pass four integers u0,v0,u1,v1 (pixels, u1 and v1 excluded)");
    r[std::size_t(n)] = x;
  }
  if (n != 4 ||
      !(0 <= r[0] && r[0] < r[2] && r[2] <= width && 0 <= r[1] && r[1] < r[3] && r[3] <= height))
    bad("--roi '" + text + "': pass u0,v0,u1,v1 with 0 <= u0 < u1 <= " + std::to_string(width) +
        " and 0 <= v0 < v1 <= " + std::to_string(height));
  return r;
}

inline Input read_depth(const Source& src) {
#if defined(GMAP_HAS_STB)
  const auto k = gmap::io::read_camera_intrinsics(src.intrinsics);
  const auto png = gmap::io::read_depth_png(src.depth);
  if (png.width != k.width || png.height != k.height)
    bad("--depth '" + src.depth + "' is " + std::to_string(png.width) + "×" +
        std::to_string(png.height) + " but --intrinsics '" + src.intrinsics + "' describe " +
        std::to_string(k.width) + "×" + std::to_string(k.height) +
        "; pass the depth stream's intrinsics");
  const auto camera = gmap::io::as_camera<gmap::scene::PinholeCamera<double>>(k);
  gmap::scene::DepthImage image;
  image.resize(png.width, png.height);
  image.depth = gmap::io::depth_metres(png, k.depth_scale);
  // The mask and the region zero the depth of the pixels they exclude (0 = no reading).
  if (!src.mask.empty()) {
    int w = 0, h = 0, ch = 0;
    stbi_uc* m = stbi_load(src.mask.c_str(), &w, &h, &ch, 1);
    if (!m)
      bad("--mask '" + src.mask + "': cannot read it as an image (" + stbi_failure_reason() +
          "); pass an 8-bit PNG, nonzero = keep");
    const bool fits = w == k.width && h == k.height;
    if (fits)
      for (std::size_t i = 0; i < image.depth.size(); ++i)
        if (m[i] == 0) image.depth[i] = 0;
    stbi_image_free(m);
    if (!fits)
      bad("--mask '" + src.mask + "' is " + std::to_string(w) + "×" + std::to_string(h) +
          ", the depth image " + std::to_string(k.width) + "×" + std::to_string(k.height) +
          "; pass a mask of the depth image's size");
  }
  if (!src.roi.empty()) {
    const auto r = parse_roi(src.roi, k.width, k.height);
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u)
        if (u < r[0] || u >= r[2] || v < r[1] || v >= r[3])
          image.depth[std::size_t(v) * std::size_t(k.width) + std::size_t(u)] = 0;
  }
  Input in;
  std::vector<int> pixel;
  gmap::scene::back_project(image, camera, in.points, pixel);
  in.valid.assign(pixel.size(), 1);
  in.pixels.assign(pixel.begin(), pixel.end());
  View view;
  view.width = camera.width, view.height = camera.height;
  view.fx = camera.fx, view.fy = camera.fy, view.cx = camera.cx, view.cy = camera.cy;
  in.camera = view;
  return in;
#else
  (void)src;
  bad("--depth needs a gmap built with stb (Debian: apt-get install libstb-dev)");
#endif
}

/// T_base_camera from 16 numbers (row-major 4×4) or 7 ("x,y,z,qx,qy,qz,qw").
inline Eigen::Isometry3d parse_pose(const std::string& text) {
  std::vector<double> v;
  std::string s = text;
  std::replace(s.begin(), s.end(), ',', ' ');
  std::istringstream in(s);
  for (std::string tok; in >> tok;) {
    double x = 0;
    const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), x);
    if (r.ec != std::errc() || r.ptr != tok.data() + tok.size() || !std::isfinite(x))
      bad("--T-base-camera: '" + tok + "' is not a finite number");
    v.push_back(x);
  }
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (v.size() == 7) {
    const Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (std::abs(q.norm() - 1) > 1e-3)  // printed quaternions carry 4 to 6 digits
      bad("--T-base-camera: the quaternion (qx, qy, qz, qw) has norm " + std::to_string(q.norm()) +
          "; pass a unit quaternion");
    T.linear() = q.normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(v[0], v[1], v[2]);
  } else if (v.size() == 16) {
    Eigen::Matrix4d M;
    for (int i = 0; i < 16; ++i) M(i / 4, i % 4) = v[std::size_t(i)];
    const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
    if (!(R.transpose() * R).isIdentity(1e-6) || R.determinant() < 0 ||
        M.row(3) != Eigen::RowVector4d(0, 0, 0, 1))
      bad("--T-base-camera: the 4×4 matrix is not a rigid transform (rotation and translation, "
          "last row 0 0 0 1)");
    T.matrix() = M;
  } else {
    bad("--T-base-camera: " + std::to_string(v.size()) +
        " numbers; pass 16 (row-major 4×4) or 7 (x,y,z,qx,qy,qz,qw)");
  }
  return T;
}

/// Reads the source's points (and labels), checking the flags' combination.
inline Input read_input(const Source& src) {
  if (src.cloud.empty() == src.depth.empty())
    bad("pass either --cloud FILE or --depth PNG --intrinsics JSON");
  if (!src.depth.empty() && src.intrinsics.empty()) bad("--depth needs --intrinsics JSON");
  if (src.depth.empty() && (!src.mask.empty() || !src.roi.empty() || !src.intrinsics.empty()))
    bad("--mask, --roi and --intrinsics go with --depth; crop a cloud before passing it");
  Input in = src.cloud.empty() ? read_depth(src) : read_cloud(src.cloud);
  if (!src.labels.empty()) {
    in.user_label = gmap::io::read_npy(src.labels).values<std::int64_t>();
    if (in.user_label.size() != in.valid.size())
      bad("--labels '" + src.labels + "' has " + std::to_string(in.user_label.size()) +
          " labels for " + std::to_string(in.valid.size()) +
          " input points; pass one int per point (0 static, k part k; for --depth one per "
          "valid pixel in row-major order, as pixels.npy lists them)");
    for (std::size_t i = 0; i < in.user_label.size(); ++i)
      if (in.user_label[i] < -1 || in.user_label[i] > 64)
        bad("--labels '" + src.labels + "': label " + std::to_string(in.user_label[i]) +
            " at point " + std::to_string(i) + "; pass 0 (static), 1..64 (parts) or -1 (unused)");
  }
  return in;
}

/// The rows of the used input points: finite, labelled ≥ 0 when labels are given.
/// @throws gmap::invalid_argument when fewer than 16 are left
inline void find_used(const Input& in, std::vector<Eigen::Index>& rows) {
  rows.clear();
  for (std::size_t i = 0; i < in.valid.size(); ++i)
    if (in.valid[i] && (in.user_label.empty() || in.user_label[i] >= 0))
      rows.push_back(Eigen::Index(i));
  if (rows.size() < 16)
    bad("only " + std::to_string(rows.size()) +
        " valid points in the input; pass a cloud (or depth pixels) with at least 16");
}

}  // namespace gmap_tool
