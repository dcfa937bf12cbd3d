// The gmap tool's files (issue 20, §2–3): perception.json, labels.npy/ply, plan.json, plan.csv
// and the picture. Each is built in memory first and written to a temporary then renamed, so a
// failed write leaves the previous file.
#pragma once

#include <Eigen/Geometry>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "gmap/io/color_matrix.hpp"
#include "gmap/io/dataset.hpp"
#include "gmap/io/npy.hpp"
#include "gmap/io/ply.hpp"
#include "gmap/kinematics/plan.hpp"
#include "gmap/pipeline/pipeline.hpp"
#include "perceive_scene.hpp"
#if defined(GMAP_HAS_STB)
#include <stb_image_write.h>
#endif

namespace gmap_tool {

using gmap::io::detail::json_number;
using gmap::io::detail::json_vec3;

inline const char* phase_name(gmap::PlanPhase p) {
  return p == gmap::PlanPhase::approach     ? "approach"
         : p == gmap::PlanPhase::articulate ? "articulate"
                                            : "retreat";
}
/// A quaternion as [x, y, z, w] (ROS's order).
inline std::string json_quat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return "[" + json_number(q.x()) + ", " + json_number(q.y()) + ", " + json_number(q.z()) + ", " +
         json_number(q.w()) + "]";
}

/// One part of perception.json, moved to the output frame by T.
inline std::string part_json(const PicturePart& p, const std::string& semantic,
                             const Eigen::Isometry3d& T) {
  std::ostringstream js;
  js << "{\"label\": " << p.label << ", \"semantic\": " << gmap::detail::json::quote(semantic)
     << ", \"type\": \"" << type_name(p.joint.type)
     << "\", \"axis\": " << json_vec3((T.linear() * p.joint.axis).normalized())
     << ", \"origin\": " << json_vec3(T * p.joint.origin)
     << ", \"state\": " << json_number(p.joint.state)
     << ", \"range\": " << json_number(p.joint.range) << "}";
  return js.str();
}

inline std::string perception_json(const Scene& s, const Eigen::Isometry3d& T, bool base) {
  std::ostringstream js;
  js << "{\n  \"frame\": \"" << (base ? "base" : "camera") << "\",\n  \"parts\": [";
  for (std::size_t k = 0; k < s.parts.size(); ++k)
    js << (k ? ",\n    " : "\n    ") << part_json(s.parts[k], s.seg.semantic[k], T);
  js << (s.parts.empty() ? "]\n}\n" : "\n  ]\n}\n");
  return js.str();
}

/// labels.npy's values: one per input point, −1 for the unused ones.
inline std::vector<std::int64_t> input_labels(const Scene& s) {
  std::vector<std::int64_t> labels(s.in.valid.size(), -1);
  for (std::size_t r = 0; r < s.used_rows.size(); ++r)
    labels[std::size_t(s.used_rows[r])] = s.used_label[r];
  return labels;
}

/// What `gmap plan` computed, for plan.json and plan.csv.
struct PlanReport {
  std::string command;
  const gmap::PipelineResult<double>* result = nullptr;
  const PicturePart* part = nullptr;
  std::string semantic;
  double gripper_open = 0.08;  ///< finger gap before the grasp and after the release, metres
  /// Clearances are measured up to this distance; min_clearance is null (JSON) when the plan
  /// stays farther than it from the static points everywhere.
  double clearance_cap = 0.05;
  /// The picture's view, when one was drawn: plan.json says where its pixels are.
  std::optional<View> picture;
};

/// The finger gap the gripper is commanded to at a waypoint: open while approaching and
/// retreating; closed (0: the fingers stop on the handle) while pulling, open while pushing.
inline double gripper_width(const PlanReport& r, gmap::PlanPhase phase) {
  if (phase == gmap::PlanPhase::articulate && r.result->mode == gmap::ContactMode::pull) return 0;
  return r.gripper_open;
}

inline std::string plan_json(const PlanReport& r, const Eigen::Isometry3d& T, bool base) {
  const auto& res = *r.result;
  std::ostringstream js;
  js << "{\n  \"frame\": \"" << (base ? "base" : "camera")
     << "\",\n  \"command\": " << gmap::detail::json::quote(r.command)
     << ",\n  \"part\": " << part_json(*r.part, r.semantic, T)
     << ",\n  \"target_state\": " << json_number(res.s_target) << ",\n  \"action\": \""
     << (res.mode == gmap::ContactMode::pull ? "pull" : "push") << "\",\n  \"contact\": {"
     << "\"position\": " << json_vec3(T * Eigen::Vector3d(res.T_contact.translation()))
     << ", \"quaternion\": " << json_quat(T.linear() * res.T_contact.linear())
     << ", \"score\": " << json_number(res.score)
     << "},\n  \"collision\": {\"free\": " << (res.check.collision_free ? "true" : "false")
     << ", \"min_clearance\": " << json_number(res.check.min_clearance)
     << ", \"clearance_cap\": " << json_number(r.clearance_cap)
     << "},\n  \"duration\": " << json_number(res.plan.duration()) << ",\n";
  if (r.picture) {
    // Pixel (u, v) of the picture's view (its left width × height pixels) shows the camera-frame
    // point p at (fx·x/z + cx, fy·y/z + cy), x = T_view_camera · p.
    const View& v = *r.picture;
    js << "  \"picture\": {\"width\": " << v.width << ", \"height\": " << v.height
       << ", \"fx\": " << json_number(v.fx) << ", \"fy\": " << json_number(v.fy)
       << ", \"cx\": " << json_number(v.cx) << ", \"cy\": " << json_number(v.cy)
       << ", \"T_view_camera\": [";
    for (int i = 0; i < 16; ++i)
      js << (i ? ", " : "") << json_number(v.T_view_cloud.matrix()(i / 4, i % 4));
    js << "]},\n";
  }
  js << "  \"waypoints\": [";
  const auto& w = res.plan.waypoints;
  for (std::size_t k = 0; k < w.size(); ++k) {
    const Eigen::Isometry3d X = T * w[k].T_world_ee.isometry();
    js << (k ? ",\n    " : "\n    ") << "{\"t\": " << json_number(w[k].time) << ", \"phase\": \""
       << phase_name(w[k].phase) << "\", \"state\": " << json_number(w[k].state)
       << ", \"position\": " << json_vec3(X.translation())
       << ", \"quaternion\": " << json_quat(X.linear())
       << ", \"gripper\": " << json_number(gripper_width(r, w[k].phase)) << "}";
  }
  js << "\n  ]\n}\n";
  return js.str();
}

inline std::string plan_csv(const PlanReport& r, const Eigen::Isometry3d& T) {
  std::ostringstream f;
  f.precision(9);
  f << "t,phase,state,x,y,z,qx,qy,qz,qw,gripper\n";
  for (const auto& w : r.result->plan.waypoints) {
    const Eigen::Isometry3d X = T * w.T_world_ee.isometry();
    const Eigen::Quaterniond q(X.linear());
    const Eigen::Vector3d t = X.translation();
    f << w.time << ',' << phase_name(w.phase) << ',' << w.state << ',' << t.x() << ',' << t.y()
      << ',' << t.z() << ',' << q.x() << ',' << q.y() << ',' << q.z() << ',' << q.w() << ','
      << gripper_width(r, w.phase) << '\n';
  }
  return f.str();
}

/// The valid points (output frame) coloured by part, as labels.ply.
inline void write_labels_ply(const fs::path& file, const Scene& s, const Eigen::Isometry3d& T) {
  const Eigen::Index n = Eigen::Index(s.used_rows.size());
  Points Pout(n, 3);
  gmap::io::ColorMatrix C(n, 3);
  for (Eigen::Index r = 0; r < n; ++r) {
    Pout.row(r) =
        (T * Eigen::Vector3d(s.in.points.row(s.used_rows[std::size_t(r)]).transpose())).transpose();
    const Rgb c = colour::part(s.used_label[std::size_t(r)]);
    C(r, 0) = c.r, C(r, 1) = c.g, C(r, 2) = c.b;
  }
  gmap::io::write_ply(file.string(), Pout, C);
}

/// The canvas as an RGB PNG (stb_image_write), written atomically.
inline void write_png(const fs::path& file, const Canvas& c) {
#if defined(GMAP_HAS_STB)
  std::string bytes;
  const auto rgb = c.bytes();
  auto append = [](void* ctx, void* data, int size) {
    static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), std::size_t(size));
  };
  if (!stbi_write_png_to_func(append, &bytes, c.width(), c.height(), 3, rgb.data(), 3 * c.width()))
    throw gmap::runtime_error("[gmap] gmap: encoding the picture failed");
  gmap::io::detail::write_file_atomic(file, bytes, "gmap --picture");
#else
  (void)file, (void)c;
  bad("--picture needs a gmap built with stb (Debian: apt-get install libstb-dev)");
#endif
}

}  // namespace gmap_tool
