// gmap: GMAP on a robot's own data (issue 20). docs/cli.md documents every verb and flag.
//
//   gmap perceive INPUT [--weights FILE] --out DIR [--picture PNG] [--json]
//   gmap plan     INPUT --command TEXT [--perception DIR] [--weights FILE] --out DIR
//                 [--picture PNG] [--geometric-affordance] [--json]
//   INPUT = (--cloud FILE [--labels NPY] | --depth PNG --intrinsics JSON [--mask PNG] [--roi R])
//           [--T-base-camera T]
//
// perceive: segmentation (Seg-Net) and every part's joint (Para-Net) with the shipped GMAP-Tiny
// weights, written only once everything has been computed:
//   DIR/labels.npy       int64 per input point, in the input's order: 0 static, k the k-th entry
//                        of perception.json's parts, -1 an unused input point (NaN, PCD's
//                        organized clouds, --labels -1); for a depth image the points are its
//                        valid pixels in row-major order and DIR/pixels.npy gives each one's
//                        index v·width + u;
//   DIR/perception.json  {"frame": …, "parts": [{"label": 1, "semantic": "door", "type":
//                        "revolute", "axis": [x, y, z], "origin": [x, y, z], "state": s,
//                        "range": L}, …]} in metres and radians (state s ∈ [0, 1] of range L);
//   DIR/labels.ply       the used points coloured by part (static grey).
// plan: perceive (or read DIR of an earlier perceive with --perception), then gmap::Pipeline
// (the commanded part, contacts scored by Afford-Net when the weights hold one, else by the
// geometric leverage; the best collision-free one; the eq. 18–19 plan and its FCL check); writes
// the perceive files and DIR/plan.json, DIR/plan.csv.
// The network and the planner run on the cloud in the camera's optical frame (x right, y down,
// z forward: the frame the network was trained in and "left"/"top" refer to); with
// --T-base-camera every output is in the robot's base frame, p_base = T · p_camera (16 numbers
// row-major, or "x,y,z,qx,qy,qz,qw" as ROS's tf2 prints it).
// Exit codes: 0 done; 1 a bad file or argument (the message names it; nothing is written);
// 2 any other failure; 3 (plan) no collision-free contact on the commanded part (nothing
// written); 4 (plan) the plan was written but its full check (retreat included) collides;
// CLI11's own codes (105, 106, 109, ...) for malformed command lines.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

#include "gmap/kinematics/command.hpp"
#include "gmap/pipeline/gmap_affordance.hpp"
#include "gmap/pipeline/pipeline.hpp"
#include "outputs.hpp"
#include "perceive_scene.hpp"
#include "picture.hpp"

namespace {

using namespace gmap_tool;

struct Options {
  Source src;
  std::string weights = GMAP_DEFAULT_WEIGHTS, out, picture, command, perception;
  bool json = false, geometric = false;
};

/// The perception as a gmap::Pipeline policy: the scene's segmentation and joints.
struct ScenePerception {
  const Scene* scene;
  gmap::Segmentation<double> segment(const gmap::PointCloud<double>&) const { return scene->seg; }
  gmap::Joint<double> estimate_joint(const gmap::PointCloud<double>&,
                                     const gmap::Segmentation<double>&, int kappa) const {
    return scene->parts[std::size_t(kappa - 1)].joint;
  }
};

/// Checks before any work that the outputs can be written.
void check_outputs(const Options& o) {
  if (!o.picture.empty()) {
#if !defined(GMAP_HAS_STB)
    bad("--picture needs a gmap built with stb (Debian: apt-get install libstb-dev)");
#endif
    if (fs::path(o.picture).extension() != ".png")
      bad("--picture '" + o.picture + "': pass a file name ending in .png");
    if (fs::is_directory(o.picture)) bad("--picture '" + o.picture + "' is a folder; pass a file");
  }
  if (fs::exists(o.out) && !fs::is_directory(o.out))
    bad("--out '" + o.out + "' is a file; pass a folder (it is created if missing)");
}

fs::path make_out(const std::string& out) {
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out))
    bad("cannot create the folder --out '" + out + "'" + (ec ? " (" + ec.message() + ")" : ""));
  return fs::path(out);
}

Eigen::Isometry3d pose_of(const Options& o) {
  return o.src.pose.empty() ? Eigen::Isometry3d::Identity() : parse_pose(o.src.pose);
}

/// The picture's view: the depth camera, or one fitted to the cloud.
View view_of(const Scene& s) { return s.in.camera ? *s.in.camera : fit_view(s.P); }

PictureInput picture_of(const Scene& s) {
  PictureInput pic;
  pic.cloud = &s.P;
  pic.label = s.seg.part_label;
  pic.parts = s.parts;
  return pic;
}

void write_perception(const Scene& s, const fs::path& dir, const Eigen::Isometry3d& T, bool base) {
  const auto labels = input_labels(s);
  gmap::io::write_npy(dir / "labels.npy", labels.data(), {std::int64_t(labels.size())});
  if (!s.in.pixels.empty())
    gmap::io::write_npy(dir / "pixels.npy", s.in.pixels.data(), {std::int64_t(s.in.pixels.size())});
  gmap::io::detail::write_file_atomic(dir / "perception.json", perception_json(s, T, base),
                                      "gmap perceive");
  write_labels_ply(dir / "labels.ply", s, T);
}

int perceive(const Options& o) {
  check_outputs(o);
  const Eigen::Isometry3d T = pose_of(o);
  const Scene s = perceive_scene(o.src, o.weights, "");
  std::optional<Canvas> picture;
  if (!o.picture.empty()) picture = draw_picture(picture_of(s), view_of(s));
  const fs::path dir = make_out(o.out);
  write_perception(s, dir, T, !o.src.pose.empty());
  if (picture) write_png(o.picture, *picture);
  if (o.json) {
    std::printf("{\"labels\": %s, \"points\": %zu, \"valid\": %zu, \"perception\": %s}\n",
                gmap::detail::json::quote((dir / "labels.npy").string()).c_str(), s.in.valid.size(),
                s.rows.size(), perception_json(s, T, !o.src.pose.empty()).c_str());
  } else {
    std::printf("gmap perceive: %zu points (%zu used), %zu parts (%s)\n", s.in.valid.size(),
                s.rows.size(), s.parts.size(), s.source.c_str());
    for (const auto& p : s.parts)
      std::printf("  part %d: %s, s = %.2f of L = %.3f\n", p.label, p.name.c_str(), p.joint.state,
                  p.joint.range);
    std::printf("wrote %s/{labels.npy,perception.json,labels.ply}%s%s\n", o.out.c_str(),
                o.picture.empty() ? "" : " and ", o.picture.c_str());
  }
  return 0;
}

template <class Affordance>
gmap::PipelineResult<double> run_pipeline(const Scene& s, const gmap::Command& cmd,
                                          Affordance affordance) {
  gmap::Pipeline<double, ScenePerception, Affordance> pipeline{ScenePerception{&s},
                                                               std::move(affordance)};
  return pipeline.run(s.P, cmd);  // viewpoint: the camera centre, the origin
}

int plan(const Options& o) {
  check_outputs(o);
  const gmap::Command cmd = gmap::Command::parse(o.command);
  const Eigen::Isometry3d T = pose_of(o);
  const bool base = !o.src.pose.empty();
  const Scene s = perceive_scene(o.src, o.weights, o.perception);
  const bool afford_net = s.network && s.afford_net && !o.geometric;
  const gmap::PipelineResult<double> r =
      afford_net ? run_pipeline(s, cmd, gmap::GmapAffordance<double>(s.network))
                 : run_pipeline(s, cmd, gmap::GeometricAffordance<double>());
  const PicturePart& part = s.parts[r.part];
  if (!r.found) {
    std::fprintf(stderr,
                 "[gmap] gmap plan: none of the %zu contacts tried on part %d (%s) is "
                 "collision-free; nothing written (look from closer or another side)\n",
                 r.candidates, part.label, part.name.c_str());
    return 3;
  }
  PlanReport report;
  report.command = o.command;
  report.result = &r;
  report.part = &part;
  report.semantic = s.seg.semantic[r.part];
  report.gripper_open = gmap::PipelineOptions<double>{}.gripper.opening;
  report.clearance_cap = gmap::PipelineOptions<double>{}.check.clearance_cap;
  std::optional<Canvas> picture;
  if (!o.picture.empty()) {
    PictureInput pic = picture_of(s);
    pic.commanded = part.label;
    pic.scored_rows = r.part_rows;
    pic.score = r.part_score;
    pic.plan = &r.plan;
    pic.T_contact = r.T_contact;
    char title[256];
    std::snprintf(title, sizeof title, "\"%s\": part %d, s %.2f -> %.2f, %s, %s", o.command.c_str(),
                  part.label, r.joint.state, r.s_target,
                  r.mode == gmap::ContactMode::pull ? "pull" : "push",
                  r.check.collision_free ? "collision-free" : "COLLIDES");
    pic.title = title;
    picture = draw_picture(pic, view_of(s));
  }
  const std::string json = plan_json(report, T, base), csv = plan_csv(report, T);
  const fs::path dir = make_out(o.out);
  write_perception(s, dir, T, base);
  gmap::io::detail::write_file_atomic(dir / "plan.json", json, "gmap plan");
  gmap::io::detail::write_file_atomic(dir / "plan.csv", csv, "gmap plan");
  if (picture) write_png(o.picture, *picture);
  if (o.json) {
    std::printf("%s", json.c_str());
  } else {
    const Eigen::Vector3d c = T * Eigen::Vector3d(r.T_contact.translation());
    std::printf("gmap plan: \"%s\" -> part %d (%s), s = %.2f -> s' = %.2f, %s (%s)\n",
                o.command.c_str(), part.label, part.name.c_str(), r.joint.state, r.s_target,
                r.mode == gmap::ContactMode::pull ? "pull" : "push", s.source.c_str());
    std::printf("  contact (%.3f %.3f %.3f) m, score %.3f (%s); %zu waypoints, %.2f s\n", c.x(),
                c.y(), c.z(), r.score, afford_net ? "Afford-Net" : "geometric leverage",
                r.plan.waypoints.size(), r.plan.duration());
    std::printf(
        "  collision check: %s, minimum clearance %s%.3f m\n",
        r.check.collision_free ? "collision-free" : "COLLIDES",
        std::isfinite(r.check.min_clearance) ? "" : "> ",
        std::isfinite(r.check.min_clearance) ? r.check.min_clearance : report.clearance_cap);
    std::printf("wrote %s/{plan.json,plan.csv,perception.json,labels.npy,labels.ply}%s%s\n",
                o.out.c_str(), o.picture.empty() ? "" : " and ", o.picture.c_str());
  }
  return r.check.collision_free ? 0 : 4;
}

void add_input(CLI::App* app, Options& o) {
  app->add_option("--cloud", o.src.cloud,
                  "the cloud: .ply, .pcd or .npy (N×3), metres, camera frame");
  app->add_option("--labels", o.src.labels,
                  "your segmentation: .npy of one int per point (0 static, k part k, -1 unused)");
  app->add_option("--depth", o.src.depth, "a 16-bit depth PNG (with --intrinsics)");
  app->add_option("--intrinsics", o.src.intrinsics,
                  "camera intrinsics JSON (librealsense or Open3D layout, with depth_scale)");
  app->add_option("--mask", o.src.mask, "an 8-bit PNG of the depth image's size; 0 = drop pixel");
  app->add_option("--roi", o.src.roi, "keep the pixels u0 <= u < u1, v0 <= v < v1: u0,v0,u1,v1");
  app->add_option("--T-base-camera", o.src.pose,
                  "the camera's pose in the robot's base frame: 16 numbers (row-major 4x4) or "
                  "x,y,z,qx,qy,qz,qw; outputs are then in the base frame");
  app->add_option("--weights", o.weights, "a gmap-train export (default: the shipped GMAP-Tiny)");
  app->add_option("--out", o.out, "the output folder (created if missing)")->required();
  app->add_option("--picture", o.picture, "also draw the result from the camera as this PNG");
  app->add_flag("--json", o.json, "print the result as JSON on stdout");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gmap: GMAP on your own point clouds and depth images (docs/cli.md)"};
  app.require_subcommand(1);
  Options o;
  CLI::App* p = app.add_subcommand("perceive", "segmentation and joints of every part");
  add_input(p, o);
  p->footer(
      "Examples:\n  gmap perceive --cloud scan.ply --out result --picture result/seen.png\n"
      "  gmap perceive --depth depth.png --intrinsics intrinsics.json --out result --json");
  CLI::App* q = app.add_subcommand("plan", "perceive, then a collision-checked gripper plan");
  add_input(q, o);
  q->add_option("--command", o.command,
                "what to do: \"open the left door to 80%\", \"pull out the top drawer halfway\", "
                "or the JSON form {\"part\": 2, \"target\": 0.4}")
      ->required();
  q->add_option("--perception", o.perception,
                "reuse an earlier `gmap perceive --out DIR` of the same input instead of the "
                "network");
  q->add_flag("--geometric-affordance", o.geometric,
              "score contacts by the geometric leverage even when the weights hold an Afford-Net");
  q->footer(
      "Examples:\n  gmap plan --cloud scan.ply --command \"open the fridge to 30%\" --out plan\n"
      "  gmap plan --depth depth.png --intrinsics intrinsics.json --command \"pull out the top "
      "drawer halfway\" --T-base-camera 0.5,0,0.8,0,0.7071068,0,0.7071068 --out plan "
      "--picture plan/plan.png");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return p->parsed() ? perceive(o) : plan(o);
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
