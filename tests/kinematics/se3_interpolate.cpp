// Tests of gmap/kinematics/se3_interpolate.hpp: endpoints, constant screw, left invariance and
// agreement of the SO(3) geodesic with Eigen's quaternion slerp.
#include "gmap/kinematics/se3_interpolate.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>

namespace {

template <class T>
class Se3InterpolateTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Se3InterpolateTest, Scalars);

template <class S>
gmap::SE3<S> random_pose(std::mt19937& rng, double max_angle = 2.5) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> ang(0.0, max_angle);
  Eigen::Matrix<double, 6, 1> xi;
  xi.head<3>() = Eigen::Vector3d(n(rng), n(rng), n(rng));
  xi.tail<3>() = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized() * ang(rng);
  return gmap::SE3d::exp(xi).cast<S>();
}

template <class S>
S diff(const gmap::SE3<S>& A, const gmap::SE3<S>& B) {
  return (A.matrix() - B.matrix()).cwiseAbs().maxCoeff();
}

TYPED_TEST(Se3InterpolateTest, EndpointsAndMidpointSymmetry) {
  using S = TypeParam;
  std::mt19937 rng(21);
  const S tol = S(200) * gmap::tol<S>::eps();
  for (int i = 0; i < 30; ++i) {
    const auto A = random_pose<S>(rng), B = random_pose<S>(rng);
    EXPECT_LE(diff(gmap::interpolate(A, B, S(0)), A), tol);
    EXPECT_LE(diff(gmap::interpolate(A, B, S(1)), B), tol);
    // Constant screw: T(½)·(T(0)⁻¹·T(½)) = T(1).
    const auto M = gmap::interpolate(A, B, S(0.5));
    EXPECT_LE(diff(M * (A.inverse() * M), B), tol);
  }
}

TYPED_TEST(Se3InterpolateTest, LeftInvariance) {
  using S = TypeParam;
  std::mt19937 rng(22);
  const S tol = S(500) * gmap::tol<S>::eps();
  for (int i = 0; i < 30; ++i) {
    const auto A = random_pose<S>(rng), B = random_pose<S>(rng), C = random_pose<S>(rng);
    for (S t : {S(0.25), S(0.6)})
      EXPECT_LE(diff(gmap::interpolate(C * A, C * B, t), C * gmap::interpolate(A, B, t)), tol);
  }
}

TYPED_TEST(Se3InterpolateTest, RotationMatchesQuaternionSlerp) {
  using S = TypeParam;
  std::mt19937 rng(23);
  for (int i = 0; i < 30; ++i) {
    // Relative angle < π so both take the short way.
    const auto A = random_pose<S>(rng, 1.4), B = random_pose<S>(rng, 1.4);
    for (S t : {S(0.1), S(0.5), S(0.9)}) {
      const Eigen::Quaternion<S> qa(A.rotation()), qb(B.rotation());
      const Eigen::Matrix<S, 3, 3> ref = qa.slerp(t, qb).toRotationMatrix();
      const Eigen::Matrix<S, 3, 3> R = gmap::interpolate(A.rotation(), B.rotation(), t);
      EXPECT_LE((R - ref).cwiseAbs().maxCoeff(), S(100) * gmap::tol<S>::eps());
      // The SE(3) screw has the same rotation part.
      EXPECT_LE((gmap::interpolate(A, B, t).rotation() - ref).cwiseAbs().maxCoeff(),
                S(100) * gmap::tol<S>::eps());
    }
  }
}

TYPED_TEST(Se3InterpolateTest, NonFiniteParameterThrows) {
  using S = TypeParam;
  const gmap::SE3<S> A;
  EXPECT_THROW(gmap::interpolate(A, A, std::numeric_limits<S>::quiet_NaN()),
               gmap::invalid_argument);
  EXPECT_THROW(gmap::interpolate(A, A, std::numeric_limits<S>::infinity()), gmap::invalid_argument);
}

}  // namespace
