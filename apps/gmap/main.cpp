// gmap: GMAP on a robot's own data (issue 20). Verbs so far:
//
//   gmap perceive (--cloud FILE | --depth PNG --intrinsics JSON) [--T-base-camera T]
//                 [--weights FILE] --out DIR [--json]
//
// Segments the cloud with the shipped GMAP-Tiny weights (Seg-Net) and estimates every part's
// joint (Para-Net), then writes, only once everything has been computed:
//   DIR/labels.npy       int64 per input point, in the input's order: 0 static, k the k-th entry
//                        of perception.json's parts, -1 an invalid input point (NaN, PCD's
//                        organized clouds); for a depth image the points are its valid pixels in
//                        row-major order and DIR/pixels.npy gives each one's index v·width + u;
//   DIR/perception.json  {"frame": …, "parts": [{"label": 1, "semantic": "door", "type":
//                        "revolute", "axis": [x, y, z], "origin": [x, y, z], "state": s,
//                        "range": L}, …]} in metres and radians (state s ∈ [0, 1] of range L);
//   DIR/labels.ply       the valid points coloured by part (static grey).
// The network runs on the cloud in the camera's optical frame (as it was trained); with
// --T-base-camera the points, axes and origins are written in the robot's base frame,
// p_base = T · p_camera (16 numbers row-major, or "x,y,z,qx,qy,qz,qw" as ROS's tf2 prints it).
// Exit codes: 0 done; 1 a bad file or argument (the message names it; nothing is written);
// 2 any other failure; CLI11's own codes (105, 106, 109, ...) for malformed command lines.
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "gmap/io/dataset.hpp"
#include "gmap/io/npy.hpp"
#include "gmap/io/pcd.hpp"
#include "gmap/io/ply.hpp"
#include "gmap/pipeline/gmap_perception.hpp"
#if defined(GMAP_HAS_STB)
#include "gmap/io/camera_intrinsics.hpp"
#include "gmap/io/depth_png.hpp"
#include "gmap/scene/depth_camera.hpp"
#endif

namespace {

namespace fs = std::filesystem;
using Points = gmap::RowMatrix<double>;

[[noreturn]] void bad(const std::string& what) {
  throw gmap::invalid_argument("[gmap] gmap: " + what);
}

/// The input cloud: every point of the file, which of them are finite, and for a depth image
/// the pixel of each point.
struct Input {
  Points points;
  std::vector<char> valid;
  std::vector<std::int64_t> pixels;
};

Input read_cloud(const std::string& path) {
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

Input read_depth(const std::string& png_path, const std::string& intrinsics_path) {
#if defined(GMAP_HAS_STB)
  const auto k = gmap::io::read_camera_intrinsics(intrinsics_path);
  const auto png = gmap::io::read_depth_png(png_path);
  if (png.width != k.width || png.height != k.height)
    bad("--depth '" + png_path + "' is " + std::to_string(png.width) + "×" +
        std::to_string(png.height) + " but --intrinsics '" + intrinsics_path + "' describe " +
        std::to_string(k.width) + "×" + std::to_string(k.height) +
        "; pass the depth stream's intrinsics");
  const auto camera = gmap::io::as_camera<gmap::scene::PinholeCamera<double>>(k);
  gmap::scene::DepthImage image;
  image.resize(png.width, png.height);
  image.depth = gmap::io::depth_metres(png, k.depth_scale);
  Input in;
  std::vector<int> pixel;
  gmap::scene::back_project(image, camera, in.points, pixel);
  in.valid.assign(pixel.size(), 1);
  in.pixels.assign(pixel.begin(), pixel.end());
  return in;
#else
  (void)png_path, (void)intrinsics_path;
  bad("--depth needs a gmap built with stb (Debian: apt-get install libstb-dev)");
#endif
}

/// T_base_camera from 16 numbers (row-major 4×4) or 7 ("x,y,z,qx,qy,qz,qw").
Eigen::Isometry3d parse_pose(const std::string& text) {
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

struct PerceivedPart {
  int label;
  std::string semantic;
  gmap::Joint<double> joint;
};

int perceive(const std::string& cloud, const std::string& depth, const std::string& intrinsics,
             const std::string& pose, const std::string& weights, const std::string& out,
             bool json) {
  if (cloud.empty() == depth.empty())
    bad("pass either --cloud FILE or --depth PNG --intrinsics JSON");
  if (!depth.empty() && intrinsics.empty()) bad("--depth needs --intrinsics JSON");
  const Eigen::Isometry3d T = pose.empty() ? Eigen::Isometry3d::Identity() : parse_pose(pose);
  Input in = cloud.empty() ? read_depth(depth, intrinsics) : read_cloud(cloud);
  std::vector<Eigen::Index> rows;  // the valid points
  for (std::size_t i = 0; i < in.valid.size(); ++i)
    if (in.valid[i]) rows.push_back(Eigen::Index(i));
  Points P(Eigen::Index(rows.size()), 3);
  for (std::size_t r = 0; r < rows.size(); ++r) P.row(Eigen::Index(r)) = in.points.row(rows[r]);
  if (!fs::is_regular_file(weights))
    bad("--weights '" + weights + "' is not a file; pass a gmap-train export");

  gmap::GmapPerception<double> perception{fs::path(weights)};
  const gmap::Segmentation<double> seg = perception.segment(P);
  // Parts: the instances that have points, renumbered 1..K in order.
  std::vector<int> count(seg.semantic.size() + 1, 0);
  for (int l : seg.part_label) ++count[std::size_t(l)];
  std::vector<int> renumber(count.size(), 0);
  std::vector<PerceivedPart> parts;
  for (std::size_t k = 1; k < count.size(); ++k)
    if (count[k] > 0) {
      renumber[k] = int(parts.size()) + 1;
      PerceivedPart p{renumber[k], seg.semantic[k - 1], perception.estimate_joint(P, seg, int(k))};
      p.joint.axis = (T.linear() * p.joint.axis).normalized();
      p.joint.origin = T * p.joint.origin;
      parts.push_back(p);
    }
  std::vector<std::int64_t> labels(in.valid.size(), -1);
  for (std::size_t r = 0; r < rows.size(); ++r)
    labels[std::size_t(rows[r])] = renumber[std::size_t(seg.part_label[r])];

  std::ostringstream js;
  js << "{\n  \"frame\": \"" << (pose.empty() ? "camera" : "base") << "\",\n  \"parts\": [";
  for (std::size_t k = 0; k < parts.size(); ++k) {
    const auto& p = parts[k];
    js << (k ? ",\n" : "\n") << "    {\"label\": " << p.label << ", \"semantic\": \"" << p.semantic
       << "\", \"type\": \""
       << (p.joint.type == gmap::JointType::revolute ? "revolute" : "prismatic")
       << "\", \"axis\": " << gmap::io::detail::json_vec3(p.joint.axis)
       << ", \"origin\": " << gmap::io::detail::json_vec3(p.joint.origin)
       << ", \"state\": " << gmap::io::detail::json_number(p.joint.state)
       << ", \"range\": " << gmap::io::detail::json_number(p.joint.range) << "}";
  }
  js << (parts.empty() ? "]\n}\n" : "\n  ]\n}\n");

  // Everything is computed: write.
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out))
    bad("cannot create the folder --out '" + out + "'" + (ec ? " (" + ec.message() + ")" : ""));
  const fs::path dir(out);
  gmap::io::write_npy(dir / "labels.npy", labels.data(), {std::int64_t(labels.size())});
  if (!in.pixels.empty())
    gmap::io::write_npy(dir / "pixels.npy", in.pixels.data(), {std::int64_t(in.pixels.size())});
  gmap::io::detail::write_file_atomic(dir / "perception.json", js.str(), "gmap perceive");
  Points Pout = (P * T.linear().transpose()).rowwise() + T.translation().transpose();
  gmap::io::ColorMatrix C(P.rows(), 3);
  static const std::uint8_t palette[8][3] = {{230, 25, 75},  {60, 180, 75},  {0, 130, 200},
                                             {245, 130, 48}, {145, 30, 180}, {70, 240, 240},
                                             {240, 50, 230}, {210, 245, 60}};
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const int l = renumber[std::size_t(seg.part_label[r])];
    for (int c = 0; c < 3; ++c)
      C(Eigen::Index(r), c) = l == 0 ? std::uint8_t(150) : palette[(l - 1) % 8][c];
  }
  gmap::io::write_ply((dir / "labels.ply").string(), Pout, C);
  if (json) {
    std::printf("{\"labels\": \"%s\", \"points\": %zu, \"valid\": %zu, \"perception\": %s}\n",
                (dir / "labels.npy").string().c_str(), labels.size(), rows.size(),
                js.str().c_str());
  } else {
    std::printf("gmap perceive: %zu points (%zu valid), %zu parts\n", labels.size(), rows.size(),
                parts.size());
    for (const auto& p : parts)
      std::printf("  part %d: %s, %s, s = %.2f of L = %.3f\n", p.label, p.semantic.c_str(),
                  p.joint.type == gmap::JointType::revolute ? "revolute" : "prismatic",
                  p.joint.state, p.joint.range);
    std::printf("wrote %s/{labels.npy,perception.json,labels.ply}\n", out.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gmap: GMAP on your own point clouds and depth images"};
  app.require_subcommand(1);
  std::string cloud, depth, intrinsics, pose, out, weights = GMAP_DEFAULT_WEIGHTS;
  bool json = false;
  CLI::App* p = app.add_subcommand("perceive", "segmentation and joints of every part");
  p->add_option("--cloud", cloud, "the cloud: .ply, .pcd or .npy (N×3), in metres");
  p->add_option("--depth", depth, "a 16-bit depth PNG (with --intrinsics)");
  p->add_option("--intrinsics", intrinsics,
                "camera intrinsics JSON (librealsense or Open3D layout, with depth_scale)");
  p->add_option("--T-base-camera", pose,
                "the camera's pose in the robot's base frame: 16 numbers (row-major 4x4) or "
                "x,y,z,qx,qy,qz,qw; outputs are then in the base frame");
  p->add_option("--weights", weights, "a gmap-train export (default: the shipped GMAP-Tiny)");
  p->add_option("--out", out, "the output folder")->required();
  p->add_flag("--json", json, "print the result as JSON on stdout");
  p->footer(
      "Examples:\n  gmap perceive --cloud scan.ply --out result\n"
      "  gmap perceive --depth depth.png --intrinsics intrinsics.json --out result --json");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return perceive(cloud, depth, intrinsics, pose, weights, out, json);
  } catch (const gmap::invalid_argument& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  } catch (const gmap::runtime_error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gmap: %s\n", e.what());
    return 2;
  }
}
