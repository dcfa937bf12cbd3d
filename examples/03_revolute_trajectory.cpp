// 03 — Plan "open the door to 60%" for a hinge given by hand.
//
// Problem: a cabinet door (a 0.5 m × 0.7 m panel in a frame) is hinged on a vertical axis at its
// left edge. Given the joint (type ρ = revolute, axis direction o, axis point u, state s, range
// L), a grasp pose at the handle and the command, produce the gripper plan.
//
// Maths (Zeng et al., GMAP, AAAI 2025, section "Trajectory Planning"): the command gives the
// target state s'; the joint turns by l = (s' − s)·L and the contact follows eq. 19,
//   p(t) = R(o, l·t)(p − u) + u,     R from Rodrigues' formula (gmap::so3::exp),
// while the gripper moves rigidly with the part, T_ee(t) = M(t)·T_ee(0). gmap::plan_articulation
// adds the approach along the gripper's +z axis and the retreat, and time-stamps everything
// with trapezoidal velocity/acceleration limits.
//
// Output: the waypoints on stdout and door_plan.ply (the cloud in grey, the hinge axis in red,
// the gripper path in green → blue over time) in the working folder.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <vector>

#include "gmap/io/ply.hpp"
#include "gmap/kinematics.hpp"

int main() {
  using Vec3 = Eigen::Vector3d;

  // 1. The hinge, given by hand: vertical axis through the door's left edge, 90° of travel,
  //    currently closed.
  gmap::Jointd hinge;
  hinge.type = gmap::JointType::revolute;
  hinge.axis = Vec3(0, 0, 1);
  hinge.origin = Vec3(0, 0, 0);
  hinge.range = gmap::constants<double>::half_pi();
  hinge.state = 0.0;

  // 2. The command.
  const gmap::Command cmd = gmap::Command::parse("open the door to 60%");
  const double s_target = cmd.apply(hinge.state);

  // 3. The grasp: the handle at x = 0.45 m on the front face (y = 0.02), the gripper facing the
  //    door (its approach axis +z along −y).
  Eigen::Matrix3d R;
  R.col(2) = Vec3(0, -1, 0);
  R.col(0) = Vec3(0, 0, -1);
  R.col(1) = R.col(2).cross(R.col(0));
  const gmap::SE3d T_contact(R, Vec3(0.45, 0.02, 0.35));
  const gmap::ContactMode mode =
      gmap::push_or_pull(hinge, s_target, T_contact.translation(), Vec3(0, 1, 0));

  const gmap::Plan<double> plan = gmap::plan_articulation(hinge, s_target, T_contact);
  std::printf("command: open %s to s' = %.2f (%s), joint turns %.1f deg, %zu waypoints, %.2f s\n",
              cmd.part.kind == gmap::PartKind::door ? "the door" : "the part", s_target,
              mode == gmap::ContactMode::pull ? "pull" : "push",
              plan.displacement * 180 / gmap::constants<double>::pi(), plan.waypoints.size(),
              plan.duration());
  const char* names[] = {"approach", "articulate", "retreat"};
  std::printf("%4s %-10s %7s %6s %8s %8s %8s\n", "i", "phase", "t [s]", "s", "x", "y", "z");
  for (std::size_t i = 0; i < plan.waypoints.size(); ++i) {
    const auto& w = plan.waypoints[i];
    const Vec3 p = w.T_world_ee.translation();
    std::printf("%4zu %-10s %7.3f %6.3f %8.4f %8.4f %8.4f\n", i, names[int(w.phase)], w.time,
                w.state, p.x(), p.y(), p.z());
  }

  // 4. A synthetic cloud: the door panel at its current (closed) state and a fixed frame.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<Vec3> pts;
  std::vector<std::array<std::uint8_t, 3>> cols;
  auto add = [&](const Vec3& p, std::uint8_t r, std::uint8_t g, std::uint8_t b) {
    pts.push_back(p);
    cols.push_back({r, g, b});
  };
  for (int i = 0; i < 3000; ++i)  // the panel, 0.5 × 0.7 m, 2 cm thick
    add(Vec3(0.02 + 0.48 * U(rng), -0.02 * U(rng), 0.7 * U(rng)), 170, 150, 120);
  for (int i = 0; i < 2000; ++i) {  // the frame: left/right posts, top and bottom rails
    const double a = U(rng), b = U(rng);
    switch (i % 4) {
      case 0:
        add(Vec3(-0.04 * a, -0.3 * b, 0.7 * U(rng)), 128, 128, 128);
        break;
      case 1:
        add(Vec3(0.52 + 0.04 * a, -0.3 * b, 0.7 * U(rng)), 128, 128, 128);
        break;
      case 2:
        add(Vec3(-0.04 + 0.6 * a, -0.3 * b, -0.02 * U(rng)), 128, 128, 128);
        break;
      default:
        add(Vec3(-0.04 + 0.6 * a, -0.3 * b, 0.7 + 0.02 * U(rng)), 128, 128, 128);
        break;
    }
  }
  for (int i = 0; i <= 100; ++i)  // the hinge axis, red
    add(hinge.origin + hinge.axis * (-0.1 + 0.9 * i / 100.0), 230, 30, 30);
  const std::size_t n = plan.waypoints.size();
  for (std::size_t i = 0; i < n; ++i) {  // the gripper path, green → blue
    const std::uint8_t f = std::uint8_t(255.0 * double(i) / double(n - 1));
    add(plan.waypoints[i].T_world_ee.translation(), 0, std::uint8_t(255 - f), f);
  }
  gmap::RowMatrix<double> P(Eigen::Index(pts.size()), 3);
  gmap::io::ColorMatrix C(Eigen::Index(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    P.row(Eigen::Index(i)) = pts[i].transpose();
    for (int c = 0; c < 3; ++c) C(Eigen::Index(i), c) = cols[i][std::size_t(c)];
  }
  gmap::io::write_ply("door_plan.ply", P, C);
  std::printf("wrote door_plan.ply (%zu points)\n", pts.size());

  // Self-check, so the example fails loudly if the plan is wrong: the contact stays on its
  // circle about the hinge and ends l = 0.6·90° = 54° round it.
  const Vec3 end = plan.waypoints[plan.waypoints.size() - plan.count(gmap::PlanPhase::retreat) - 1]
                       .T_world_ee.translation();
  const double r0 = Vec3(T_contact.translation().x(), T_contact.translation().y(), 0).norm();
  const double r1 = Vec3(end.x(), end.y(), 0).norm();
  const double swept = std::atan2(end.y(), end.x()) -
                       std::atan2(T_contact.translation().y(), T_contact.translation().x());
  return std::abs(r0 - r1) < 1e-9 && std::abs(swept - plan.displacement) < 1e-9 ? 0 : 1;
}
