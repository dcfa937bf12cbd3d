/*
 * From a RealSense-style depth PNG and its intrinsics to a gripper plan, through the library API
 * (what `gmap plan --depth` does, without the tool).
 *
 * Problem: a robot's camera wrote depth.png (16-bit, millimetres) and intrinsics.json
 * (librealsense's layout); the robot wants to open the cabinet's left door to 80%.
 *  1. the "camera": a generated cabinet rendered by the virtual D435 (Embree) is written as those
 *     two files with gmap::io::write_depth_png — on a robot they come from the camera driver;
 *  2. the robot reads them: gmap::io::read_camera_intrinsics, read_depth_png, depth_metres, and
 *     gmap::scene::back_project turns the valid pixels into a cloud in the camera frame;
 *  3. gmap::GmapPerception (the shipped GMAP-Tiny weights) and gmap::GmapAffordance perceive it,
 *     gmap::Pipeline picks the commanded part and plans a collision-checked motion (eq. 18–19).
 *
 * The program checks itself: it fails (exit 1) unless every valid pixel becomes the point the
 * pinhole formula gives (z · ((u − cx)/fx, (v − cy)/fy, 1) at z = units · depth_scale), the
 * pipeline finds a collision-free plan whose articulation ends at the commanded state, and the
 * plan's contact lies on the cloud (within 1 mm of a point).
 */
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>

#include "gmap/io/camera_intrinsics.hpp"
#include "gmap/io/depth_png.hpp"
#include "gmap/pipeline.hpp"
#include "gmap/pipeline/gmap_affordance.hpp"
#include "gmap/pipeline/gmap_perception.hpp"
#include "gmap/scene.hpp"
#include "gmap/scene/raycast_embree.hpp"

namespace fs = std::filesystem;

// 1. The camera's side: a storage cabinet (seed 7, doors ajar) as depth.png + intrinsics.json.
void camera_writes(const fs::path& png, const fs::path& json) {
  const auto obj =
      gmap::scene::generate_object<double>(gmap::scene::Category::storage_furniture, 7);
  Eigen::VectorXd s = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
  for (std::size_t j = 0; j < obj.joints.size(); ++j)
    if (gmap::scene::is_movable(obj.joints[j].type)) s[Eigen::Index(j)] = 0.1;
  const Eigen::VectorXd q = gmap::scene::joint_positions_from_states(obj, s);
  const auto [centre, radius] =
      gmap::scene::bounding_sphere(obj, gmap::scene::forward_kinematics(obj, q));
  gmap::scene::ViewpointRange<double> front;
  front.azimuth_max = 0.35, front.elevation_max = 0.5;
  gmap::scene::EmbreeRaycaster raycaster;
  gmap::scene::PinholeCamera<double> camera;
  gmap::scene::DepthNoise<double> noise;
  gmap::scene::DepthImage image;
  gmap::scene::PointCloudSample<double> sample;
  gmap::scene::render_point_cloud(raycaster, obj, q,
                                  gmap::scene::random_viewpoint<double>(centre, radius, 7, front),
                                  camera, noise, 8192, 7, image, sample);
  gmap::io::DepthPng depth;
  depth.width = image.width, depth.height = image.height;
  for (float z : image.depth) depth.raw.push_back(std::uint16_t(std::lround(z * 1000)));
  gmap::io::write_depth_png(png, depth);
  std::ofstream(json) << "{\"width\": " << camera.width << ", \"height\": " << camera.height
                      << ", \"fx\": " << camera.fx << ", \"fy\": " << camera.fy
                      << ", \"ppx\": " << camera.cx << ", \"ppy\": " << camera.cy
                      << ", \"coeffs\": [0, 0, 0, 0, 0], \"depth_scale\": 0.001}\n";
}

int main() {
  try {
    const fs::path png = "depth.png", json = "intrinsics.json";
    camera_writes(png, json);

    // 2. The robot's side: the files, through the API.
    const gmap::io::CameraIntrinsics k = gmap::io::read_camera_intrinsics(json);
    const gmap::io::DepthPng depth = gmap::io::read_depth_png(png);
    const auto camera = gmap::io::as_camera<gmap::scene::PinholeCamera<double>>(k);
    gmap::scene::DepthImage image;
    image.resize(depth.width, depth.height);
    image.depth = gmap::io::depth_metres(depth, k.depth_scale);
    gmap::RowMatrix<double> cloud;
    std::vector<int> pixel;
    gmap::scene::back_project(image, camera, cloud, pixel);
    double worst = 0;
    for (Eigen::Index i = 0; i < cloud.rows(); ++i) {
      const int u = pixel[std::size_t(i)] % k.width, v = pixel[std::size_t(i)] / k.width;
      const double z = double(float(depth.raw[std::size_t(pixel[std::size_t(i)])] * k.depth_scale));
      const Eigen::RowVector3d p(z * (u - k.cx) / k.fx, z * (v - k.cy) / k.fy, z);
      worst = std::max(worst, (cloud.row(i) - p).norm());
    }
    std::printf(
        "read %dx%d depth PNG: %ld valid pixels -> points (worst deviation from the "
        "pinhole formula %.2g m)\n",
        depth.width, depth.height, long(cloud.rows()), worst);
    if (worst > 1e-6) return 1;

    // 3. Perceive and plan with the shipped weights on 8192 of the points, drawn uniformly: the
    // clouds the network was trained on (and the planner's static scene is as dense).
    std::mt19937 rng(0);
    std::vector<Eigen::Index> order(std::size_t(cloud.rows()));
    std::iota(order.begin(), order.end(), Eigen::Index(0));
    std::shuffle(order.begin(), order.end(), rng);
    order.resize(std::min<std::size_t>(order.size(), 8192));
    gmap::RowMatrix<double> drawn(Eigen::Index(order.size()), 3);
    for (std::size_t i = 0; i < order.size(); ++i) drawn.row(Eigen::Index(i)) = cloud.row(order[i]);
    cloud = drawn;
    gmap::GmapPerception<double> perception{fs::path(GMAP_SOURCE_DIR) /
                                            "data/weights/gmap-tiny.safetensors"};
    gmap::Pipeline<double, gmap::GmapPerception<double>, gmap::GmapAffordance<double>> pipeline{
        perception, gmap::GmapAffordance<double>(perception.network())};
    const auto r = pipeline.run(cloud, gmap::Command::parse("open the left door to 80%"));
    if (!r.found) {
      std::printf("no collision-free contact\n");
      return 1;
    }
    const auto& end =
        *std::find_if(r.plan.waypoints.rbegin(), r.plan.waypoints.rend(),
                      [](const auto& w) { return w.phase == gmap::PlanPhase::articulate; });
    Eigen::Index nearest = 0;
    const double gap = std::sqrt((cloud.rowwise() - r.T_contact.translation().transpose())
                                     .rowwise()
                                     .squaredNorm()
                                     .minCoeff(&nearest));
    std::printf(
        "part %zu (%s): s = %.2f -> %.2f, %zu waypoints, %.2f s, %s; contact %.1g m from "
        "the cloud\n",
        r.part + 1, r.perception.parts[r.part].semantic.c_str(), r.joint.state, r.s_target,
        r.plan.waypoints.size(), r.plan.duration(),
        r.check.collision_free ? "collision-free" : "COLLIDES", gap);
    return r.check.collision_free && std::abs(end.state - 0.8) < 1e-9 && gap < 1e-3 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
