// 04_collision_check: check a door-opening gripper plan against the static part of a cloud.
//
// Problem: GMAP plans the gripper's path from the predicted joint (paper, "Trajectory
// Planning", eq. 19: p(t) = R(o, θ·t)(p − u) + u) and must make sure that the path does not hit
// the parts that do not move. Here a cabinet's shell is the static cloud; the door (the moving
// part) is excluded from it. The gripper holds the handle while the door turns about its hinge
// (axis o = z through u = 0) to 60% of a 90° range, T(t) = M(t)·T(0) with M(t) the hinge
// rotation. gmap::PlanChecker checks every waypoint and the motion between them (swept-volume
// subdivision, sound), reports the first colliding time and the clearance; select_contact then
// picks the best-scoring grasp whose approach and motion are free.
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "gmap/collision.hpp"

using S = double;
using Iso3 = Eigen::Transform<S, 3, Eigen::Isometry>;

int main() {
  // Static cloud: 8192 points on the back, sides, top and bottom of a cabinet behind the door.
  std::mt19937 rng(1);
  std::uniform_real_distribution<S> u(0, 1);
  Eigen::Matrix<S, Eigen::Dynamic, 3, Eigen::RowMajor> P(8192, 3);
  for (int i = 0; i < 8192; ++i) {
    const S a = u(rng), b = u(rng);
    switch (i % 5) {
      case 0:
        P.row(i) << -0.05 + 0.6 * a, -0.42, -0.4 + 0.8 * b;
        break;
      case 1:
        P.row(i) << -0.05, -0.42 + 0.4 * a, -0.4 + 0.8 * b;
        break;
      case 2:
        P.row(i) << 0.55, -0.42 + 0.4 * a, -0.4 + 0.8 * b;
        break;
      case 3:
        P.row(i) << -0.05 + 0.6 * a, -0.42 + 0.4 * b, 0.4;
        break;
      default:
        P.row(i) << -0.05 + 0.6 * a, -0.42 + 0.4 * b, -0.4;
        break;
    }
  }
  const gmap::StaticScene<S> scene(P);  // octree of 1 cm voxels
  const gmap::Gripper<S> gripper;       // Franka-hand-like, 8 cm open
  gmap::PlanCheckOptions<S> options;
  options.clearance_cap = 0.2;
  const gmap::PlanChecker<S> checker(scene, gripper, options);
  std::printf("scene: %ld voxels of %.3f m\n", long(scene.voxels().rows()), scene.resolution());

  // Grasp on the handle at (0.43, 0.06, 0): approach −y, fingers closing along x.
  Iso3 T0 = Iso3::Identity();
  T0.linear().col(0) << 0, 0, -1;
  T0.linear().col(1) << 1, 0, 0;
  T0.linear().col(2) << 0, -1, 0;
  T0.translation() << 0.43, 0.06, 0;
  auto plan = [&](S angle, std::vector<Iso3>& poses, std::vector<S>& times) {
    poses.clear();
    times.clear();
    for (int i = 0; i < 30; ++i) {
      const S t = S(i) / 29;
      Iso3 M = Iso3::Identity();  // hinge through u = 0: M = R(o, angle·t)
      M.linear() = Eigen::AngleAxisd(angle * t, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      poses.push_back(M * T0);
      times.push_back(1.5 * t);
    }
  };
  std::vector<Iso3> poses;
  std::vector<S> times;
  plan(0.6 * M_PI / 2, poses, times);  // open to 60%
  auto r = checker.check(poses, times);
  std::printf("open to 60%%: %s, min clearance %.4f m (lower bound %.4f m), %ld FCL queries\n",
              r.collision_free ? "collision-free" : "COLLIDES", r.min_clearance,
              r.clearance_lower_bound, long(r.queries));
  for (std::size_t i = 0; i < poses.size(); i += 7)
    std::printf("  t = %.2f s  gripper at (%.3f, %.3f, %.3f)\n", times[i],
                poses[i].translation().x(), poses[i].translation().y(), poses[i].translation().z());

  // A wrong plan: turning the other way drives the gripper into the cabinet.
  plan(-0.9 * M_PI / 2, poses, times);
  const auto bad = checker.check(poses, times);
  std::printf("turning the wrong way: %s at t = %.3f s (segment %ld)\n",
              bad.collision_free ? "collision-free" : "collides", bad.first_collision_time,
              long(bad.first_collision_segment));

  // Contact selection: the best-scoring candidate turns the wrong way; the second is chosen.
  std::vector<gmap::ContactCandidate<S>> candidates(2);
  candidates[0].T_world_gripper = T0;
  candidates[0].motion = poses;
  plan(0.6 * M_PI / 2, poses, times);
  candidates[1].T_world_gripper = T0;
  candidates[1].motion = poses;
  const auto chosen = gmap::select_contact(candidates, {0.9, 0.6}, checker);
  std::printf("select_contact: %s\n",
              chosen ? (*chosen == 1 ? "candidate 1" : "candidate 0") : "none");
  return r.collision_free && !bad.collision_free && chosen == std::optional<std::size_t>(1) ? 0 : 1;
}
