// gmap-demo: GMAP end to end on one articulated object, from a depth image to a collision-checked
// gripper trajectory (paper, Figure 2 and "Trajectory Planning", eq. 18–19).
//
//   1. a procedurally generated object (default: storage furniture, seed 7) is posed at a random
//      joint state and seen by a virtual D435-like depth camera (Embree ray casting, depth noise);
//   2. the cloud is normalized (eq. 1) and cut into the paper's three patch scales (eq. 2:
//      FPS + KNN, each scale on the previous scale's centres); features of the coarsest patches
//      are propagated back to every point (PointNet++ 3-NN interpolation, the PFE step);
//   3. the command ("open the left door to 80%" by default) is parsed and names a part;
//   4. perception — the segmentation and each part's joint (type ρ, axis o, position u, state s,
//      range L) — comes from the shipped GMAP-Tiny weights (data/weights/gmap-tiny.safetensors:
//      Seg-Net and Para-Net, gmap::GmapPerception), printed next to the renderer's ground truth
//      (mIoU, axis angle, position and state errors of the commanded part); `--ground-truth`
//      perceives with the ground truth instead, and so does the demo, saying so, when the learned
//      perception cannot execute the command; the action (pull when s' > s, push when s' < s)
//      follows from the command before any contact is chosen;
//   5. (steps 3–5 are gmap::Pipeline, with the perception policy above) contact candidates on
//      the part are scored by Afford-Net (gmap::GmapAffordance: rotation proposals, eq. 14, and
//      their success scores, eq. 16) when the weights come from a `gmap-train afford` run, else
//      (or with --geometric-affordance, and always with the ground truth) by
//      gmap::GeometricAffordance (leverage about the axis for a hinge, front-most for a drawer,
//      the gripper against the estimated surface normal); the best candidate whose approach and
//      articulated motion are collision-free against the static points (FCL octree) is kept;
//   6. the plan (approach, articulate from s to s', retreat; time-scaled) is printed and written.
//
// Output: out/gmap_demo.ply (cloud coloured by part, the joint axis, the gripper path) and
// out/gmap_demo_plan.csv (t, phase, s, x, y, z, qw, qx, qy, qz in the camera frame).
// Usage: gmap-demo [--category NAME] [--seed S] [--command TEXT] [--points N] [--out DIR]
//                  [--weights FILE] [--ground-truth] [--geometric-affordance]
#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <system_error>
#include <vector>

#include "gmap/collision.hpp"
#include "gmap/geometry.hpp"
#include "gmap/io/ply.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/kinematics.hpp"
#include "gmap/metrics/instance_iou.hpp"
#include "gmap/metrics/joint_errors.hpp"
#include "gmap/pipeline.hpp"
#include "gmap/scene.hpp"
#include "gmap/scene/raycast_embree.hpp"

namespace {

using Iso3 = Eigen::Isometry3d;
using Vec3 = Eigen::Vector3d;
using Points = gmap::RowMatrix<double>;
using Sample = gmap::scene::PointCloudSample<double>;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

struct Args {
  std::string category = "storage_furniture";
  unsigned long seed = 7;
  std::string command = "open the left door to 80%";
  Eigen::Index points = 8192;
  std::string out = "out";
  std::string weights = GMAP_DEFAULT_WEIGHTS;
  bool ground_truth = false;
  bool geometric_affordance = false;
};

/// The whole of `v` as an integer of type Int (std::from_chars: no sign for an unsigned type, no
/// leading blanks, nothing after the digits).
/// @param[in] what     what the option takes ("a non-negative integer")
/// @param[in] example  a valid value, for the message
/// @throws gmap::invalid_argument naming the option `k`, the value and what it takes
template <class Int>
Int parse_integer(const std::string& k, const std::string& v, const char* what,
                  const char* example) {
  Int x{};
  const auto [end, ec] = std::from_chars(v.data(), v.data() + v.size(), x);
  const std::string fix = "; pass e.g. " + k + " " + example;
  if (ec == std::errc::result_out_of_range)
    throw gmap::invalid_argument("[gmap] gmap-demo: " + k + " '" + v + "' is out of range for " +
                                 what + fix);
  if (v.empty() || ec != std::errc() || end != v.data() + v.size())
    throw gmap::invalid_argument("[gmap] gmap-demo: " + k + " '" + v + "' is not " + what + fix);
  return x;
}

Args parse_args(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw gmap::invalid_argument("[gmap] gmap-demo: " + k + " needs a value");
      return argv[++i];
    };
    if (k == "--category")
      a.category = value();
    else if (k == "--seed")
      a.seed = parse_integer<unsigned long>(k, value(), "a non-negative integer", "7");
    else if (k == "--command")
      a.command = value();
    else if (k == "--points")
      a.points = parse_integer<long>(k, value(), "an integer", "8192");
    else if (k == "--out")
      a.out = value();
    else if (k == "--weights")
      a.weights = value();
    else if (k == "--ground-truth")
      a.ground_truth = true;
    else if (k == "--geometric-affordance")
      a.geometric_affordance = true;
    else if (k == "--help" || k == "-h") {
      std::printf(
          "usage: gmap-demo [--category storage_furniture|microwave|oven|dishwasher|refrigerator|"
          "safe|table|washing_machine] [--seed S] [--command TEXT] [--points N] [--out DIR]\n"
          "                 [--weights FILE (default %s)] [--ground-truth] "
          "[--geometric-affordance]\n",
          GMAP_DEFAULT_WEIGHTS);
      std::exit(0);
    } else {
      throw gmap::invalid_argument("[gmap] gmap-demo: unknown option '" + k + "'; see --help");
    }
  }
  return a;
}

const char* phase_name(gmap::PlanPhase p) {
  switch (p) {
    case gmap::PlanPhase::approach:
      return "approach";
    case gmap::PlanPhase::articulate:
      return "articulate";
    default:
      return "retreat";
  }
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const Args args = parse_args(argc, argv);
    const auto t_start = std::chrono::steady_clock::now();
    std::printf("gmap demo — GMAP (Zeng et al., AAAI 2025) on one articulated object\n\n");

    // 1. Object, joint state and depth camera.
    const auto category = gmap::scene::parse_category(args.category);
    const auto obj = gmap::scene::generate_object<double>(category, args.seed);
    Eigen::VectorXd s0 = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
    for (std::size_t j = 0; j < obj.joints.size(); ++j)
      if (gmap::scene::is_movable(obj.joints[j].type)) s0[Eigen::Index(j)] = 0.1;  // ajar
    const Eigen::VectorXd q = gmap::scene::joint_positions_from_states(obj, s0);
    const auto T_object_link = gmap::scene::forward_kinematics(obj, q);
    const auto [center, radius] = gmap::scene::bounding_sphere(obj, T_object_link);
    gmap::scene::ViewpointRange<double> view;
    view.azimuth_max = 0.35;  // a view from the front, as a robot facing the object has
    view.elevation_max = 0.5;
    const Iso3 T_camera_object =
        gmap::scene::random_viewpoint<double>(center, radius, args.seed, view);
    gmap::scene::EmbreeRaycaster raycaster;
    gmap::scene::PinholeCamera<double> camera;
    gmap::scene::DepthNoise<double> noise;
    gmap::scene::DepthImage image;
    Sample sample;
    auto t0 = std::chrono::steady_clock::now();
    gmap::scene::render_point_cloud(raycaster, obj, q, T_camera_object, camera, noise, args.points,
                                    args.seed, image, sample);
    std::printf("[1] object  %s (%s, seed %lu): %zu links, %zu movable parts\n", obj.name.c_str(),
                obj.category.c_str(), args.seed, obj.links.size(), sample.parts.size());
    std::printf("    camera  %dx%d D435-like, %ld valid pixels -> %ld points (%.1f ms)\n",
                camera.width, camera.height, long(sample.valid_pixels), long(sample.points.rows()),
                ms_since(t0));

    // 2. GMAP's geometric front end: eq. 1, eq. 2 and the PFE propagation.
    t0 = std::chrono::steady_clock::now();
    const auto normalized = gmap::normalize(sample.points);
    const auto patches =
        gmap::multi_scale_patches(normalized.points, {{512, 32}, {256, 8}, {64, 8}});
    const auto& coarse = patches.scales.back().centers;
    const Points features = gmap::feature_propagation(normalized.points, coarse, Points(coarse), 3);
    std::printf("[2] normalize: centre (%.3f %.3f %.3f) m, radius %.3f m\n", normalized.center.x(),
                normalized.center.y(), normalized.center.z(), normalized.scale);
    for (std::size_t i = 0; i < patches.scales.size(); ++i)
      std::printf("    scale %zu: %ld patches x %ld neighbours\n", i + 1,
                  long(patches.scales[i].centers.rows()), long(patches.scales[i].neighbors.cols()));
    std::printf("    propagated %ld x %ld features back to every point (%.1f ms)\n",
                long(features.rows()), long(features.cols()), ms_since(t0));

    // 3–5. gmap::Pipeline: segmentation and joints (the shipped GMAP-Tiny weights, or the
    // renderer's ground truth) → the commanded part κ and the action → contact candidates scored
    // on it → the best collision-free one (FCL octree of the static points) → the eq. 18–19 plan
    // and its collision check.
    t0 = std::chrono::steady_clock::now();
    const gmap::Command cmd = gmap::Command::parse(args.command);
    using Result = gmap::PipelineResult<double>;
    Result result;
    bool learned = false, afford_learned = false;
    std::string fallback;
    if (!args.ground_truth) {
      if (!std::filesystem::exists(args.weights))
        throw gmap::runtime_error("[gmap] gmap-demo: no weights at '" + args.weights +
                                  "'; pass --weights FILE (gmap-train export) or --ground-truth");
      // Afford-Net scores the contacts when the weights come from a `gmap-train afford` run
      // (train.run names it); otherwise the geometric leverage stands in for it.
      gmap::io::Metadata meta;
      gmap::io::read_safetensors(args.weights, &meta);
      afford_learned =
          !args.geometric_affordance && meta["train.run"].find("|afford|") != std::string::npos;
      gmap::GmapPerception<double> perception{std::filesystem::path(args.weights)};
      std::shared_ptr<const gmap::model::SegmentationOutput<double>> seg;
      auto run_learned = [&](auto& pipeline) {
        try {
          result = pipeline.run(sample.points, cmd);
          learned = result.found;
          if (!learned) fallback = "no collision-free contact on the perceived part";
        } catch (const std::exception& e) {  // any refusal of the learned perception's output
          fallback = e.what();
          result.segmentation = {};
        }
        seg = pipeline.perceiver().last();
      };
      if (afford_learned) {
        gmap::Pipeline<double, gmap::GmapPerception<double>, gmap::GmapAffordance<double>> p{
            perception, gmap::GmapAffordance<double>(perception.network())};
        run_learned(p);
      } else {
        gmap::Pipeline<double, gmap::GmapPerception<double>> p{perception};
        run_learned(p);
      }
      // The learned perception next to the ground truth.
      if (!seg)
        throw gmap::runtime_error("[gmap] gmap-demo: the learned perception failed: " + fallback);
      std::printf("[3] perception: GMAP-Tiny (%s, %ld x %ld point features, %.1f ms)\n",
                  args.weights.c_str(), long(seg->features.rows()), long(seg->features.cols()),
                  ms_since(t0));
      const auto match = gmap::metrics::instance_miou(seg->part_label, sample.seg_label);
      std::printf("    segmentation: %zu parts found, %zu true; mIoU %.1f%% against the renderer\n",
                  seg->part_class.size(), sample.parts.size(), 100 * match.miou);
      if (result.segmentation.part_label.size() == std::size_t(sample.points.rows())) {
        const int kappa = int(result.part) + 1;
        int truth = -1;  // the true part matched to the commanded instance
        for (std::size_t t = 1; t < match.matched.size(); ++t)
          if (match.matched[t] == kappa) truth = int(t);
        const auto& p = result.joint;
        std::printf("    commanded part %d (%s): %s, s = %.2f, L = %.2f\n", kappa,
                    result.perception.parts[result.part].semantic.c_str(),
                    p.type == gmap::JointType::revolute ? "revolute" : "prismatic", p.state,
                    p.range);
        if (truth > 0) {
          const auto& g = sample.parts[std::size_t(truth - 1)].params;
          std::printf(
              "    vs true part %d (IoU %.2f): axis %.1f deg, position %.3f m, state %.3f "
              "(%s)\n",
              truth, match.iou[std::size_t(truth)],
              gmap::metrics::axis_angle_error_deg(p.axis, g.axis),
              g.type == gmap::JointType::revolute
                  ? gmap::metrics::axis_position_error(p.origin, g.origin, g.axis)
                  : 0.0,
              std::abs(p.state - g.state), p.type == g.type ? "type right" : "type wrong");
        } else {
          std::printf("    it matches no true part\n");
        }
      }
      if (!learned)
        std::printf(
            "    the learned perception cannot execute the command (%s);\n"
            "    planning with the renderer's ground truth instead\n",
            fallback.c_str());
    }
    if (!learned) {
      gmap::Pipeline<double, gmap::GroundTruthPerception<double>> pipeline{
          gmap::GroundTruthPerception<double>(sample)};
      result = pipeline.run(sample.points, cmd);
      if (args.ground_truth)
        std::printf("[3] perception: ground truth from the renderer (--ground-truth)\n");
    }
    const int label = int(result.part) + 1;
    const gmap::Joint<double>& joint = result.joint;
    const std::string semantic = result.perception.parts[result.part].semantic;
    std::printf("[4] command \"%s\" -> part %d '%s', s = %.2f -> s' = %.2f: %s (%s perception)\n",
                args.command.c_str(), label, semantic.c_str(), joint.state, result.s_target,
                result.action == gmap::ContactMode::pull ? "pull" : "push",
                learned ? "learned" : "ground-truth");
    std::printf("    joint %s, o = (%.3f %.3f %.3f), u = (%.3f %.3f %.3f), L = %.3f %s\n",
                joint.type == gmap::JointType::revolute ? "revolute" : "prismatic", joint.axis.x(),
                joint.axis.y(), joint.axis.z(), joint.origin.x(), joint.origin.y(),
                joint.origin.z(), joint.range,
                joint.type == gmap::JointType::revolute ? "rad" : "m");
    std::printf(
        "[5] contacts: %zu candidates on %ld part points scored by %s, FCL octree of the static "
        "points\n",
        result.candidates, long(result.part_points),
        learned && afford_learned ? "Afford-Net" : "geometric leverage");
    if (!result.found) {
      std::printf("    no collision-free contact: the command cannot be executed safely\n");
      return 2;
    }
    const auto& plan = result.plan;
    const auto& check = result.check;
    const Vec3 p_contact = result.T_contact.translation();
    std::printf("    chose candidate %zu (score %.3f) at (%.3f %.3f %.3f): %s (%.1f ms)\n",
                result.chosen, result.score, p_contact.x(), p_contact.y(), p_contact.z(),
                result.mode == gmap::ContactMode::pull ? "pull" : "push", ms_since(t0));

    // 6. The plan.
    std::printf(
        "[6] plan: %zu waypoints (%zu approach, %zu articulate, %zu retreat), %.2f s, "
        "displacement %.3f %s\n",
        plan.waypoints.size(), plan.count(gmap::PlanPhase::approach),
        plan.count(gmap::PlanPhase::articulate), plan.count(gmap::PlanPhase::retreat),
        plan.duration(), plan.displacement, plan.type == gmap::JointType::revolute ? "rad" : "m");
    std::printf("    collision check: %s, minimum clearance %.3f m\n",
                check.collision_free ? "collision-free" : "COLLIDES", check.min_clearance);
    std::printf("    %8s %-10s %5s %8s %8s %8s\n", "t [s]", "phase", "s", "x", "y", "z");
    const std::size_t stride = std::max<std::size_t>(1, plan.waypoints.size() / 12);
    for (std::size_t i = 0; i < plan.waypoints.size(); i += stride) {
      const auto& w = plan.waypoints[i];
      const Vec3 t = w.T_world_ee.translation();
      std::printf("    %8.3f %-10s %5.2f %8.3f %8.3f %8.3f\n", w.time, phase_name(w.phase), w.state,
                  t.x(), t.y(), t.z());
    }

    // Files: the cloud by part, the axis and the gripper path; the plan as CSV.
    {
      std::error_code ec;
      std::filesystem::create_directories(args.out, ec);
      if (ec)
        throw gmap::runtime_error("[gmap] gmap-demo: cannot create " + args.out + " (" +
                                  ec.message() + "); check --out");
    }
    const Eigen::Index n_axis = 100, n_path = Eigen::Index(plan.waypoints.size());
    Points P(sample.points.rows() + n_axis + n_path, 3);
    Eigen::Matrix<unsigned char, Eigen::Dynamic, 3, Eigen::RowMajor> C(P.rows(), 3);
    for (Eigen::Index i = 0; i < sample.points.rows(); ++i) {
      P.row(i) = sample.points.row(i);
      const int l = result.segmentation.part_label[std::size_t(i)];
      if (l == label)
        C.row(i) << 230, 120, 30;
      else if (l > 0)
        C.row(i) << 90, 160, 220;
      else
        C.row(i) << 170, 170, 170;
    }
    const Vec3 a0 = joint.type == gmap::JointType::revolute ? joint.origin : p_contact;
    for (Eigen::Index i = 0; i < n_axis; ++i) {
      const double t = (double(i) / double(n_axis - 1) - 0.5) * 2.0 * radius;
      P.row(sample.points.rows() + i) = (a0 + t * joint.axis).transpose();
      C.row(sample.points.rows() + i) << 220, 30, 30;
    }
    for (Eigen::Index i = 0; i < n_path; ++i) {
      P.row(sample.points.rows() + n_axis + i) =
          plan.waypoints[std::size_t(i)].T_world_ee.translation().transpose();
      C.row(sample.points.rows() + n_axis + i) << 30, 200, 60;
    }
    const std::string ply = args.out + "/gmap_demo.ply";
    gmap::io::write_ply(ply, P, C);
    const std::string csv = args.out + "/gmap_demo_plan.csv", csv_tmp = csv + ".tmp";
    {
      // Written to a temporary and renamed: a failed write or rename leaves no partial CSV (an
      // older plan stays) and no temporary.
      std::error_code ec;
      auto fail = [&](const std::string& what) {
        std::error_code ignored;
        std::filesystem::remove(csv_tmp, ignored);
        throw gmap::runtime_error("[gmap] gmap-demo: " + what + "; check --out");
      };
      std::ofstream f(csv_tmp);
      f << "t,phase,s,x,y,z,qw,qx,qy,qz\n";
      for (const auto& w : plan.waypoints) {
        const Eigen::Quaterniond qr(w.T_world_ee.rotation());
        const Vec3 t = w.T_world_ee.translation();
        f << w.time << ',' << phase_name(w.phase) << ',' << w.state << ',' << t.x() << ',' << t.y()
          << ',' << t.z() << ',' << qr.w() << ',' << qr.x() << ',' << qr.y() << ',' << qr.z()
          << '\n';
      }
      f.close();
      if (!f) fail("cannot write " + csv_tmp);
      std::filesystem::rename(csv_tmp, csv, ec);
      if (ec) fail("cannot rename " + csv_tmp + " onto " + csv + " (" + ec.message() + ")");
    }
    std::printf("\nwrote %s (cloud by part, axis in red, gripper path in green) and %s\n",
                ply.c_str(), csv.c_str());
    std::printf("total %.1f ms\n", ms_since(t_start));
    return check.collision_free ? 0 : 3;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
