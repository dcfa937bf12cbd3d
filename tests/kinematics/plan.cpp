// Tests of gmap/kinematics/plan.hpp: phase structure, step limits, the contact fixed in the
// part's frame (oracle: Eigen::AngleAxis), speed limits from the time stamps, bad input.
#include "gmap/kinematics/plan.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <limits>

template struct gmap::Plan<float>;
template struct gmap::Plan<double>;
template struct gmap::PlanOptions<double>;

namespace {

template <class T>
class PlanTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PlanTest, Scalars);

template <class S>
using V3 = Eigen::Matrix<S, 3, 1>;
template <class S>
using M3 = Eigen::Matrix<S, 3, 3>;

// A door hinged on the z axis through u = (0.1, 0, 0), handle at x = 0.6; the gripper faces the
// door from +y with its approach axis (+z) pointing along −y.
template <class S>
gmap::Joint<S> door() {
  gmap::Joint<S> j;
  j.type = gmap::JointType::revolute;
  j.axis = V3<S>(S(0), S(0), S(2));  // non-unit: normalized by the planner
  j.origin = V3<S>(S(0.1), S(0), S(0));
  j.range = gmap::constants<S>::half_pi();
  j.state = S(0.1);
  return j;
}

template <class S>
gmap::SE3<S> grasp() {
  M3<S> R;
  R.col(2) = V3<S>(S(0), S(-1), S(0));  // approach axis
  R.col(0) = V3<S>(S(1), S(0), S(0));
  R.col(1) = R.col(2).cross(R.col(0));
  return gmap::SE3<S>(R, V3<S>(S(0.6), S(0.02), S(0.4)));
}

template <class S>
S rot_angle(const M3<S>& R) {
  return Eigen::AngleAxis<S>(R).angle();
}

template <class S>
void check_common(const gmap::Plan<S>& plan, const gmap::SE3<S>& Tc,
                  const gmap::PlanOptions<S>& opt, const gmap::Joint<S>& j_unit, S s_target) {
  const S tol = S(100) * gmap::tol<S>::eps();
  const auto& w = plan.waypoints;
  ASSERT_GE(w.size(), 3u);
  // Phases in order, times non-decreasing (strictly within a moving phase).
  for (std::size_t i = 1; i < w.size(); ++i) {
    EXPECT_LE(int(w[i - 1].phase), int(w[i].phase));
    EXPECT_GT(w[i].time, w[i - 1].time);
  }
  EXPECT_EQ(w.front().time, S(0));
  EXPECT_EQ(plan.duration(), w.back().time);
  // Approach: starts approach_distance behind the contact along the gripper's −z, ends at it.
  EXPECT_EQ(w.front().phase, gmap::PlanPhase::approach);
  const V3<S> z = Tc.rotation().col(2);
  EXPECT_LE((w.front().T_world_ee.translation() - (Tc.translation() - opt.approach_distance * z))
                .cwiseAbs()
                .maxCoeff(),
            tol);
  std::size_t last_app = plan.count(gmap::PlanPhase::approach) - 1;
  EXPECT_LE((w[last_app].T_world_ee.matrix() - Tc.matrix()).cwiseAbs().maxCoeff(), tol);
  for (std::size_t i = 0; i <= last_app; ++i) {
    EXPECT_LE((w[i].T_world_ee.rotation() - Tc.rotation()).cwiseAbs().maxCoeff(), tol);
    const V3<S> d = w[i].T_world_ee.translation() - Tc.translation();
    EXPECT_LE((d - d.dot(z) * z).norm(), tol);  // on the approach line
  }
  // Articulate: contact fixed in the part frame; oracle motion written with AngleAxis.
  for (const auto& wp : w) {
    if (wp.phase != gmap::PlanPhase::articulate) continue;
    const S delta = (wp.state - j_unit.state) * j_unit.range;
    Eigen::Transform<S, 3, Eigen::Isometry> M = Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
    if (j_unit.type == gmap::JointType::revolute)
      M.translate(j_unit.origin)
          .rotate(Eigen::AngleAxis<S>(delta, j_unit.axis))
          .translate(V3<S>(-j_unit.origin));
    else
      M.translate(V3<S>(delta * j_unit.axis));
    EXPECT_LE(
        ((M.inverse() * wp.T_world_ee.isometry()).matrix() - Tc.matrix()).cwiseAbs().maxCoeff(),
        tol);
  }
  // The last articulated waypoint is at s_target.
  std::size_t last_art = last_app + plan.count(gmap::PlanPhase::articulate);
  EXPECT_NEAR(w[last_art].state, s_target, S(4) * gmap::tol<S>::eps());
  // Steps: translation ≤ max_distance_step everywhere, joint angle ≤ max_angle_step.
  for (std::size_t i = 1; i < w.size(); ++i) {
    const S dist = (w[i].T_world_ee.translation() - w[i - 1].T_world_ee.translation()).norm();
    EXPECT_LE(dist, opt.max_distance_step * (S(1) + S(1e-4)));
    const S ang = rot_angle<S>(
        M3<S>(w[i - 1].T_world_ee.rotation().transpose() * w[i].T_world_ee.rotation()));
    EXPECT_LE(ang, opt.max_angle_step * (S(1) + S(1e-3)) + S(10) * gmap::tol<S>::eps_12());
    // Average speeds between waypoints are below the limits.
    const S dt = w[i].time - w[i - 1].time;
    EXPECT_LE(dist / dt, opt.max_linear_speed * (S(1) + S(1e-3)));
    EXPECT_LE(ang / dt, opt.max_angular_speed * (S(1) + S(1e-3)) + S(1e-3));
  }
  // Retreat: along the final pose's −z, ending retreat_distance away.
  const auto& Tf = w[last_art].T_world_ee;
  EXPECT_EQ(w.back().phase, gmap::PlanPhase::retreat);
  EXPECT_LE((w.back().T_world_ee.translation() -
             (Tf.translation() - opt.retreat_distance * Tf.rotation().col(2)))
                .cwiseAbs()
                .maxCoeff(),
            tol);
  EXPECT_LE((w.back().T_world_ee.rotation() - Tf.rotation()).cwiseAbs().maxCoeff(), tol);
}

TYPED_TEST(PlanTest, RevoluteDoorPlan) {
  using S = TypeParam;
  const auto j = door<S>();
  gmap::PlanOptions<S> opt;
  const S s_target = S(0.6);
  const auto plan = gmap::plan_articulation(j, s_target, grasp<S>(), opt);
  auto ju = j;
  ju.axis.normalize();
  check_common(plan, grasp<S>(), opt, ju, s_target);
  EXPECT_EQ(plan.type, gmap::JointType::revolute);
  EXPECT_NEAR(plan.displacement, (s_target - j.state) * j.range, S(4) * gmap::tol<S>::eps());
  EXPECT_EQ(plan.s_start, j.state);
  EXPECT_EQ(plan.s_target, s_target);
  // The arc length r·θ with r = 0.5 and 0.5·π/2·0.5 ≈ 0.39 m needs ≥ 40 steps of 1 cm; the
  // angle 0.785 rad needs ≥ 16 of 0.05: the planner takes the larger, 40.
  const S arc = S(0.5) * plan.displacement;
  EXPECT_EQ(plan.count(gmap::PlanPhase::articulate),
            std::size_t(std::ceil(arc / opt.max_distance_step)));
  EXPECT_EQ(plan.count(gmap::PlanPhase::approach), std::size_t(11));  // 10 cm in 1 cm + start
  EXPECT_EQ(plan.count(gmap::PlanPhase::retreat), std::size_t(10));
}

TYPED_TEST(PlanTest, PrismaticDrawerPlanAndClosing) {
  using S = TypeParam;
  gmap::Joint<S> j;
  j.type = gmap::JointType::prismatic;
  j.axis = V3<S>(S(0), S(1), S(0));
  j.range = S(0.4);
  j.state = S(0.75);
  gmap::PlanOptions<S> opt;
  opt.max_distance_step = S(0.02);
  opt.approach_distance = S(0.05);
  opt.retreat_distance = S(0);
  const S s_target = S(0.25);  // closing: moves along −o
  const auto plan = gmap::plan_articulation(j, s_target, grasp<S>(), opt);
  const auto& w = plan.waypoints;
  ASSERT_FALSE(w.empty());
  EXPECT_EQ(plan.count(gmap::PlanPhase::retreat), 0u);
  EXPECT_EQ(plan.count(gmap::PlanPhase::articulate), 10u);  // 0.2 m in 2 cm steps
  const V3<S> moved = w.back().T_world_ee.translation() - grasp<S>().translation();
  EXPECT_LE((moved - V3<S>(S(0), S(-0.2), S(0))).cwiseAbs().maxCoeff(),
            S(20) * gmap::tol<S>::eps());
  // Reuse the check without retreat by adding a retreat distance.
  opt.retreat_distance = S(0.03);
  check_common(gmap::plan_articulation(j, s_target, grasp<S>(), opt), grasp<S>(), opt, j, s_target);
}

TYPED_TEST(PlanTest, NoMotionGivesApproachOnly) {
  using S = TypeParam;
  const auto j = door<S>();
  gmap::PlanOptions<S> opt;
  opt.retreat_distance = S(0);
  const auto plan = gmap::plan_articulation(j, j.state, grasp<S>(), opt);
  EXPECT_EQ(plan.count(gmap::PlanPhase::articulate), 0u);
  EXPECT_EQ(plan.waypoints.size(), plan.count(gmap::PlanPhase::approach));
  opt.approach_distance = S(0);
  const auto plan0 = gmap::plan_articulation(j, j.state, grasp<S>(), opt);
  ASSERT_EQ(plan0.waypoints.size(), 1u);
  EXPECT_EQ(plan0.duration(), S(0));
}

TYPED_TEST(PlanTest, IsometryOverloadAndReuse) {
  using S = TypeParam;
  const auto j = door<S>();
  const auto a = gmap::plan_articulation(j, S(0.9), grasp<S>().isometry());
  const auto b = gmap::plan_articulation(j, S(0.9), grasp<S>());
  ASSERT_EQ(a.waypoints.size(), b.waypoints.size());
  EXPECT_EQ(a.waypoints.back().T_world_ee.matrix(), b.waypoints.back().T_world_ee.matrix());
  gmap::Plan<S> p;
  p.waypoints.reserve(1000);
  const auto* data = p.waypoints.data();
  gmap::plan_articulation(j, S(0.9), grasp<S>(), gmap::PlanOptions<S>(), p);
  gmap::plan_articulation(j, S(0.2), grasp<S>(), gmap::PlanOptions<S>(), p);
  EXPECT_EQ(p.waypoints.data(), data);
}

TYPED_TEST(PlanTest, BadInputThrows) {
  using S = TypeParam;
  const auto j = door<S>();
  const auto Tc = grasp<S>();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  auto expect_msg = [](auto&& f, const char* needle) {
    try {
      f();
      ADD_FAILURE() << "no throw: " << needle;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] plan_articulation: "), std::string::npos);
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_msg([&] { gmap::plan_articulation(j, S(1.2), Tc); }, "s_target");
  expect_msg([&] { gmap::plan_articulation(j, nan, Tc); }, "s_target");
  auto bad = j;
  bad.axis.setZero();
  expect_msg([&] { gmap::plan_articulation(bad, S(0.5), Tc); }, "zero");
  bad = j;
  bad.state = S(-0.5);
  expect_msg([&] { gmap::plan_articulation(bad, S(0.5), Tc); }, "state");
  bad = j;
  bad.range = S(0);
  expect_msg([&] { gmap::plan_articulation(bad, S(0.5), Tc); }, "range");
  auto Tn = Tc;
  Tn.translation()(0) = nan;
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tn); }, "T_contact");
  auto Ts = Tc;
  Ts.rotation() *= S(1.1);
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Ts); }, "orthonormal");
  auto Tm = Tc;
  Tm.rotation().col(0) *= S(-1);  // a reflection
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tm); }, "orthonormal");
  gmap::PlanOptions<S> o;
  o.max_angle_step = S(0);
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tc, o); }, "max_angle_step");
  o = {};
  o.max_distance_step = S(-1);
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tc, o); }, "max_distance_step");
  o = {};
  o.approach_distance = S(-0.1);
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tc, o); }, "approach_distance");
  o = {};
  o.retreat_distance = nan;
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tc, o); }, "retreat_distance");
  o = {};
  o.max_linear_speed = S(0);
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tc, o); }, "max_linear_speed");
  o = {};
  o.max_angular_acceleration = S(0);
  expect_msg([&] { gmap::plan_articulation(j, S(0.5), Tc, o); }, "max_angular_acceleration");
}

}  // namespace
