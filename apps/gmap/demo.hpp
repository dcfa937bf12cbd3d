// `gmap demo` (issue 20, §2): GMAP end to end on one articulated object, from a depth image to a
// collision-checked gripper trajectory (paper, Figure 2 and "Trajectory Planning", eq. 18–19),
// with the ground truth printed beside the perception. The README's main command.
//
//   1. a procedurally generated object (default: storage furniture, seed 7), or a PartNet-Mobility
//      folder (--urdf), posed with its movable joints ajar and seen by a virtual D435-like depth
//      camera (Embree ray casting, depth noise);
//   2. the cloud is normalized (eq. 1) and cut into the paper's three patch scales (eq. 2);
//   3. perception — the segmentation and each part's joint — comes from the shipped GMAP-Tiny
//      weights (Seg-Net, Para-Net), printed next to the renderer's ground truth (mIoU; axis angle,
//      position and state errors of the commanded part); `--ground-truth` perceives with the
//      ground truth instead, and so does the demo, saying so, when the learned perception cannot
//      execute the command;
//   4. `gmap plan`'s planning: the commanded part, contacts scored by Afford-Net, the best
//      collision-free one against the static points (FCL octree), the eq. 18–19 plan;
//   5. the files of `gmap plan` in --out, the picture (--out/picture.png), and the camera's depth
//      image and intrinsics (--out/depth.png, --out/intrinsics.json) and the sampled cloud
//      (--out/cloud.ply) to replay with `gmap plan`.
// Exit codes as `gmap plan`'s: 0 a collision-free plan, 1 a refused input, 3 no collision-free
// contact (nothing written), 4 the plan's full check collides.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

#include "gmap/geometry.hpp"
#include "gmap/metrics/instance_iou.hpp"
#include "gmap/metrics/joint_errors.hpp"
#include "gmap/scene.hpp"
#include "gmap/scene/raycast_embree.hpp"
#include "plan_scene.hpp"
#if defined(GMAP_HAS_STB)
#include "gmap/io/depth_png.hpp"
#endif

namespace gmap_tool {

struct DemoOptions {
  std::string category = "storage_furniture";
  std::string urdf;  ///< a PartNet-Mobility folder instead of a generated object
  unsigned long seed = 7;
  std::string command = "open the left door to 80%";
  long points = 8192;
  std::string out = "out";
  std::string weights;
  bool ground_truth = false;
  bool geometric = false;
  bool picture = true;
  bool json = false;  ///< the report as JSON on stdout (the text goes to stderr)
};

namespace detail {

inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// The renderer's ground truth as a Scene: its labels (renumbered over the parts that have
/// points) and true joints.
inline Scene truth_scene(const gmap::scene::PointCloudSample<double>& sample,
                         const std::optional<View>& camera) {
  Scene s = scene_of(sample.points, camera);
  const auto map = renumber(sample.seg_label, int(sample.parts.size()));
  s.seg.part_label = sample.seg_label;
  for (int& l : s.seg.part_label) l = map[std::size_t(l)];
  s.used_label = s.seg.part_label;
  for (std::size_t k = 0; k < sample.parts.size(); ++k)
    if (map[k + 1] > 0) {
      const auto& g = sample.parts[k];
      s.seg.semantic.push_back(g.semantic);
      s.parts.push_back({map[k + 1], part_name(g.semantic, g.params), g.params});
    }
  s.seg.features.resize(s.P.rows(), 0);
  s.source = "the renderer's ground truth";
  return s;
}

}  // namespace detail

inline int demo(const DemoOptions& a) {
  using Clock = std::chrono::steady_clock;
  std::FILE* log = a.json ? stderr : stdout;
  std::string comparison = "null", fallback_json = "null";
  const auto t_start = Clock::now();
  std::fprintf(log, "gmap demo: GMAP (Zeng et al., AAAI 2025) on one articulated object\n\n");
  if (!a.ground_truth && !fs::is_regular_file(a.weights))
    throw gmap::runtime_error("[gmap] gmap demo: no weights at '" + a.weights +
                              "'; pass --weights FILE (gmap-train export) or --ground-truth");
  const gmap::Command cmd = gmap::Command::parse(a.command);

  // 1. Object, joint state and depth camera.
  const auto obj = a.urdf.empty() ? gmap::scene::generate_object<double>(
                                        gmap::scene::parse_category(a.category), a.seed)
                                  : gmap::scene::load_partnet_mobility<double>(a.urdf);
  Eigen::VectorXd s0 = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
  for (std::size_t j = 0; j < obj.joints.size(); ++j)
    if (gmap::scene::is_movable(obj.joints[j].type)) s0[Eigen::Index(j)] = 0.1;  // ajar
  const Eigen::VectorXd q = gmap::scene::joint_positions_from_states(obj, s0);
  const auto T_object_link = gmap::scene::forward_kinematics(obj, q);
  const auto [center, radius] = gmap::scene::bounding_sphere(obj, T_object_link);
  gmap::scene::ViewpointRange<double> range;
  range.azimuth_max = 0.35;  // a view from the front, as a robot facing the object has
  range.elevation_max = 0.5;
  const Eigen::Isometry3d T_camera_object =
      gmap::scene::random_viewpoint<double>(center, radius, a.seed, range);
  gmap::scene::EmbreeRaycaster raycaster;
  gmap::scene::PinholeCamera<double> camera;
  gmap::scene::DepthNoise<double> noise;
  gmap::scene::DepthImage image;
  gmap::scene::PointCloudSample<double> sample;
  auto t0 = Clock::now();
  gmap::scene::render_point_cloud(raycaster, obj, q, T_camera_object, camera, noise,
                                  Eigen::Index(a.points), a.seed, image, sample);
  std::fprintf(log, "[1] object  %s (%s%s): %zu links, %zu movable parts\n", obj.name.c_str(),
               obj.category.c_str(),
               a.urdf.empty() ? (", seed " + std::to_string(a.seed)).c_str() : ", PartNet-Mobility",
               obj.links.size(), sample.parts.size());
  std::fprintf(log, "    camera  %dx%d D435-like, %ld valid pixels -> %ld points (%.1f ms)\n",
               camera.width, camera.height, long(sample.valid_pixels), long(sample.points.rows()),
               detail::ms_since(t0));
  View view;
  view.width = camera.width, view.height = camera.height;
  view.fx = camera.fx, view.fy = camera.fy, view.cx = camera.cx, view.cy = camera.cy;

  // 2. GMAP's geometric front end: eq. 1 and eq. 2.
  t0 = Clock::now();
  const auto normalized = gmap::normalize(sample.points);
  const auto patches = gmap::multi_scale_patches(normalized.points, {{512, 32}, {256, 8}, {64, 8}});
  std::fprintf(log, "[2] normalize: centre (%.3f %.3f %.3f) m, radius %.3f m; patches",
               normalized.center.x(), normalized.center.y(), normalized.center.z(),
               normalized.scale);
  for (const auto& sc : patches.scales)
    std::fprintf(log, " %ldx%ld", long(sc.centers.rows()), long(sc.neighbors.cols()));
  std::fprintf(log, " (%.1f ms)\n", detail::ms_since(t0));

  // 3. Perception, beside the ground truth.
  const Scene truth = detail::truth_scene(sample, view);
  Scene learned;
  ScenePlan p;
  bool use_learned = false;
  std::string fallback;
  t0 = Clock::now();
  if (!a.ground_truth) {
    learned = scene_of(sample.points, view);
    perceive_with_network(learned, a.weights);
    std::fprintf(log, "[3] perception: %s, %.1f ms\n", learned.source.c_str(),
                 detail::ms_since(t0));
    const auto match = gmap::metrics::instance_miou(learned.seg.part_label, sample.seg_label);
    std::fprintf(log,
                 "    segmentation: %zu parts found, %zu true; mIoU %.1f%% against the renderer\n",
                 learned.parts.size(), sample.parts.size(), 100 * match.miou);
    try {
      p = plan_scene(learned, cmd, a.geometric);
      use_learned = p.result.found;
      if (!use_learned) fallback = "no collision-free contact on the perceived part";
    } catch (const std::exception& e) {  // any refusal of the learned perception's output
      fallback = e.what();
    }
    {
      // The commanded part, when one was chosen, against the true part it matches.
      if (!p.result.perception.parts.empty()) {
        const int kappa = int(p.result.part) + 1;
        const auto& j = learned.parts[p.result.part].joint;
        int t = -1;
        for (std::size_t k = 1; k < match.matched.size(); ++k)
          if (match.matched[k] == kappa) t = int(k);
        std::fprintf(log, "    commanded part %d (%s): s = %.2f, L = %.2f\n", kappa,
                     learned.parts[p.result.part].name.c_str(), j.state, j.range);
        if (t > 0) {
          const auto& g = sample.parts[std::size_t(t - 1)].params;
          std::fprintf(
              log,
              "    vs true part %d (IoU %.2f): axis %.1f deg, position %.3f m, state %.3f (%s)\n",
              t, match.iou[std::size_t(t)], gmap::metrics::axis_angle_error_deg(j.axis, g.axis),
              g.type == gmap::JointType::revolute
                  ? gmap::metrics::axis_position_error(j.origin, g.origin, g.axis)
                  : 0.0,
              std::abs(j.state - g.state), j.type == g.type ? "type right" : "type wrong");
          comparison =
              "{\"miou\": " + json_number(match.miou) + ", \"part\": " + std::to_string(kappa) +
              ", \"true_part\": " + std::to_string(t) +
              ", \"iou\": " + json_number(match.iou[std::size_t(t)]) + ", \"axis_error_deg\": " +
              json_number(gmap::metrics::axis_angle_error_deg(j.axis, g.axis)) +
              ", \"position_error_m\": " +
              json_number(g.type == gmap::JointType::revolute
                              ? gmap::metrics::axis_position_error(j.origin, g.origin, g.axis)
                              : 0.0) +
              ", \"state_error\": " + json_number(std::abs(j.state - g.state)) +
              ", \"type_right\": " + (j.type == g.type ? "true" : "false") + "}";
        } else {
          std::fprintf(log, "    it matches no true part\n");
        }
      }
    }
    if (!use_learned) fallback_json = gmap::detail::json::quote(fallback);
    if (!use_learned)
      std::fprintf(log,
                   "    the learned perception cannot execute the command (%s);\n"
                   "    planning with the renderer's ground truth instead\n",
                   fallback.c_str());
  } else {
    std::fprintf(log, "[3] perception: the renderer's ground truth (--ground-truth)\n");
  }
  if (!use_learned) p = plan_scene(truth, cmd, true);
  const Scene& s = use_learned ? learned : truth;
  const auto& r = p.result;
  const PicturePart& part = s.parts[r.part];

  // 4. The plan.
  std::fprintf(log,
               "[4] command \"%s\" -> part %d (%s), s = %.2f -> s' = %.2f: %s (%s perception)\n",
               a.command.c_str(), part.label, part.name.c_str(), r.joint.state, r.s_target,
               r.action == gmap::ContactMode::pull ? "pull" : "push",
               use_learned ? "learned" : "ground-truth");
  std::fprintf(log, "    joint o = (%.3f %.3f %.3f), u = (%.3f %.3f %.3f), L = %.3f %s\n",
               r.joint.axis.x(), r.joint.axis.y(), r.joint.axis.z(), r.joint.origin.x(),
               r.joint.origin.y(), r.joint.origin.z(), r.joint.range,
               r.joint.type == gmap::JointType::revolute ? "rad" : "m");
  std::fprintf(log, "    contacts: %zu candidates on %ld part points scored by %s\n", r.candidates,
               long(r.part_points), p.afford_net ? "Afford-Net" : "geometric leverage");
  if (!r.found) {
    std::fprintf(log, "    no collision-free contact: the command cannot be executed safely\n");
    return 3;
  }
  const Eigen::Vector3d c = r.T_contact.translation();
  std::fprintf(log, "    chose candidate %zu (score %.3f) at (%.3f %.3f %.3f): %s\n", r.chosen,
               r.score, c.x(), c.y(), c.z(), r.mode == gmap::ContactMode::pull ? "pull" : "push");
  const auto& plan = r.plan;
  std::fprintf(log,
               "    plan: %zu waypoints (%zu approach, %zu articulate, %zu retreat), %.2f s; %s\n",
               plan.waypoints.size(), plan.count(gmap::PlanPhase::approach),
               plan.count(gmap::PlanPhase::articulate), plan.count(gmap::PlanPhase::retreat),
               plan.duration(), check_summary(p).c_str());
  std::fprintf(log, "    %8s %-10s %5s %8s %8s %8s\n", "t [s]", "phase", "s", "x", "y", "z");
  const std::size_t stride = std::max<std::size_t>(1, plan.waypoints.size() / 12);
  for (std::size_t i = 0; i < plan.waypoints.size(); i += stride) {
    const auto& w = plan.waypoints[i];
    const Eigen::Vector3d t = w.T_world_ee.translation();
    std::fprintf(log, "    %8.3f %-10s %5.2f %8.3f %8.3f %8.3f\n", w.time, phase_name(w.phase),
                 w.state, t.x(), t.y(), t.z());
  }

  // 5. Files.
  bool picture = a.picture;
#if !defined(GMAP_HAS_STB)
  picture = false;
#endif
  const std::string png = (fs::path(a.out) / "picture.png").string();
  const std::string plan_text =
      write_plan(s, p, a.command, Eigen::Isometry3d::Identity(), false, a.out, picture ? png : "");
  std::fprintf(log, "\n[5] wrote %s/{plan.json,plan.csv,perception.json,labels.npy,labels.ply}%s\n",
               a.out.c_str(),
               picture ? ", picture.png" : " (no picture: gmap was built without stb)");
#if defined(GMAP_HAS_STB)
  // The camera's own output, as a RealSense recording would hold it: to replay with gmap plan.
  gmap::io::DepthPng depth;
  depth.width = image.width, depth.height = image.height;
  for (float z : image.depth)
    depth.raw.push_back(std::uint16_t(std::lround(std::clamp(z, 0.f, 65.f) * 1000)));
  gmap::io::write_depth_png(fs::path(a.out) / "depth.png", depth);
  char k[256];
  std::snprintf(k, sizeof k,
                "{\"width\": %d, \"height\": %d, \"fx\": %.17g, \"fy\": %.17g, \"ppx\": %.17g, "
                "\"ppy\": %.17g, \"coeffs\": [0, 0, 0, 0, 0], \"depth_scale\": 0.001}\n",
                camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy);
  gmap::io::detail::write_file_atomic(fs::path(a.out) / "intrinsics.json", k, "gmap demo");
  std::fprintf(log,
               "    and the camera's depth.png (millimetres) and intrinsics.json: replay with\n"
               "    gmap plan --depth %s/depth.png --intrinsics %s/intrinsics.json --command "
               "\"%s\" --out DIR\n",
               a.out.c_str(), a.out.c_str(), a.command.c_str());
#endif
  gmap::io::write_ply((fs::path(a.out) / "cloud.ply").string(), sample.points);
  std::fprintf(log,
               "    and the sampled cloud cloud.ply (camera frame): gmap plan --cloud %s/cloud.ply "
               "...\n",
               a.out.c_str());
  std::fprintf(log, "total %.1f ms\n", detail::ms_since(t_start));
  if (a.json)
    std::printf(
        "{\"object\": {\"name\": %s, \"category\": %s, \"source\": %s}, \"points\": %ld, "
        "\"perception\": \"%s\", \"fallback\": %s, \"vs_ground_truth\": %s, \"out\": %s, "
        "\"plan\": %s}\n",
        gmap::detail::json::quote(obj.name).c_str(),
        gmap::detail::json::quote(obj.category).c_str(),
        gmap::detail::json::quote(a.urdf.empty() ? "generated, seed " + std::to_string(a.seed)
                                                 : a.urdf)
            .c_str(),
        long(sample.points.rows()), use_learned ? "learned" : "ground truth", fallback_json.c_str(),
        comparison.c_str(), gmap::detail::json::quote(a.out).c_str(), plan_text.c_str());
  return r.check.collision_free ? 0 : 4;
}

}  // namespace gmap_tool
