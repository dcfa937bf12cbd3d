// Tests of gmap/kinematics/se3.hpp against Eigen's matrix exponential, Eigen::Isometry3 and
// Eigen's AutoDiffScalar.
#include "gmap/kinematics/se3.hpp"

#include <gtest/gtest.h>

#include <random>
#include <unsupported/Eigen/AutoDiff>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

template class gmap::SE3<float>;  // compile every member (STYLE R10)
template class gmap::SE3<double>;
template class gmap::SE3<Eigen::AutoDiffScalar<Eigen::Matrix<double, 6, 1>>>;

namespace {

template <class T>
class Se3Test : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Se3Test, Scalars);

template <class S>
using V6 = Eigen::Matrix<S, 6, 1>;

// Twists with random, tiny (and zero) and near-π rotation parts.
template <class S>
std::vector<V6<S>> twists() {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> ang(0.0, 3.0);
  auto axis = [&] { return Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized(); };
  std::vector<V6<S>> out;
  auto add = [&](double theta) {
    V6<double> xi;
    xi.head<3>() = Eigen::Vector3d(n(rng), n(rng), n(rng));
    xi.tail<3>() = axis() * theta;
    out.push_back(xi.cast<S>());
  };
  out.push_back(V6<S>::Zero());
  for (int i = 0; i < 40; ++i) add(ang(rng));
  for (double t : {0.0, 1e-12, 1e-8, 1e-5, 1e-3}) add(t);
  const double pi = 3.14159265358979323846;
  for (double d : {1e-1, 1e-2, 1e-3}) add(pi - d);
  return out;
}

// The 4×4 twist matrix [[ω]× v; 0 0].
Eigen::Matrix4d twist_matrix(const V6<double>& xi) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
  X.topLeftCorner<3, 3>() = gmap::so3::hat(Eigen::Vector3d(xi.tail<3>()));
  X.topRightCorner<3, 1>() = xi.head<3>();
  return X;
}

TYPED_TEST(Se3Test, ExpMatchesMatrixExponential) {
  using S = TypeParam;
  for (const V6<S>& xi : twists<S>()) {
    const Eigen::Matrix4d ref = twist_matrix(xi.template cast<double>()).exp();
    const Eigen::Matrix4d got = gmap::SE3<S>::exp(xi).matrix().template cast<double>();
    // J_l(ω)·v sums terms of size |v|·θ²: rounding scales with 1 + |ξ|².
    EXPECT_LE((got - ref).cwiseAbs().maxCoeff(),
              double(S(20) * gmap::tol<S>::eps() * (S(1) + xi.squaredNorm())))
        << xi.transpose();
  }
}

TYPED_TEST(Se3Test, LogInvertsExp) {
  using S = TypeParam;
  // Near π, J_l⁻¹ amplifies rounding of t by up to ~π²/4·|v|; allow a larger multiplier.
  for (const V6<S>& xi : twists<S>()) {
    const V6<S> xi2 = gmap::SE3<S>::exp(xi).log();
    EXPECT_LE((xi2 - xi).cwiseAbs().maxCoeff(), S(500) * gmap::tol<S>::eps()) << xi.transpose();
  }
}

TYPED_TEST(Se3Test, CompositionInverseAndIsometryInterop) {
  using S = TypeParam;
  const auto xs = twists<S>();
  const S tol = S(100) * gmap::tol<S>::eps();
  for (std::size_t i = 0; i + 1 < xs.size(); ++i) {
    const gmap::SE3<S> A = gmap::SE3<S>::exp(xs[i]), B = gmap::SE3<S>::exp(xs[i + 1]);
    const Eigen::Transform<S, 3, Eigen::Isometry> Ai = A.isometry(), Bi = B.isometry();
    // Composition equals Eigen's.
    EXPECT_LE(((A * B).matrix() - (Ai * Bi).matrix()).cwiseAbs().maxCoeff(), tol);
    // Inverse equals Eigen's and composes to the identity.
    EXPECT_LE((A.inverse().matrix() - Ai.inverse().matrix()).cwiseAbs().maxCoeff(), tol);
    EXPECT_LE(
        ((A * A.inverse()).matrix() - Eigen::Matrix<S, 4, 4>::Identity()).cwiseAbs().maxCoeff(),
        tol);
    // Point action equals Eigen's.
    const Eigen::Matrix<S, 3, 1> p(S(0.3), S(-1.2), S(2.0));
    EXPECT_LE((A * p - Ai * p).cwiseAbs().maxCoeff(), tol);
    // Round trip through Eigen::Isometry and the implicit conversion.
    const gmap::SE3<S> A2(Ai);
    EXPECT_EQ(A2.matrix(), A.matrix());
    const Eigen::Transform<S, 3, Eigen::Isometry> Aimp = A;
    EXPECT_EQ(Aimp.matrix(), Ai.matrix());
    // exp(−ξ) = exp(ξ)⁻¹.
    EXPECT_LE(
        (gmap::SE3<S>::exp(V6<S>(-xs[i])).matrix() - A.inverse().matrix()).cwiseAbs().maxCoeff(),
        tol * (S(1) + xs[i].squaredNorm()));
  }
}

TYPED_TEST(Se3Test, CastAndFactories) {
  using S = TypeParam;
  const gmap::SE3d T = gmap::SE3d::exp(twists<double>()[3]);
  const gmap::SE3<S> Ts = T.template cast<S>();
  EXPECT_LE((Ts.matrix().template cast<double>() - T.matrix()).cwiseAbs().maxCoeff(),
            double(S(10) * gmap::tol<S>::eps()));
  const Eigen::Matrix<S, 3, 1> t(S(1), S(2), S(3));
  const Eigen::Matrix<S, 3, 1> zero = Eigen::Matrix<S, 3, 1>::Zero();
  EXPECT_EQ(gmap::SE3<S>::Translation(t) * zero, t);
  EXPECT_TRUE(gmap::SE3<S>::Identity().matrix().isIdentity(S(0)));
  const Eigen::Matrix<S, 3, 1> w(S(0), S(0), gmap::constants<S>::half_pi());
  const Eigen::Matrix<S, 3, 1> x = gmap::SE3<S>::Rotation(w) * Eigen::Matrix<S, 3, 1>::UnitX();
  EXPECT_NEAR(x(1), S(1), S(4) * gmap::tol<S>::eps());
  EXPECT_NEAR(x(0), S(0), S(4) * gmap::tol<S>::eps());
}

// A rotation about the line through u with direction a is exp((u × ω, ω)), ω = θa.
TYPED_TEST(Se3Test, ScrewAboutOffsetAxis) {
  using S = TypeParam;
  const Eigen::Matrix<S, 3, 1> u(S(0.5), S(-0.2), S(1.0));
  const Eigen::Matrix<S, 3, 1> a = Eigen::Matrix<S, 3, 1>(S(1), S(2), S(-1)).normalized();
  const S theta = S(1.1);
  V6<S> xi;
  xi.template tail<3>() = theta * a;
  xi.template head<3>() = u.cross(Eigen::Matrix<S, 3, 1>(theta * a));
  const gmap::SE3<S> T = gmap::SE3<S>::exp(xi);
  const Eigen::Matrix<S, 3, 1> p(S(2), S(0.1), S(-0.4));
  const Eigen::Matrix<S, 3, 1> ref = Eigen::AngleAxis<S>(theta, a) * (p - u) + u;
  EXPECT_LE((T * p - ref).cwiseAbs().maxCoeff(), S(20) * gmap::tol<S>::eps());
}

// Autodiff: d/dε log(exp(ξ + ε)·exp(ξ)⁻¹) at ε = 0 equals the SE(3) left Jacobian, whose
// rotation block is J_l(ω) and whose translation-by-translation block is J_l(ω)
// (Barfoot eq. 7.91: J = [[J_l, Q], [0, J_l]] in (v, ω) order).
TEST(Se3AutoDiff, DerivativeBlocksMatchLeftJacobian) {
  using AD = Eigen::AutoDiffScalar<Eigen::Matrix<double, 6, 1>>;
  for (const V6<double>& xi : twists<double>()) {
    if (xi.tail<3>().norm() > 3.0) continue;
    Eigen::Matrix<AD, 6, 1> eps;
    for (int i = 0; i < 6; ++i) eps(i) = AD(0.0, 6, i);
    const gmap::SE3<AD> T0 = gmap::SE3<double>::exp(xi).template cast<AD>();
    const Eigen::Matrix<AD, 6, 1> x_ad = xi.cast<AD>() + eps;
    const Eigen::Matrix<AD, 6, 1> d = (gmap::SE3<AD>::exp(x_ad) * T0.inverse()).log();
    Eigen::Matrix<double, 6, 6> J;
    for (int r = 0; r < 6; ++r) J.row(r) = d(r).derivatives().transpose();
    const Eigen::Matrix3d Jl = gmap::so3::left_jacobian(Eigen::Vector3d(xi.tail<3>()));
    EXPECT_LE((J.block(0, 0, 3, 3) - Jl).cwiseAbs().maxCoeff(), 1e-9) << xi.transpose();
    EXPECT_LE((J.block(3, 3, 3, 3) - Jl).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LE(J.block(3, 0, 3, 3).cwiseAbs().maxCoeff(), 1e-9);
    // And the same matrix by central differences in double.
    const double h = gmap::tol<double>::eps_13();
    const gmap::SE3d T0d = gmap::SE3d::exp(xi);
    for (int k = 0; k < 6; ++k) {
      const V6<double> e = V6<double>::Unit(k) * h;
      const V6<double> fp = (gmap::SE3d::exp(V6<double>(xi + e)) * T0d.inverse()).log();
      const V6<double> fm = (gmap::SE3d::exp(V6<double>(xi - e)) * T0d.inverse()).log();
      EXPECT_LE(((fp - fm) / (2 * h) - J.col(k)).cwiseAbs().maxCoeff(), 1e-7);
    }
  }
}

}  // namespace
