// `gmap plan`'s planning and files (issue 20, §2–3), shared by `gmap demo`: gmap::Pipeline on a
// perceived Scene (camera frame), then plan.json, plan.csv, the perception files and the picture,
// in the output frame.
#pragma once

#include <cmath>
#include <cstdio>
#include <optional>
#include <string>

#include "gmap/kinematics/command.hpp"
#include "gmap/pipeline/gmap_affordance.hpp"
#include "gmap/pipeline/pipeline.hpp"
#include "outputs.hpp"
#include "perceive_scene.hpp"
#include "picture.hpp"

namespace gmap_tool {

/// The perception as a gmap::Pipeline policy: the scene's segmentation and joints.
struct ScenePerception {
  const Scene* scene;
  gmap::Segmentation<double> segment(const gmap::PointCloud<double>&) const { return scene->seg; }
  gmap::Joint<double> estimate_joint(const gmap::PointCloud<double>&,
                                     const gmap::Segmentation<double>&, int kappa) const {
    return scene->parts[std::size_t(kappa - 1)].joint;
  }
};

/// A plan of the scene for the command.
struct ScenePlan {
  gmap::PipelineResult<double> result;
  bool afford_net = false;  ///< contacts scored by Afford-Net (else the geometric leverage)
};

/// gmap::Pipeline on the scene (viewpoint: the camera centre, the origin): Afford-Net scores the
/// contacts when the scene's weights hold one and `geometric` is false.
/// @throws what Pipeline::run throws (no part matches, already there, ...)
inline ScenePlan plan_scene(const Scene& s, const gmap::Command& cmd, bool geometric) {
  ScenePlan p;
  p.afford_net = s.network && s.afford_net && !geometric;
  if (p.afford_net) {
    gmap::Pipeline<double, ScenePerception, gmap::GmapAffordance<double>> pipeline{
        ScenePerception{&s}, gmap::GmapAffordance<double>(s.network)};
    p.result = pipeline.run(s.P, cmd);
  } else {
    gmap::Pipeline<double, ScenePerception> pipeline{ScenePerception{&s}};
    p.result = pipeline.run(s.P, cmd);
  }
  return p;
}

/// The picture's view: from the depth camera (or the cloud's own optical frame, see fit_view),
/// zoomed so that the cloud, the axes and the plan's gripper fill 800 × 600 pixels.
inline View view_of(const Scene& s, const PictureInput& pic) {
  return zoom_to(s.in.camera ? *s.in.camera : fit_view(s.P), s.P, 800, 600, picture_extent(pic));
}

inline PictureInput picture_of(const Scene& s) {
  PictureInput pic;
  pic.cloud = &s.P;
  pic.label = s.seg.part_label;
  pic.parts = s.parts;
  return pic;
}

inline PictureInput picture_of(const Scene& s, const ScenePlan& p, const std::string& command) {
  const auto& r = p.result;
  const PicturePart& part = s.parts[r.part];
  PictureInput pic = picture_of(s);
  pic.commanded = part.label;
  pic.scored_rows = r.part_rows;
  pic.score = r.part_score;
  pic.plan = &r.plan;
  pic.T_contact = r.T_contact;
  char title[320];
  std::snprintf(title, sizeof title, "\"%s\": part %d, s %.2f -> %.2f, %s, %s", command.c_str(),
                part.label, r.joint.state, r.s_target,
                r.mode == gmap::ContactMode::pull ? "pull" : "push",
                r.check.collision_free ? "collision-free" : "COLLIDES");
  pic.title = title;
  return pic;
}

/// Creates the output folder.
inline fs::path make_out(const std::string& out) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out))
    bad("cannot create the folder --out '" + out + "'" + (ec ? " (" + ec.message() + ")" : ""));
  return fs::path(out);
}

/// labels.npy (pixels.npy), perception.json and labels.ply in `dir`.
inline void write_perception(const Scene& s, const fs::path& dir, const Eigen::Isometry3d& T,
                             bool base) {
  const auto labels = input_labels(s);
  gmap::io::write_npy(dir / "labels.npy", labels.data(), {std::int64_t(labels.size())});
  if (!s.in.pixels.empty())
    gmap::io::write_npy(dir / "pixels.npy", s.in.pixels.data(), {std::int64_t(s.in.pixels.size())});
  gmap::io::detail::write_file_atomic(dir / "perception.json", perception_json(s, T, base),
                                      "gmap perceive");
  write_labels_ply(dir / "labels.ply", s, T);
}

/// plan.json's report of a found plan.
inline PlanReport report_of(const Scene& s, const ScenePlan& p, const std::string& command) {
  PlanReport report;
  report.command = command;
  report.result = &p.result;
  report.part = &s.parts[p.result.part];
  report.semantic = s.seg.semantic[p.result.part];
  report.gripper_open = gmap::PipelineOptions<double>{}.gripper.opening;
  report.clearance_cap = gmap::PipelineOptions<double>{}.check.clearance_cap;
  return report;
}

/// Every file of a found plan: the perception's, plan.json, plan.csv and (when `picture` is not
/// empty) the picture. Everything is computed before the first file is written.
/// @return plan.json's text
inline std::string write_plan(const Scene& s, const ScenePlan& p, const std::string& command,
                              const Eigen::Isometry3d& T, bool base, const std::string& out,
                              const std::string& picture) {
  PlanReport report = report_of(s, p, command);
  std::optional<Canvas> canvas;
  if (!picture.empty()) {
    const PictureInput pic = picture_of(s, p, command);
    report.picture = view_of(s, pic);
    canvas = draw_picture(pic, *report.picture);
  }
  const std::string json = plan_json(report, T, base), csv = plan_csv(report, T);
  const fs::path dir = make_out(out);
  write_perception(s, dir, T, base);
  gmap::io::detail::write_file_atomic(dir / "plan.json", json, "gmap plan");
  gmap::io::detail::write_file_atomic(dir / "plan.csv", csv, "gmap plan");
  if (canvas) write_png(picture, *canvas);
  return json;
}

/// "collision-free, minimum clearance 0.012 m" (or "> 0.050 m" beyond the cap).
inline std::string check_summary(const ScenePlan& p) {
  const auto& c = p.result.check;
  const double cap = gmap::PipelineOptions<double>{}.check.clearance_cap;
  char buf[128];
  std::snprintf(buf, sizeof buf, "%s, minimum clearance %s%.3f m",
                c.collision_free ? "collision-free" : "COLLIDES",
                std::isfinite(c.min_clearance) ? "" : "> ",
                std::isfinite(c.min_clearance) ? c.min_clearance : cap);
  return buf;
}

}  // namespace gmap_tool
