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
// demo: apps/gmap/demo.hpp (the README's main command).
// Exit codes: 0 done; 1 a bad file or argument (the message names it; nothing is written);
// 2 any other failure; 3 (plan) no collision-free contact on the commanded part (nothing
// written); 4 (plan) the plan was written but its full check (retreat included) collides;
// CLI11's own codes (105, 106, 109, ...) for malformed command lines.
#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

#include "plan_scene.hpp"
#if defined(GMAP_TOOL_HAS_DEMO)
#include "demo.hpp"
#endif

namespace {

using namespace gmap_tool;

struct Options {
  Source src;
  std::string weights = GMAP_DEFAULT_WEIGHTS, out, picture, command, perception;
  bool json = false, geometric = false;
  std::string points = "8192";
};

/// The whole of `v` as an integer of type Int (std::from_chars: no sign for an unsigned type, no
/// leading blanks, nothing after the digits; CLI11's own conversion accepts "-1" for an
/// unsigned option and saturates out-of-range values).
/// @throws gmap::invalid_argument naming the option `k`, the value and what it takes
template <class Int>
Int parse_integer(const std::string& k, const std::string& v, const char* what,
                  const char* example) {
  Int x{};
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  const std::string fix = "; pass e.g. " + k + " " + example;
  if (ec == std::errc::result_out_of_range)
    bad(k + " '" + v + "' is out of range for " + what + fix);
  if (v.empty() || ec != std::errc() || end != v.data() + v.size())
    bad(k + " '" + v + "' is not " + what + fix);
  return x;
}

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

Eigen::Index points_of(const Options& o) {
  return Eigen::Index(
      parse_integer<unsigned long>("--points", o.points, "a non-negative integer", "8192"));
}

Eigen::Isometry3d pose_of(const Options& o) {
  return o.src.pose.empty() ? Eigen::Isometry3d::Identity() : parse_pose(o.src.pose);
}

int perceive(const Options& o) {
  check_outputs(o);
  const Eigen::Isometry3d T = pose_of(o);
  const bool base = !o.src.pose.empty();
  const Scene s = perceive_scene(o.src, o.weights, "", points_of(o));
  std::optional<Canvas> picture;
  if (!o.picture.empty()) {
    const PictureInput pic = picture_of(s);
    picture = draw_picture(pic, view_of(s, pic));
  }
  const fs::path dir = make_out(o.out);
  write_perception(s, dir, T, base);
  if (picture) write_png(o.picture, *picture);
  if (o.json) {
    std::printf(
        "{\"labels\": %s, \"points\": %zu, \"valid\": %zu, \"network_points\": %zu, "
        "\"perception\": %s}\n",
        gmap::detail::json::quote((dir / "labels.npy").string()).c_str(), s.in.valid.size(),
        s.used_rows.size(), s.rows.size(), perception_json(s, T, base).c_str());
  } else {
    std::printf("gmap perceive: %zu points (%zu used, the network on %zu), %zu parts (%s)\n",
                s.in.valid.size(), s.used_rows.size(), s.rows.size(), s.parts.size(),
                s.source.c_str());
    for (const auto& p : s.parts)
      std::printf("  part %d: %s, s = %.2f of L = %.3f\n", p.label, p.name.c_str(), p.joint.state,
                  p.joint.range);
    std::printf("wrote %s/{labels.npy,perception.json,labels.ply}%s%s\n", o.out.c_str(),
                o.picture.empty() ? "" : " and ", o.picture.c_str());
  }
  return 0;
}

int plan(const Options& o) {
  check_outputs(o);
  const gmap::Command cmd = gmap::Command::parse(o.command);
  const Eigen::Isometry3d T = pose_of(o);
  const bool base = !o.src.pose.empty();
  const Scene s = perceive_scene(o.src, o.weights, o.perception, points_of(o));
  const ScenePlan p = plan_scene(s, cmd, o.geometric);
  const auto& r = p.result;
  const PicturePart& part = s.parts[r.part];
  if (!r.found) {
    std::fprintf(stderr,
                 "[gmap] gmap plan: none of the %zu contacts tried on part %d (%s) is "
                 "collision-free; nothing written (look from closer or another side)\n",
                 r.candidates, part.label, part.name.c_str());
    return 3;
  }
  const std::string json = write_plan(s, p, o.command, T, base, o.out, o.picture);
  if (o.json) {
    std::printf("%s", json.c_str());
  } else {
    const Eigen::Vector3d c = T * Eigen::Vector3d(r.T_contact.translation());
    std::printf("gmap plan: \"%s\" -> part %d (%s), s = %.2f -> s' = %.2f, %s (%s)\n",
                o.command.c_str(), part.label, part.name.c_str(), r.joint.state, r.s_target,
                r.mode == gmap::ContactMode::pull ? "pull" : "push", s.source.c_str());
    std::printf("  contact (%.3f %.3f %.3f) m, score %.3f (%s); %zu waypoints, %.2f s\n", c.x(),
                c.y(), c.z(), r.score, p.afford_net ? "Afford-Net" : "geometric leverage",
                r.plan.waypoints.size(), r.plan.duration());
    std::printf("  collision check: %s\n", check_summary(p).c_str());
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
  app->add_option("--points", o.points,
                  "the network and planner run on at most N of the points, drawn uniformly (as "
                  "it was trained); the others get their nearest drawn point's label; 0 = all");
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
  DemoOptions d;
  d.weights = GMAP_DEFAULT_WEIGHTS;
  CLI::App* m = app.add_subcommand("demo",
                                   "the README's main job: a generated or PartNet-Mobility "
                                   "object, rendered, perceived and planned");
  m->add_option("--category", d.category,
                "storage_furniture, microwave, oven, dishwasher, refrigerator, safe, table, "
                "washing_machine");
  m->add_option("--urdf", d.urdf, "a PartNet-Mobility folder (mobility.urdf) instead");
  std::string seed = "7", demo_points = "8192";
  m->add_option("--seed", seed, "the object, joint state and viewpoint seed (default 7)");
  m->add_option("--command", d.command, "what to do (as for gmap plan)");
  m->add_option("--points", demo_points, "points sampled from the depth image (default 8192)");
  m->add_option("--out", d.out, "the output folder (default: out)");
  m->add_option("--weights", d.weights, "a gmap-train export (default: the shipped GMAP-Tiny)");
  m->add_flag("--ground-truth", d.ground_truth, "perceive with the renderer's ground truth");
  m->add_flag("--geometric-affordance", d.geometric,
              "score contacts by the geometric leverage even when the weights hold an Afford-Net");
  m->add_flag("!--no-picture", d.picture, "do not draw out/picture.png");
  m->add_flag("--json", d.json,
              "print the report (comparison with the ground truth, plan.json) as JSON on stdout; "
              "the text goes to stderr");
  m->footer(
      "Examples:\n  gmap demo\n  gmap demo --category table --seed 3 --command \"open the drawer "
      "to 50%\"\n  gmap demo --urdf ../shared/data/partnet_mobility/7128 --command \"open it\"");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    if (m->parsed()) {
#if defined(GMAP_TOOL_HAS_DEMO)
      d.seed = parse_integer<unsigned long>("--seed", seed, "a non-negative integer", "7");
      d.points = parse_integer<long>("--points", demo_points, "an integer", "8192");
      return demo(d);
#else
      bad("demo needs a gmap built with Embree (Debian: apt-get install libembree-dev)");
#endif
    }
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
