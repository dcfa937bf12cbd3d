#include "gmap/collision/plan_check.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "fixtures.hpp"
#include "gmap/core/tolerance.hpp"

template class gmap::PlanChecker<float>;
template class gmap::PlanChecker<double>;

using gmap::SceneRepresentation;

template <class S>
class PlanCheckTest : public ::testing::Test {
 protected:
  using Iso3 = Eigen::Transform<S, 3, Eigen::Isometry>;
  using Vec3 = Eigen::Matrix<S, 3, 1>;
  // FCL's GJK distance (libccd, in double) stops at DistanceRequest::distance_tolerance = 1e-6;
  // 10·eps^(3/4) covers the rounding of the Scalar inputs (6e-5 in float, 2e-11 in double).
  static double atol() { return 2e-6 + 10 * double(gmap::tol<S>::eps_34()); }
  static Iso3 pose(const Eigen::Matrix<S, 3, 3>& R, const Vec3& t) {
    Iso3 T = Iso3::Identity();
    T.linear() = R;
    T.translation() = t;
    return T;
  }
  static Iso3 at(double x, double y, double z) {
    return pose(Eigen::Matrix<S, 3, 3>::Identity(), Vec3(S(x), S(y), S(z)));
  }
  // A wall of voxels x ∈ [0.20, 0.22], y, z ∈ [−0.3, 0.3].
  static gmap_test::Points<S> wall() {
    return gmap_test::filled_box<S>({0.20, -0.3, -0.3}, {0.22, 0.3, 0.3}, 0.01);
  }
  static std::vector<gmap_test::Aabb> wall_box() {
    return {{{0.20, -0.3, -0.3}, {0.22, 0.3, 0.3}}};
  }
  static gmap::StaticSceneOptions<S> options(SceneRepresentation rep) {
    gmap::StaticSceneOptions<S> o;
    o.representation = rep;
    return o;
  }
  // Oracle motion model, written plainly: lerp of the origin, slerp of the orientation.
  static Iso3 lerp(const Iso3& A, const Iso3& B, double tau) {
    const Eigen::Quaterniond qa(A.linear().template cast<double>()),
        qb(B.linear().template cast<double>());
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = qa.slerp(tau, qb).toRotationMatrix();
    T.translation() = (1 - tau) * A.translation().template cast<double>() +
                      tau * B.translation().template cast<double>();
    return T.cast<S>();
  }
};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PlanCheckTest, Scalars);

TYPED_TEST(PlanCheckTest, BoxesWithKnownSeparation) {
  using S = TypeParam;
  using T = TestFixture;
  gmap::Gripper<S> g;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> ux(-0.1, 0.25), uyz(-0.35, 0.35);
  std::uniform_int_distribution<int> quarter(0, 3), axis(0, 2);
  for (auto rep : {SceneRepresentation::octree, SceneRepresentation::box_bvh}) {
    const gmap::StaticScene<S> scene(T::wall(), T::options(rep));
    const gmap::PlanChecker<S> checker(scene, g);
    int separated = 0, touching = 0;
    for (int trial = 0; trial < 60; ++trial) {
      // Axis-aligned orientations (quarter turns), so the oracle's boxes are exact.
      const Eigen::Matrix<S, 3, 3> R =
          Eigen::AngleAxis<S>(S(quarter(rng)) * gmap::constants<S>::half_pi(),
                              Eigen::Matrix<S, 3, 1>::Unit(axis(rng)))
              .toRotationMatrix();
      const auto pose = T::pose(R, typename T::Vec3(S(ux(rng)), S(uyz(rng)), S(uyz(rng))));
      const double expected = gmap_test::naive_distance(g, pose, T::wall_box());
      const bool overlaps = expected == 0;
      if (overlaps) {
        ++touching;
        EXPECT_TRUE(checker.collide(pose));
        EXPECT_LE(checker.distance(pose), 0);
      } else {
        ++separated;
        EXPECT_NEAR(double(checker.distance(pose)), expected, T::atol()) << "trial " << trial;
        if (expected > 1e-4) {
          EXPECT_FALSE(checker.collide(pose));
        }
        // A box grown by m collides once m exceeds the gap (faces are parallel here).
        EXPECT_TRUE(checker.collide(pose, S(expected * 1.01 + 1e-5)));
      }
    }
    EXPECT_GT(separated, 10);
    EXPECT_GT(touching, 5);
  }
}

TYPED_TEST(PlanCheckTest, ClearanceIsTheMinimumOverWaypoints) {
  using S = TypeParam;
  using T = TestFixture;
  gmap::Gripper<S> g;
  const gmap::StaticScene<S> scene(T::wall());
  gmap::PlanCheckOptions<S> o;
  o.clearance_cap = S(0.2);
  const gmap::PlanChecker<S> checker(scene, g, o);
  // Translations that approach the wall to 1.3 cm and leave again.
  std::vector<typename T::Iso3> poses;
  std::vector<S> times;
  double expected = 1e300;
  for (int i = 0; i <= 20; ++i) {
    const double x = 0.155 - 0.1 * std::abs(i - 13) / 13.0, y = -0.1 + 0.01 * i;
    poses.push_back(T::at(x, y, 0.02));
    times.push_back(S(0.1 * i));
    expected = std::min(expected, gmap_test::naive_distance(g, poses.back(), T::wall_box()));
  }
  const auto r = checker.check(poses, times);
  EXPECT_TRUE(r.collision_free);
  EXPECT_TRUE(std::isnan(r.first_collision_time));
  EXPECT_EQ(r.first_collision_segment, -1);
  EXPECT_NEAR(double(r.min_clearance), expected, T::atol());
  // The certified lower bound holds along the motion (dense samples of the translation).
  double dense = 1e300;
  for (std::size_t i = 0; i + 1 < poses.size(); ++i)
    for (int k = 0; k <= 20; ++k)
      dense = std::min(dense, gmap_test::naive_distance(
                                  g, T::lerp(poses[i], poses[i + 1], k / 20.0), T::wall_box()));
  EXPECT_LE(double(r.clearance_lower_bound), dense + T::atol());
  EXPECT_GT(r.clearance_lower_bound, S(0));
  // With a cap below the minimum nothing is resolved.
  gmap::PlanCheckOptions<S> capped;
  capped.clearance_cap = S(expected / 2);
  const auto rc = gmap::check_plan(scene, g, poses, times, capped);
  EXPECT_TRUE(rc.collision_free);
  EXPECT_TRUE(std::isinf(rc.min_clearance));
}

TYPED_TEST(PlanCheckTest, GripperThroughAWallCollidesAtTheAnalyticTime) {
  using S = TypeParam;
  using T = TestFixture;
  gmap::Gripper<S> g;
  const double half_x = double(g.size(0).x()) / 2;  // the palm leads along +x
  for (auto rep : {SceneRepresentation::octree, SceneRepresentation::box_bvh}) {
    const gmap::StaticScene<S> scene(T::wall(), T::options(rep));
    gmap::PlanCheckOptions<S> o;
    const gmap::PlanChecker<S> checker(scene, g, o);
    // Two waypoints on either side of the wall, t = 2 s → 4 s.
    const std::vector<typename T::Iso3> poses{T::at(-0.3, 0, 0), T::at(0.5, 0, 0)};
    const std::vector<S> times{S(2), S(4)};
    const auto r = checker.check(poses, times);
    EXPECT_FALSE(r.collision_free);
    EXPECT_EQ(r.first_collision_segment, 0);
    EXPECT_EQ(r.min_clearance, S(0));
    // Contact when the palm's front face x + half_x reaches the wall at 0.20.
    const double tau = (0.20 - half_x + 0.3) / 0.8, t_star = 2 + 2 * tau;
    const double slack = 4.5 * double(o.tolerance) / 0.8 * 2;  // documented bound, in seconds
    EXPECT_LE(double(r.first_collision_time), t_star + T::atol());
    EXPECT_GE(double(r.first_collision_time), t_star - slack - T::atol());
    // Checking only the waypoints misses it: both lie clear of the wall.
    gmap::PlanCheckOptions<S> waypoints_only;
    waypoints_only.continuous = false;
    EXPECT_TRUE(gmap::check_plan(scene, g, poses, times, waypoints_only).collision_free);
    // Three waypoints: the contact is on segment 1.
    const std::vector<typename T::Iso3> three{T::at(-0.3, 0, 0), T::at(0.0, 0.01, 0),
                                              T::at(0.5, 0.01, 0)};
    const auto r3 = checker.check(three, {S(0), S(1), S(3)});
    EXPECT_EQ(r3.first_collision_segment, 1);
    const double t3 = 1 + 2 * (0.20 - half_x) / 0.5;
    EXPECT_LE(double(r3.first_collision_time), t3 + T::atol());
    EXPECT_GE(double(r3.first_collision_time),
              t3 - 4.5 * double(o.tolerance) / 0.5 * 2 - T::atol());
    // A waypoint inside the wall is found by the waypoint-only check too.
    const std::vector<typename T::Iso3> inside{T::at(-0.3, 0, 0), T::at(0.21, 0, 0)};
    const auto ri = gmap::check_plan(scene, g, inside, {S(0), S(1)}, waypoints_only);
    EXPECT_FALSE(ri.collision_free);
    EXPECT_EQ(ri.first_collision_segment, 1);
    EXPECT_EQ(ri.first_collision_time, S(1));
  }
}

TYPED_TEST(PlanCheckTest, ContinuousCheckNeverMissesADenselySampledContact) {
  using S = TypeParam;
  using T = TestFixture;
  gmap::Gripper<S> g;
  const gmap::StaticScene<S> scene(T::wall());
  const gmap::PlanChecker<S> checker(scene, g);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  int colliding = 0, free = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::Vector3d axis_a = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized(),
                          axis_b = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    const auto A = T::pose(Eigen::AngleAxisd(3 * u(rng), axis_a).toRotationMatrix().cast<S>(),
                           typename T::Vec3(S(0.05 + 0.05 * u(rng)), S(0.1 * u(rng)), S(0)));
    const auto B =
        T::pose((Eigen::AngleAxisd(1.0 * u(rng), axis_b).toRotationMatrix().cast<S>() * A.linear()),
                A.translation() +
                    typename T::Vec3(S(0.06 + 0.04 * u(rng)), S(0.05 * u(rng)), S(0.05 * u(rng))));
    const auto r = checker.check({A, B}, {S(0), S(1)});
    // Oracle: exact FCL collide at 2001 configurations of the same motion.
    double first = -1;
    for (int k = 0; k <= 2000 && first < 0; ++k)
      if (checker.collide(T::lerp(A, B, k / 2000.0))) first = k / 2000.0;
    if (first >= 0) {
      ++colliding;
      EXPECT_FALSE(r.collision_free) << "trial " << trial << ": missed a contact at " << first;
      EXPECT_LE(double(r.first_collision_time), first + 1e-6) << "trial " << trial;
    } else if (r.collision_free) {
      ++free;
    } else {
      // Only near-misses may be flagged: the gripper, grown by 4.5·tolerance, touches the wall.
      const double t = double(r.first_collision_time);
      bool near = false;
      for (int k = 0; k <= 200 && !near; ++k)
        near = checker.collide(T::lerp(A, B, std::min(1.0, t + k / 200.0 * 0.05)),
                               S(4.5) * checker.options().tolerance);
      EXPECT_TRUE(near) << "trial " << trial << ": collision reported at " << t;
    }
  }
  EXPECT_GT(colliding, 5);
  EXPECT_GT(free, 5);
}

TYPED_TEST(PlanCheckTest, DoorOpenedAwayFromTheCabinetIsFreeAndClosingPastItCollides) {
  using S = TypeParam;
  using T = TestFixture;
  using Iso3 = typename T::Iso3;
  // Cabinet front (static) y ∈ [−0.04, −0.02]; door (moving) y ∈ [0, 0.02] hinged about z at the
  // origin; handle bar (moving) at x ≈ 0.43, y ∈ [0.05, 0.07].
  const auto cabinet = gmap_test::filled_box<S>({-0.05, -0.04, -0.3}, {0.55, -0.02, 0.3}, 0.01);
  const auto door = gmap_test::filled_box<S>({0.0, 0.0, -0.3}, {0.5, 0.02, 0.3}, 0.01);
  const auto handle = gmap_test::filled_box<S>({0.42, 0.02, -0.05}, {0.44, 0.07, 0.05}, 0.01);
  const auto moving = gmap_test::stack<S>(door, handle);
  const auto P = gmap_test::stack<S>(cabinet, moving);
  Eigen::VectorXi mask = Eigen::VectorXi::Zero(P.rows());
  mask.tail(moving.rows()).setOnes();
  gmap::Gripper<S> g;
  // Gripper on the handle: approach −y (towards the door), fingers closing along x.
  Eigen::Matrix<S, 3, 3> R;
  R.col(0) << 0, 0, -1;
  R.col(1) << 1, 0, 0;
  R.col(2) << 0, -1, 0;
  const Iso3 T0 = T::pose(R, typename T::Vec3(S(0.43), S(0.06), S(0)));
  const auto hinge = [](double angle) {
    // Rotation about the z axis through u = 0: M = Translation(u)·R·Translation(−u).
    Iso3 M = Iso3::Identity();
    M.linear() = Eigen::AngleAxis<S>(S(angle), Eigen::Matrix<S, 3, 1>::UnitZ()).toRotationMatrix();
    return M;
  };
  for (auto rep : {SceneRepresentation::octree, SceneRepresentation::box_bvh}) {
    const gmap::StaticScene<S> scene(P, mask, T::options(rep));
    gmap::PlanCheckOptions<S> o;
    o.clearance_cap = S(0.2);
    const gmap::PlanChecker<S> checker(scene, g, o);
    std::vector<Iso3> open, close;
    std::vector<S> times;
    for (int i = 0; i < 50; ++i) {
      const double t = i / 49.0;
      open.push_back(hinge(t * gmap::constants<double>::half_pi()) * T0);
      close.push_back(hinge(-0.5 * t) * T0);
      times.push_back(S(2 * t));
    }
    const auto r = checker.check(open, times);
    EXPECT_TRUE(r.collision_free);
    // The closest waypoint is the first (the door swings away); it is axis-aligned, so the
    // oracle is exact there.
    const double d0 =
        gmap_test::naive_distance(g, T0, {{{-0.05, -0.04, -0.3}, {0.55, -0.02, 0.3}}});
    EXPECT_NEAR(double(r.min_clearance), d0, T::atol());
    EXPECT_GT(r.clearance_lower_bound, S(0));
    EXPECT_LE(r.clearance_lower_bound, r.min_clearance);
    // Fingers closed to 1 cm clamp the 2 cm handle bar: free against the static scene, but a
    // collision against the whole cloud (why the moving part must be left out).
    gmap::Gripper<S> closed;
    closed.set_opening(S(0.01));
    const gmap::StaticScene<S> everything(P, T::options(rep));
    EXPECT_TRUE(gmap::check_plan(scene, closed, open, times).collision_free);
    EXPECT_FALSE(gmap::check_plan(everything, closed, open, times).collision_free);
    // Closing past the closed state drives the gripper into the cabinet.
    const auto rc = checker.check(close, times);
    EXPECT_FALSE(rc.collision_free);
    double first = -1;
    for (int k = 0; k <= 4000 && first < 0; ++k) {
      const double t = k / 4000.0;
      if (checker.collide(hinge(-0.5 * t) * T0)) first = 2 * t;
    }
    ASSERT_GE(first, 0);
    EXPECT_LE(double(rc.first_collision_time), first + 1e-6);
    EXPECT_GE(double(rc.first_collision_time), first - 0.02);  // chords vs arc, and the slack
  }
}

TYPED_TEST(PlanCheckTest, OctreeAndBoxBvhAgree) {
  using S = TypeParam;
  using T = TestFixture;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.25, 0.25), v(-1, 1);
  gmap_test::Points<S> P(2000, 3);
  for (int i = 0; i < 2000; ++i) P.row(i) << S(u(rng)), S(u(rng)), S(0.2 * u(rng));
  gmap::Gripper<S> g;
  const gmap::StaticScene<S> oct(P, T::options(SceneRepresentation::octree)),
      bvh(P, T::options(SceneRepresentation::box_bvh));
  const gmap::PlanChecker<S> co(oct, g), cb(bvh, g);
  int hits = 0, misses = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const auto pose =
        T::pose(Eigen::AngleAxisd(3 * v(rng), Eigen::Vector3d(v(rng), v(rng), v(rng)).normalized())
                    .toRotationMatrix()
                    .cast<S>(),
                typename T::Vec3(S(u(rng)), S(u(rng)), S(0.05 + 0.2 * std::abs(v(rng)))));
    const bool a = co.collide(pose), b = cb.collide(pose);
    EXPECT_EQ(a, b) << "trial " << trial;
    (a ? hits : misses)++;
    if (!a && !b) {
      EXPECT_NEAR(double(co.distance(pose)), double(cb.distance(pose)), T::atol());
    }
  }
  EXPECT_GT(hits, 3);
  EXPECT_GT(misses, 3);
  // A plan sweeping over the cloud: same verdict and time.
  std::vector<typename T::Iso3> plan;
  for (int i = 0; i < 30; ++i) plan.push_back(T::at(-0.3 + 0.02 * i, 0, 0.25 - 0.008 * i));
  const auto ro = co.check(plan), rb = cb.check(plan);
  EXPECT_EQ(ro.collision_free, rb.collision_free);
  EXPECT_FALSE(ro.collision_free);
  EXPECT_EQ(ro.first_collision_segment, rb.first_collision_segment);
  EXPECT_NEAR(double(ro.first_collision_time), double(rb.first_collision_time), 1e-3);
}

TYPED_TEST(PlanCheckTest, TwoThreadsGiveTheSameAnswer) {
  using S = TypeParam;
  using T = TestFixture;
  gmap::Gripper<S> g;
  const gmap::StaticScene<S> scene(T::wall());
  gmap::PlanCheckOptions<S> one, two;
  one.clearance_cap = two.clearance_cap = S(0.3);
  two.threads = 2;
  const gmap::PlanChecker<S> c1(scene, g, one), c2(scene, g, two);
  for (double end_x : {0.1, 0.4}) {  // free, then through the wall
    std::vector<typename T::Iso3> plan;
    std::vector<S> times;
    for (int i = 0; i < 100; ++i) {
      plan.push_back(T::at(-0.3 + (end_x + 0.3) * i / 99.0, 0.002 * i, 0));
      times.push_back(S(0.01 * i));
    }
    const auto a = c1.check(plan, times), b = c2.check(plan, times);
    EXPECT_EQ(a.collision_free, b.collision_free);
    EXPECT_EQ(a.collision_free, end_x < 0.2);
    EXPECT_EQ(a.first_collision_segment, b.first_collision_segment);
    if (!a.collision_free) {
      EXPECT_EQ(a.first_collision_time, b.first_collision_time);
    }
    EXPECT_NEAR(double(a.min_clearance), double(b.min_clearance), T::atol());
  }
}

TYPED_TEST(PlanCheckTest, OptionsChangeWhatIsComputed) {
  using S = TypeParam;
  using T = TestFixture;
  gmap::Gripper<S> g;
  const gmap::StaticScene<S> scene(T::wall());
  // Through the wall and back: two crossings on segments 0 and 1.
  const std::vector<typename T::Iso3> plan{T::at(-0.3, 0, 0), T::at(0.5, 0, 0), T::at(-0.3, 0, 0)};
  gmap::PlanCheckOptions<S> all;
  all.stop_at_first_collision = false;
  const auto every = gmap::check_plan(scene, g, plan, {S(0), S(1), S(2)}, all);
  const auto first = gmap::check_plan(scene, g, plan, {S(0), S(1), S(2)});
  EXPECT_FALSE(every.collision_free);
  EXPECT_EQ(every.first_collision_segment, 0);
  EXPECT_EQ(every.first_collision_time, first.first_collision_time);
  EXPECT_GT(every.queries, first.queries);  // it went on to check segment 1
  // Without the clearance pass: no distance, no bound.
  gmap::PlanCheckOptions<S> fast;
  fast.clearance = false;
  const std::vector<typename T::Iso3> away{T::at(-0.3, 0, 0), T::at(-0.2, 0.1, 0)};
  const auto r = gmap::check_plan(scene, g, away, {S(0), S(1)}, fast);
  EXPECT_TRUE(r.collision_free);
  EXPECT_TRUE(std::isinf(r.min_clearance));
  EXPECT_TRUE(std::isnan(r.clearance_lower_bound));
  // A single waypoint, and threads = 0 (the whole pool).
  gmap::PlanCheckOptions<S> pool;
  pool.threads = 0;
  pool.clearance_cap = S(1);
  const auto one = gmap::check_plan(scene, g, {T::at(0.0, 0, 0)}, {S(0)}, pool);
  EXPECT_TRUE(one.collision_free);
  EXPECT_NEAR(double(one.min_clearance),
              gmap_test::naive_distance(g, T::at(0.0, 0, 0), T::wall_box()), T::atol());
  EXPECT_FALSE(gmap::check_plan(scene, g, {T::at(0.21, 0, 0)}, {S(0)}, pool).collision_free);
}

TYPED_TEST(PlanCheckTest, BadInputThrows) {
  using S = TypeParam;
  using T = TestFixture;
  gmap::Gripper<S> g;
  const gmap::StaticScene<S> scene(T::wall());
  const gmap::PlanChecker<S> checker(scene, g);
  const S nan = std::numeric_limits<S>::quiet_NaN();
  auto expect_throw = [](auto&& call, const char* what) {
    try {
      call();
      ADD_FAILURE() << "no throw: " << what;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] PlanChecker"), std::string::npos) << e.what();
    }
  };
  const auto A = T::at(-0.3, 0, 0), B = T::at(-0.2, 0, 0);
  expect_throw([&] { checker.check({}); }, "empty plan");
  expect_throw([&] { checker.check({A, B}, {S(0)}); }, "mismatched sizes");
  expect_throw([&] { checker.check({A, B}, {S(1), S(0)}); }, "decreasing times");
  expect_throw([&] { checker.check({A, B}, {S(0), nan}); }, "NaN time");
  expect_throw(
      [&] {
        auto C = B;
        C.translation().x() = nan;
        checker.check({A, C});
      },
      "NaN translation");
  expect_throw(
      [&] {
        auto C = B;
        C.linear()(0, 1) = nan;
        checker.check({A, C});
      },
      "NaN rotation");
  expect_throw(
      [&] {
        auto C = B;
        C.linear() *= S(1.1);
        checker.check({A, C});
      },
      "scaled rotation");
  expect_throw(
      [&] {
        auto C = B;
        C.linear().col(0) *= S(-1);
        checker.check({A, C});
      },
      "reflection");
  for (S bad : {S(0), S(-1), nan}) {
    gmap::PlanCheckOptions<S> o;
    o.tolerance = bad;
    expect_throw([&] { gmap::PlanChecker<S> c(scene, g, o); }, "bad tolerance");
    o = {};
    o.clearance_cap = bad;
    expect_throw([&] { gmap::PlanChecker<S> c(scene, g, o); }, "bad clearance cap");
  }
  gmap::StaticSceneOptions<S> coarse;
  coarse.resolution = S(0.02);  // not below the fingers' 0.02 m
  const gmap::StaticScene<S> coarse_scene(T::wall(), coarse);
  expect_throw([&] { gmap::PlanChecker<S> c(coarse_scene, g); }, "voxels as big as a finger");
}
