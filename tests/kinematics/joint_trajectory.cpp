// Tests of gmap/kinematics/joint_trajectory.hpp (paper eq. 18–19): endpoints, distance to the
// axis preserved, displacement along o, the contact fixed in the part's frame, bad input.
#include "gmap/kinematics/joint_trajectory.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <limits>
#include <random>

#include "error_check.hpp"

namespace {

template <class T>
class JointTrajectoryTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(JointTrajectoryTest, Scalars);

template <class S>
using V3 = Eigen::Matrix<S, 3, 1>;

TYPED_TEST(JointTrajectoryTest, RevoluteEndpointsRadiusAndAngles) {
  using S = TypeParam;
  std::mt19937 rng(41);
  std::normal_distribution<double> n(0.0, 1.0);
  const S tol = S(50) * gmap::tol<S>::eps();
  for (int trial = 0; trial < 20; ++trial) {
    const V3<S> o = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();  // not unit on purpose
    const V3<S> a = o.normalized();
    const V3<S> u = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();
    const V3<S> p = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();
    const S angle = S(1.3 * n(rng));
    const Eigen::Index steps = 2 + trial;
    const gmap::RowMatrix<S> P = gmap::revolute_trajectory(p, o, u, angle, steps);
    ASSERT_EQ(P.rows(), steps);
    ASSERT_EQ(P.cols(), 3);
    // Endpoints: p at t = 0; the AngleAxis rotation at t = 1.
    EXPECT_LE((P.row(0).transpose() - p).cwiseAbs().maxCoeff(), tol);
    const V3<S> end = Eigen::AngleAxis<S>(angle, a) * (p - u) + u;
    EXPECT_LE((P.row(steps - 1).transpose() - end).cwiseAbs().maxCoeff(), tol);
    const V3<S> r0 = (p - u) - (p - u).dot(a) * a;
    for (Eigen::Index i = 0; i < steps; ++i) {
      const V3<S> q = P.row(i).transpose();
      const V3<S> r = (q - u) - (q - u).dot(a) * a;
      // Distance to the axis and the height along it are preserved.
      EXPECT_NEAR(r.norm(), r0.norm(), tol);
      EXPECT_NEAR((q - u).dot(a), (p - u).dot(a), tol);
      // The swept angle grows linearly in t (signed about a).
      const S t = S(i) / S(steps - 1);
      if (r0.norm() > S(0.1)) {
        const S swept = std::atan2(r0.cross(r).dot(a), r0.dot(r));
        EXPECT_NEAR(swept, angle * t, S(100) * gmap::tol<S>::eps());
      }
    }
  }
}

TYPED_TEST(JointTrajectoryTest, PrismaticDisplacementAlongAxis) {
  using S = TypeParam;
  std::mt19937 rng(42);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    const V3<S> o = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();
    const V3<S> a = o.normalized();
    const V3<S> p = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();
    const S l = S(0.5 * n(rng));
    const Eigen::Index steps = 2 + 3 * trial;
    gmap::RowMatrix<S> P;
    gmap::prismatic_trajectory(p, o, l, steps, P);
    ASSERT_EQ(P.rows(), steps);
    for (Eigen::Index i = 0; i < steps; ++i) {
      const S t = S(i) / S(steps - 1);
      const V3<S> d = P.row(i).transpose() - p;
      EXPECT_NEAR(d.dot(a), t * l, S(20) * gmap::tol<S>::eps());
      EXPECT_LE((d - d.dot(a) * a).norm(), S(20) * gmap::tol<S>::eps());
    }
    EXPECT_LE((P.row(steps - 1).transpose() - (p + l * a)).cwiseAbs().maxCoeff(),
              S(20) * gmap::tol<S>::eps());
  }
}

// The gripper moves with the part: the contact expressed in the part's frame
// (M(t)⁻¹·T_ee(t) = T_ee(0)) does not change, and the pose origins equal the point version.
TYPED_TEST(JointTrajectoryTest, PoseVersionsCarryTheGripperWithThePart) {
  using S = TypeParam;
  std::mt19937 rng(43);
  std::normal_distribution<double> n(0.0, 1.0);
  const S tol = S(100) * gmap::tol<S>::eps();
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::Matrix<double, 6, 1> xi;
    for (int k = 0; k < 6; ++k) xi(k) = n(rng);
    const gmap::SE3<S> T0 = gmap::SE3d::exp(xi).cast<S>();
    const V3<S> o = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();
    const V3<S> a = o.normalized();
    const V3<S> u = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();
    const S angle = S(n(rng)), l = S(0.3 * n(rng));
    const Eigen::Index steps = 7;
    const auto rev = gmap::revolute_trajectory(T0, o, u, angle, steps);
    const auto pri = gmap::prismatic_trajectory(T0, o, l, steps);
    const auto Prev = gmap::revolute_trajectory(T0.translation(), o, u, angle, steps);
    const auto Ppri = gmap::prismatic_trajectory(T0.translation(), o, l, steps);
    ASSERT_EQ(rev.size(), std::size_t(steps));
    ASSERT_EQ(pri.size(), std::size_t(steps));
    for (Eigen::Index i = 0; i < steps; ++i) {
      const S t = S(i) / S(steps - 1);
      // The part's motion written plainly: rotation about the line (u, a) / translation.
      Eigen::Transform<S, 3, Eigen::Isometry> Mr =
          Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
      Mr.translate(u).rotate(Eigen::AngleAxis<S>(angle * t, a)).translate(-u);
      Eigen::Transform<S, 3, Eigen::Isometry> Mp =
          Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
      Mp.translate(V3<S>(t * l * a));
      const auto in_part_r = Mr.inverse() * rev[i].isometry();
      const auto in_part_p = Mp.inverse() * pri[i].isometry();
      EXPECT_LE((in_part_r.matrix() - T0.matrix()).cwiseAbs().maxCoeff(), tol);
      EXPECT_LE((in_part_p.matrix() - T0.matrix()).cwiseAbs().maxCoeff(), tol);
      EXPECT_LE((rev[i].translation() - Prev.row(i).transpose()).cwiseAbs().maxCoeff(), tol);
      EXPECT_LE((pri[i].translation() - Ppri.row(i).transpose()).cwiseAbs().maxCoeff(), tol);
    }
  }
}

TYPED_TEST(JointTrajectoryTest, BadInputThrows) {
  using S = TypeParam;
  const V3<S> p(S(1), S(0), S(0)), o(S(0), S(0), S(1)), u = V3<S>::Zero();
  const S nan = std::numeric_limits<S>::quiet_NaN();
  auto msg = [](auto&& f) {
    try {
      f();
    } catch (const gmap::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  EXPECT_NE(msg([&] {
              gmap::revolute_trajectory(p, o, u, S(1), 1);
            }).find("[gmap] revolute_trajectory: steps = 1 < 2"),
            std::string::npos);
  EXPECT_NE(msg([&] {
              gmap::prismatic_trajectory(p, o, S(1), 0);
            }).find("[gmap] prismatic_trajectory: steps = 0 < 2"),
            std::string::npos);
  EXPECT_NE(msg([&] { gmap::revolute_trajectory(p, V3<S>::Zero(), u, S(1), 5); }).find("zero"),
            std::string::npos);
  EXPECT_NE(
      msg([&] { gmap::prismatic_trajectory(p, V3<S>(nan, S(0), S(1)), S(1), 5); }).find("NaN"),
      std::string::npos);
  EXPECT_THROW(gmap::revolute_trajectory(p, o, u, nan, 5), gmap::invalid_argument);
  EXPECT_THROW(gmap::revolute_trajectory(p, o, V3<S>(nan, S(0), S(0)), S(1), 5),
               gmap::invalid_argument);
  EXPECT_THROW(gmap::revolute_trajectory(V3<S>(nan, S(0), S(0)), o, u, S(1), 5),
               gmap::invalid_argument);
  EXPECT_THROW(gmap::prismatic_trajectory(p, o, nan, 5), gmap::invalid_argument);
  const gmap::SE3<S> T;
  EXPECT_THROW(gmap::revolute_trajectory(T, o, u, S(1), 1), gmap::invalid_argument);
  EXPECT_THROW(gmap::prismatic_trajectory(T, V3<S>::Zero(), S(1), 4), gmap::invalid_argument);
  EXPECT_THROW(gmap::prismatic_trajectory(T, o, nan, 4), gmap::invalid_argument);
  EXPECT_THROW(gmap::revolute_trajectory(T, o, u, nan, 4), gmap::invalid_argument);
  // Dynamic-size input of the wrong length.
  const Eigen::Matrix<S, Eigen::Dynamic, 1> p4 = Eigen::Matrix<S, Eigen::Dynamic, 1>::Zero(4);
  EXPECT_THROW(gmap::prismatic_trajectory(p4, o, S(1), 4), gmap::invalid_argument);
}

// A dynamic-size axis must have exactly 3 entries, in the point and the pose forms.
TYPED_TEST(JointTrajectoryTest, DynamicAxisOfAnotherSizeIsRefused) {
  using S = TypeParam;
  using gmap::test::expect_error;
  using VX = Eigen::Matrix<S, Eigen::Dynamic, 1>;
  const V3<S> p(S(1), S(0), S(0)), u = V3<S>::Zero();
  const gmap::SE3<S> T;
  for (Eigen::Index n : {0, 2, 4}) {
    const VX o = VX::Ones(n);
    const std::string what = "axis o has " + std::to_string(n) + " entries; pass 3";
    expect_error([&] { gmap::prismatic_trajectory(p, o, S(1), 4); }, "prismatic_trajectory", what);
    expect_error([&] { gmap::revolute_trajectory(p, o, u, S(1), 4); }, "revolute_trajectory", what);
    expect_error([&] { gmap::prismatic_trajectory(T, o, S(1), 4); }, "prismatic_trajectory", what);
    expect_error([&] { gmap::revolute_trajectory(T, o, u, S(1), 4); }, "revolute_trajectory", what);
  }
}

TEST(JointTrajectory, OutputReuseDoesNotReallocate) {
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P(9, 3);
  const double* data = P.data();
  gmap::revolute_trajectory(Eigen::Vector3d(1, 0, 0), Eigen::Vector3d::UnitZ(),
                            Eigen::Vector3d::Zero(), 1.0, 9, P);
  EXPECT_EQ(P.data(), data);
  std::vector<gmap::SE3d> poses;
  poses.reserve(9);
  const auto* pd = poses.data();
  gmap::revolute_trajectory(gmap::SE3d(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::Zero(), 1.0, 9,
                            poses);
  EXPECT_EQ(poses.data(), pd);
}

}  // namespace
