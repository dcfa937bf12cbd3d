// Tests of gmap/kinematics/joint.hpp: motion against a plain Eigen::AngleAxis formula, the
// group property of motions, validation and cast.
#include "gmap/kinematics/joint.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>

template struct gmap::Joint<float>;  // compile every member (STYLE R10)
template struct gmap::Joint<double>;

namespace {

template <class T>
class JointTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(JointTest, Scalars);

template <class S>
gmap::Joint<S> random_joint(std::mt19937& rng, gmap::JointType type) {
  std::normal_distribution<double> n(0.0, 1.0);
  gmap::Joint<S> j;
  j.type = type;
  j.axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized().cast<S>();
  j.origin = Eigen::Vector3d(n(rng), n(rng), n(rng)).cast<S>();
  j.range = S(type == gmap::JointType::revolute ? 1.9 : 0.45);
  j.state = S(0.3);
  return j;
}

TYPED_TEST(JointTest, RevoluteMotionIsEquation19) {
  using S = TypeParam;
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 30; ++i) {
    const auto j = random_joint<S>(rng, gmap::JointType::revolute);
    const S s0 = S(u(rng)), s1 = S(u(rng));
    const Eigen::Matrix<S, 3, 1> p(S(u(rng)), S(u(rng)), S(u(rng)));
    // Oracle: eq. 19 written plainly with Eigen::AngleAxis.
    const Eigen::Matrix<S, 3, 1> ref =
        Eigen::AngleAxis<S>((s1 - s0) * j.range, j.axis) * (p - j.origin) + j.origin;
    EXPECT_LE((j.motion(s0, s1) * p - ref).cwiseAbs().maxCoeff(), S(20) * gmap::tol<S>::eps());
    EXPECT_LE((j.motion_se3(s0, s1) * p - ref).cwiseAbs().maxCoeff(), S(20) * gmap::tol<S>::eps());
    EXPECT_EQ(j.displacement(s0, s1), (s1 - s0) * j.range);
  }
}

TYPED_TEST(JointTest, PrismaticMotionIsEquation18) {
  using S = TypeParam;
  std::mt19937 rng(32);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 30; ++i) {
    const auto j = random_joint<S>(rng, gmap::JointType::prismatic);
    const S s0 = S(u(rng)), s1 = S(u(rng));
    const Eigen::Matrix<S, 3, 1> p(S(u(rng)), S(u(rng)), S(u(rng)));
    const Eigen::Matrix<S, 3, 1> ref = p + (s1 - s0) * j.range * j.axis;
    EXPECT_LE((j.motion(s0, s1) * p - ref).cwiseAbs().maxCoeff(), S(8) * gmap::tol<S>::eps());
    EXPECT_TRUE(j.motion(s0, s1).linear().isIdentity(S(0)));
  }
}

TYPED_TEST(JointTest, MotionsCompose) {
  using S = TypeParam;
  std::mt19937 rng(33);
  for (auto type : {gmap::JointType::revolute, gmap::JointType::prismatic}) {
    const auto j = random_joint<S>(rng, type);
    const S a = S(0.1), b = S(0.55), c = S(0.9);
    const auto M = j.motion(b, c) * j.motion(a, b);
    EXPECT_LE((M.matrix() - j.motion(a, c).matrix()).cwiseAbs().maxCoeff(),
              S(20) * gmap::tol<S>::eps());
    EXPECT_LE((j.motion(a, a).matrix() - Eigen::Matrix<S, 4, 4>::Identity()).cwiseAbs().maxCoeff(),
              S(0));
    // Points on a revolute axis do not move.
    if (type == gmap::JointType::revolute) {
      const Eigen::Matrix<S, 3, 1> q = j.origin + S(0.7) * j.axis;
      EXPECT_LE((j.motion(a, c) * q - q).cwiseAbs().maxCoeff(), S(20) * gmap::tol<S>::eps());
    }
  }
}

TYPED_TEST(JointTest, ValidateNormalizesAndRejects) {
  using S = TypeParam;
  gmap::Joint<S> j;
  j.axis = Eigen::Matrix<S, 3, 1>(S(0), S(3), S(4));
  j.validate();
  EXPECT_NEAR(j.axis.norm(), S(1), S(2) * gmap::tol<S>::eps());
  EXPECT_NEAR(j.axis(1), S(0.6), S(2) * gmap::tol<S>::eps());

  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  auto expect_throw = [](gmap::Joint<S> bad, const char* needle) {
    try {
      bad.validate("my_function");
      ADD_FAILURE() << "no throw for " << needle;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] my_function: "), std::string::npos);
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  gmap::Joint<S> b = j;
  b.axis.setZero();
  expect_throw(b, "zero");
  b = j;
  b.axis(0) = nan;
  expect_throw(b, "NaN");
  b = j;
  b.axis(2) = inf;
  expect_throw(b, "infinite");
  b = j;
  b.origin(1) = nan;
  expect_throw(b, "origin");
  b = j;
  b.range = S(0);
  expect_throw(b, "range");
  b = j;
  b.range = S(-1);
  expect_throw(b, "range");
  b = j;
  b.range = inf;
  expect_throw(b, "range");
  b = j;
  b.state = S(1.5);
  expect_throw(b, "outside [0, 1]");
  b = j;
  b.state = S(-0.01);
  expect_throw(b, "outside [0, 1]");
  b = j;
  b.state = nan;
  expect_throw(b, "outside [0, 1]");
  EXPECT_THROW(gmap::Joint<S>::validate_state(S(2), "f", "s_target"), gmap::invalid_argument);
  EXPECT_NO_THROW(gmap::Joint<S>::validate_state(S(1), "f", "s_target"));
  EXPECT_NO_THROW(gmap::Joint<S>::validate_state(S(0), "f", "s_target"));
}

TEST(Joint, CastKeepsEveryField) {
  std::mt19937 rng(34);
  const auto j = random_joint<double>(rng, gmap::JointType::prismatic);
  const gmap::Jointf f = j.cast<float>();
  EXPECT_EQ(f.type, j.type);
  EXPECT_EQ(f.axis, j.axis.cast<float>());
  EXPECT_EQ(f.origin, j.origin.cast<float>());
  EXPECT_EQ(f.range, float(j.range));
  EXPECT_EQ(f.state, float(j.state));
}

}  // namespace
