// The gmap tool's perception of its input (issue 20, §2): Seg-Net and Para-Net of the shipped (or
// given) weights; with --labels the user's segmentation and Para-Net's joints of those parts;
// with --perception DIR what an earlier `gmap perceive` wrote. Always in the camera's frame (the
// frame the network was trained in); outputs move to the base frame at the very end.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "gmap/core/read_file.hpp"
#include "gmap/geometry/knn.hpp"
#include "gmap/io/dataset.hpp"
#include "gmap/io/detail/json.hpp"
#include "gmap/io/npy.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/pipeline/gmap_perception.hpp"
#include "inputs.hpp"
#include "picture.hpp"

namespace gmap_tool {

/// The perceived input.
struct Scene {
  Input in;
  std::vector<Eigen::Index> used_rows;  ///< rows of `in` used (finite, labelled, in the region)
  std::vector<int> used_label;          ///< their labels (0 static, k part k), after perception
  std::vector<Eigen::Index> rows;       ///< rows of `in` the network ran on (P's rows, increasing)
  Points P;                             ///< those points, camera frame (all used ones, or --points)
  /// P's segmentation: labels 0 static, 1..K the parts (only parts with points), K semantics,
  /// and the network's point features (none when read from a perception.json).
  gmap::Segmentation<double> seg;
  std::vector<PicturePart> parts;  ///< parts[k − 1]: label k, camera frame
  std::string source;              ///< where the perception came from, for the printout
  std::shared_ptr<gmap::model::Gmap<double>> network;  ///< null for --perception
  bool afford_net = false;  ///< the weights hold a trained Afford-Net (a `gmap-train afford` run)
};

inline const char* type_name(gmap::JointType t) {
  return t == gmap::JointType::revolute ? "revolute" : "prismatic";
}

/// The legend's name of a part: "door, revolute" ("part, ..." without a semantic label).
inline std::string part_name(const std::string& semantic, const gmap::Joint<double>& j) {
  return (semantic.empty() ? std::string("part") : semantic) + ", " + type_name(j.type);
}

namespace detail {

/// Renumbers the instances that have points 1..K in order; returns old label → new label.
inline std::vector<int> renumber(const std::vector<int>& label, int instances) {
  std::vector<int> count(std::size_t(instances) + 1, 0), map(count.size(), 0);
  for (int l : label) ++count[std::size_t(l)];
  int k = 0;
  for (std::size_t l = 1; l < count.size(); ++l)
    if (count[l] > 0) map[l] = ++k;
  return map;
}

[[noreturn]] inline void perception_bad(const fs::path& file, const std::string& what) {
  bad("--perception: '" + file.string() + "': " + what +
      "; pass the folder an earlier `gmap perceive --out DIR` wrote for the same input");
}

/// perception.json and labels.npy of `dir`, back in the camera frame (T: base ← camera when the
/// file says "base").
inline void read_perception(const fs::path& dir, const Eigen::Isometry3d& T, bool have_pose,
                            Scene& s) {
  namespace json = gmap::detail::json;
  const fs::path file = dir / "perception.json";
  json::Value v;
  try {
    v = json::parse(gmap::detail::read_file<std::string>(file, "gmap --perception"));
  } catch (const json::parse_error& e) {
    perception_bad(file, e.what());
  }
  const json::Value* frame = v.find("frame");
  const json::Value* parts = v.find("parts");
  if (!v.is_object() || !frame || !frame->is_string() || !parts || !parts->is_array())
    perception_bad(file, "expected {\"frame\": ..., \"parts\": [...]}");
  if (frame->text != "camera" && frame->text != "base")
    perception_bad(file, "\"frame\" is '" + frame->text + "', expected \"camera\" or \"base\"");
  if (frame->text == "base" && !have_pose)
    perception_bad(file, "it is in the base frame; pass the same --T-base-camera as then");
  const Eigen::Isometry3d to_camera =
      frame->text == "base" ? T.inverse() : Eigen::Isometry3d::Identity();
  auto number = [&](const json::Value* x, const std::string& what) {
    double d = 0;
    if (!x || !x->as_double(d) || !std::isfinite(d))
      perception_bad(file, what + " is not a number");
    return d;
  };
  auto vec3 = [&](const json::Value* x, const std::string& what) {
    if (!x || !x->is_array() || x->array.size() != 3)
      perception_bad(file, what + " is not [x, y, z]");
    return Eigen::Vector3d(number(&x->array[0], what), number(&x->array[1], what),
                           number(&x->array[2], what));
  };
  for (std::size_t k = 0; k < parts->array.size(); ++k) {
    const json::Value& p = parts->array[k];
    const std::string at = "parts[" + std::to_string(k) + "]";
    std::uint64_t label = 0;
    const json::Value* l = p.find("label");
    if (!p.is_object() || !l || !l->as_u64(label) || label != k + 1)
      perception_bad(file, at + ".label must be " + std::to_string(k + 1));
    const json::Value* sem = p.find("semantic");
    const json::Value* type = p.find("type");
    if (!sem || !sem->is_string()) perception_bad(file, at + ".semantic is not a string");
    if (!type || (type->text != "revolute" && type->text != "prismatic"))
      perception_bad(file, at + ".type is not \"revolute\" or \"prismatic\"");
    gmap::Joint<double> j;
    j.type = type->text == "revolute" ? gmap::JointType::revolute : gmap::JointType::prismatic;
    j.axis = to_camera.linear() * vec3(p.find("axis"), at + ".axis");
    if (std::abs(j.axis.norm() - 1) > 1e-3) perception_bad(file, at + ".axis is not a unit vector");
    j.axis.normalize();
    j.origin = to_camera * vec3(p.find("origin"), at + ".origin");
    j.state = number(p.find("state"), at + ".state");
    j.range = number(p.find("range"), at + ".range");
    if (j.state < 0 || j.state > 1 || !(j.range > 0))
      perception_bad(file, at + ": state must be in [0, 1] and range > 0");
    s.parts.push_back({int(k) + 1, part_name(sem->text, j), j});
    s.seg.semantic.push_back(sem->text);
  }
  const auto labels = gmap::io::read_npy(dir / "labels.npy").values<std::int64_t>();
  if (labels.size() != s.in.valid.size())
    perception_bad(dir / "labels.npy", std::to_string(labels.size()) + " labels for " +
                                           std::to_string(s.in.valid.size()) + " input points");
  s.used_label.clear();
  for (Eigen::Index r : s.used_rows) {
    const std::int64_t l = labels[std::size_t(r)];
    if (l < 0 || l > std::int64_t(s.parts.size()))
      perception_bad(dir / "labels.npy", "label " + std::to_string(l) + " at point " +
                                             std::to_string(r) + " is outside 0.." +
                                             std::to_string(s.parts.size()));
    s.used_label.push_back(int(l));
  }
  s.seg.part_label.clear();
  for (Eigen::Index r : s.rows) s.seg.part_label.push_back(int(labels[std::size_t(r)]));
}

}  // namespace detail

/// Draws at most n of the used points (uniformly, seed 0, kept in input order) for the network;
/// n = 0 keeps them all.
inline void draw_points(Scene& s, Eigen::Index n) {
  s.rows = s.used_rows;
  if (n > 0 && Eigen::Index(s.rows.size()) > n) {
    std::mt19937_64 rng(0);
    for (std::size_t k = 0; k < std::size_t(n); ++k)  // partial Fisher–Yates
      std::swap(s.rows[k], s.rows[k + std::size_t(rng() % (s.rows.size() - k))]);
    s.rows.resize(std::size_t(n));
    std::sort(s.rows.begin(), s.rows.end());
  }
  s.P.resize(Eigen::Index(s.rows.size()), 3);
  for (std::size_t r = 0; r < s.rows.size(); ++r)
    s.P.row(Eigen::Index(r)) = s.in.points.row(s.rows[r]);
}

/// Every used point's label: its own when the network ran on it, else its nearest drawn point's.
inline void spread_labels(Scene& s) {
  if (!s.used_label.empty()) return;  // the user's labels
  if (s.rows.size() == s.used_rows.size()) {
    s.used_label = s.seg.part_label;
    return;
  }
  Points Q(Eigen::Index(s.used_rows.size()), 3);
  for (std::size_t r = 0; r < s.used_rows.size(); ++r)
    Q.row(Eigen::Index(r)) = s.in.points.row(s.used_rows[r]);
  Eigen::Matrix<Eigen::Index, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> nearest;
  Points d2;
  gmap::KnnWorkspace<double> ws;
  gmap::knn(s.P, Q, 1, nearest, d2, ws);
  s.used_label.resize(s.used_rows.size());
  for (std::size_t r = 0; r < s.used_rows.size(); ++r)
    s.used_label[r] = s.seg.part_label[std::size_t(nearest(Eigen::Index(r), 0))];
}

/// Segments s.P with the network of `weights` (Seg-Net; the user's labels instead when s.in has
/// them) and estimates every part's joint (Para-Net). s.in, s.rows and s.P must be set.
inline void perceive_with_network(Scene& s, const std::string& weights) {
  if (!fs::is_regular_file(weights))
    bad("--weights '" + weights + "' is not a file; pass a gmap-train export");
  gmap::io::Metadata meta;
  gmap::io::read_safetensors(weights, &meta);
  s.afford_net = meta["train.run"].find("|afford|") != std::string::npos;
  gmap::GmapPerception<double> perception{fs::path(weights)};
  s.network = perception.network();
  gmap::Segmentation<double> seg = perception.segment(s.P);
  auto out = *perception.last();  // the network's output: labels, classes, features, frame
  if (!s.in.user_label.empty()) {
    // The user's parts: labels as given (renumbered 1..K), Para-Net's joints for them.
    int kmax = 0;
    std::vector<int> user;
    for (Eigen::Index r : s.rows) {
      user.push_back(int(s.in.user_label[std::size_t(r)]));
      kmax = std::max(kmax, user.back());
    }
    const auto map = detail::renumber(user, kmax);
    for (int& l : user) l = map[std::size_t(l)];
    // Every used point keeps its own label (a part none of whose points was drawn is static).
    for (Eigen::Index r : s.used_rows)
      s.used_label.push_back(map[std::size_t(s.in.user_label[std::size_t(r)])]);
    out.part_label = user;
    out.part_class.assign(std::size_t(*std::max_element(map.begin(), map.end())), 1);
    seg.part_label = user;
    seg.semantic.assign(out.part_class.size(), "");
    s.source = "your labels with Para-Net's joints";
  } else {
    const auto map = detail::renumber(seg.part_label, seg.instances());
    std::vector<int> cls;
    std::vector<std::string> semantic;
    for (std::size_t l = 1; l < map.size(); ++l)
      if (map[l] > 0) cls.push_back(out.part_class[l - 1]), semantic.push_back(seg.semantic[l - 1]);
    for (int& l : seg.part_label) l = map[std::size_t(l)];
    out.part_label = seg.part_label;
    out.part_class = cls;
    seg.semantic = semantic;
    s.source = "GMAP (" + weights + ")";
  }
  std::vector<int> kappas;
  for (std::size_t k = 0; k < out.part_class.size(); ++k) kappas.push_back(int(k) + 1);
  const auto joints = s.network->estimate_joints(out, kappas);
  s.parts.clear();
  for (std::size_t k = 0; k < joints.size(); ++k)
    s.parts.push_back({int(k) + 1, part_name(seg.semantic[k], joints[k]), joints[k]});
  s.seg = std::move(seg);
  spread_labels(s);
}

/// A scene of every point of P (all used), seen by `camera`, not yet perceived.
inline Scene scene_of(const Points& P, const std::optional<View>& camera) {
  Scene s;
  s.in.points = P;
  s.in.valid.assign(std::size_t(P.rows()), 1);
  s.in.camera = camera;
  find_used(s.in, s.used_rows);
  draw_points(s, 0);
  return s;
}

/// Perceives the input (see the file comment).
/// @param[in] perception_dir  an earlier `gmap perceive` output to reuse, or empty
/// @param[in] points          the network's points (see draw_points), 0 = all
inline Scene perceive_scene(const Source& src, const std::string& weights,
                            const std::string& perception_dir, Eigen::Index points) {
  Scene s;
  s.in = read_input(src);
  find_used(s.in, s.used_rows);
  draw_points(s, points);
  const Eigen::Isometry3d T =
      src.pose.empty() ? Eigen::Isometry3d::Identity() : parse_pose(src.pose);
  if (!perception_dir.empty()) {
    if (!src.labels.empty()) bad("pass --labels or --perception, not both");
    detail::read_perception(perception_dir, T, !src.pose.empty(), s);
    s.source = "read from " + perception_dir;
    return s;
  }
  perceive_with_network(s, weights);
  return s;
}

}  // namespace gmap_tool
