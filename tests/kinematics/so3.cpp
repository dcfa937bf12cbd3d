// Tests of gmap/kinematics/so3.hpp against Eigen::AngleAxis, Eigen's matrix exponential,
// central finite differences and Eigen's AutoDiffScalar.
#include "gmap/kinematics/so3.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>
#include <unsupported/Eigen/AutoDiff>
#include <unsupported/Eigen/MatrixFunctions>
#include <vector>

namespace {

template <class T>
class So3Test : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(So3Test, Scalars);

template <class S>
using V3 = Eigen::Matrix<S, 3, 1>;
template <class S>
using M3 = Eigen::Matrix<S, 3, 3>;

// Random unit axis with a fixed-seed generator.
template <class S>
V3<S> random_axis(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d a(n(rng), n(rng), n(rng));
  return a.normalized().cast<S>();
}

// Rotation vectors covering random angles, tiny angles (incl. zero) and angles near π.
template <class S>
std::vector<V3<S>> samples(bool include_pi = false) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> ang(0.0, 3.0);
  std::vector<V3<S>> out;
  out.push_back(V3<S>::Zero());
  for (int i = 0; i < 50; ++i) out.push_back(random_axis<S>(rng) * S(ang(rng)));
  for (double tiny : {1e-12, 1e-8, 1e-6, 1e-4, 1e-3})
    for (int i = 0; i < 3; ++i) out.push_back(random_axis<S>(rng) * S(tiny));
  const double pi = 3.14159265358979323846;
  // Float cannot represent π − 1e-6 distinctly from its neighbours well; stay above its ulp.
  const std::vector<double> deltas = std::is_same_v<S, float>
                                         ? std::vector<double>{1e-1, 1e-2, 1e-3, 1e-5}
                                         : std::vector<double>{1e-1, 1e-2, 1e-4, 1e-7, 1e-10};
  for (double d : deltas)
    for (int i = 0; i < 3; ++i) out.push_back(random_axis<S>(rng) * S(pi - d));
  if (include_pi)
    for (int i = 0; i < 3; ++i) out.push_back(random_axis<S>(rng) * gmap::constants<S>::pi());
  return out;
}

template <class S>
S max_abs(const M3<S>& A) {
  return A.cwiseAbs().maxCoeff();
}

TYPED_TEST(So3Test, HatIsCrossProductAndVeeInvertsIt) {
  using S = TypeParam;
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int i = 0; i < 20; ++i) {
    V3<S> w(S(u(rng)), S(u(rng)), S(u(rng))), v(S(u(rng)), S(u(rng)), S(u(rng)));
    const M3<S> W = gmap::so3::hat(w);
    EXPECT_LE((W * v - w.cross(v)).cwiseAbs().maxCoeff(), S(8) * gmap::tol<S>::eps());
    EXPECT_LE(max_abs<S>(W + W.transpose()), S(0));
    EXPECT_EQ(gmap::so3::vee(W), w);
  }
}

TYPED_TEST(So3Test, ExpMatchesAngleAxis) {
  using S = TypeParam;
  // Rodrigues and AngleAxis differ only by rounding of a few products.
  const S tol = S(10) * gmap::tol<S>::eps();
  for (const V3<S>& w : samples<S>(true)) {
    const S theta = w.norm();
    const M3<S> R_ref =
        theta > S(0) ? Eigen::AngleAxis<S>(theta, w / theta).toRotationMatrix() : M3<S>::Identity();
    EXPECT_LE(max_abs<S>(gmap::so3::exp(w) - R_ref), tol) << w.transpose();
  }
}

TYPED_TEST(So3Test, ExpMatchesMatrixExponential) {
  using S = TypeParam;
  const S tol = S(10) * gmap::tol<S>::eps();
  for (const V3<S>& w : samples<S>(true)) {
    // Oracle in double: the Padé matrix exponential of [ω]×.
    const Eigen::Matrix3d W = gmap::so3::hat(w.template cast<double>());
    const Eigen::Matrix3d R_ref = W.exp();
    const M3<S> R = gmap::so3::exp(w);
    EXPECT_LE((R.template cast<double>() - R_ref).cwiseAbs().maxCoeff(), double(tol));
  }
}

TYPED_TEST(So3Test, ExpIsAProperRotation) {
  using S = TypeParam;
  for (const V3<S>& w : samples<S>(true)) {
    const M3<S> R = gmap::so3::exp(w);
    EXPECT_LE(max_abs<S>(R.transpose() * R - M3<S>::Identity()), S(10) * gmap::tol<S>::eps());
    EXPECT_NEAR(R.determinant(), S(1), S(10) * gmap::tol<S>::eps());
  }
}

TYPED_TEST(So3Test, LogInvertsExpIncludingNearPi) {
  using S = TypeParam;
  // Near π the angle is recovered from atan2 of a tiny sine: a few eps absolute, times |ω|.
  const S tol = S(50) * gmap::tol<S>::eps();
  for (const V3<S>& w : samples<S>()) {
    const V3<S> w2 = gmap::so3::log(gmap::so3::exp(w));
    EXPECT_LE((w2 - w).cwiseAbs().maxCoeff(), tol) << "w = " << w.transpose();
  }
}

TYPED_TEST(So3Test, ExpOfLogAtExactlyPi) {
  using S = TypeParam;
  std::mt19937 rng(7);
  for (int i = 0; i < 20; ++i) {
    const V3<S> a = random_axis<S>(rng);
    const M3<S> R = Eigen::AngleAxis<S>(gmap::constants<S>::pi(), a).toRotationMatrix();
    const V3<S> w = gmap::so3::log(R);
    EXPECT_NEAR(w.norm(), gmap::constants<S>::pi(), S(10) * gmap::tol<S>::eps());
    EXPECT_LE(max_abs<S>(gmap::so3::exp(w) - R), S(20) * gmap::tol<S>::eps());
    // The axis is ±a.
    EXPECT_NEAR(std::abs(w.normalized().dot(a)), S(1), S(10) * gmap::tol<S>::eps());
  }
}

TYPED_TEST(So3Test, LogMatchesEigenAngleAxisFromMatrix) {
  using S = TypeParam;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ang(0.0, 3.0);
  for (int i = 0; i < 50; ++i) {
    const V3<S> a = random_axis<S>(rng);
    const M3<S> R = Eigen::AngleAxis<S>(S(ang(rng)), a).toRotationMatrix();
    const Eigen::AngleAxis<double> ref(R.template cast<double>());
    const Eigen::Vector3d w_ref = ref.angle() * ref.axis();
    EXPECT_LE((gmap::so3::log(R).template cast<double>() - w_ref).cwiseAbs().maxCoeff(),
              double(S(50) * gmap::tol<S>::eps()));
  }
}

TYPED_TEST(So3Test, GroupIdentities) {
  using S = TypeParam;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ang(-3.0, 3.0);
  const S tol = S(20) * gmap::tol<S>::eps();
  for (int i = 0; i < 30; ++i) {
    const V3<S> a = random_axis<S>(rng);
    const S t1 = S(ang(rng)), t2 = S(ang(rng));
    // Rotations about one axis commute and add.
    EXPECT_LE(max_abs<S>(gmap::so3::exp(V3<S>(a * t1)) * gmap::so3::exp(V3<S>(a * t2)) -
                         Eigen::AngleAxis<S>(t1 + t2, a).toRotationMatrix()),
              tol);
    // exp(−ω) = exp(ω)ᵀ.
    const V3<S> w = a * t1;
    EXPECT_LE(max_abs<S>(gmap::so3::exp(V3<S>(-w)) - gmap::so3::exp(w).transpose()), tol);
  }
}

// Left Jacobian against central finite differences in double:
// d/dt log(exp(ω + t·δ)·exp(ω)ᵀ)|₀ = J_l(ω)·δ.
TEST(So3Jacobian, LeftJacobianMatchesFiniteDifferences) {
  const double h = gmap::tol<double>::eps_13();
  for (const Eigen::Vector3d& w : samples<double>()) {
    if (w.norm() > 3.0) continue;  // stay away from the log's cut at π
    const Eigen::Matrix3d J = gmap::so3::left_jacobian(w);
    Eigen::Matrix3d J_num;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d d = Eigen::Vector3d::Unit(k);
      const Eigen::Matrix3d Rt = gmap::so3::exp(w).transpose();
      const Eigen::Vector3d fp =
          gmap::so3::log(Eigen::Matrix3d(gmap::so3::exp(Eigen::Vector3d(w + h * d)) * Rt));
      const Eigen::Vector3d fm =
          gmap::so3::log(Eigen::Matrix3d(gmap::so3::exp(Eigen::Vector3d(w - h * d)) * Rt));
      J_num.col(k) = (fp - fm) / (2 * h);
    }
    // Truncation h² plus rounding eps/h: both ≈ 1e-10; allow 1e-8 for the |ω|≈3 curvature.
    EXPECT_LE((J - J_num).cwiseAbs().maxCoeff(), 1e-8) << w.transpose();
    EXPECT_LE((gmap::so3::left_jacobian_inverse(w) * J - Eigen::Matrix3d::Identity())
                  .cwiseAbs()
                  .maxCoeff(),
              1e3 * gmap::tol<double>::eps());
  }
}

TYPED_TEST(So3Test, LeftJacobianInverseIsInverse) {
  using S = TypeParam;
  for (const V3<S>& w : samples<S>(true)) {
    const M3<S> I = gmap::so3::left_jacobian_inverse(w) * gmap::so3::left_jacobian(w);
    // Both factors hold [ω]×² terms of size θ²: rounding scales with 1 + θ².
    EXPECT_LE(max_abs<S>(I - M3<S>::Identity()),
              S(50) * gmap::tol<S>::eps() * (S(1) + w.squaredNorm()))
        << w.transpose();
  }
}

using AD = Eigen::AutoDiffScalar<Eigen::Vector3d>;

Eigen::Matrix<AD, 3, 1> seed(const Eigen::Vector3d& w) {
  Eigen::Matrix<AD, 3, 1> x;
  for (int i = 0; i < 3; ++i) x(i) = AD(w(i), 3, i);
  return x;
}

// Autodiff of Rodrigues: ∂R/∂ωᵢ = [J_l(ω)·eᵢ]×·R (the left Jacobian's defining property),
// including ω = 0 where the Taylor branch must give ∂R/∂ωᵢ = [eᵢ]×.
TEST(So3AutoDiff, ExpDerivativeIsLeftJacobian) {
  for (const Eigen::Vector3d& w : samples<double>(true)) {
    const Eigen::Matrix<AD, 3, 3> R_ad = gmap::so3::exp(seed(w));
    Eigen::Matrix3d R;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = R_ad(r, c).value();
    const Eigen::Matrix3d J = gmap::so3::left_jacobian(w);
    for (int i = 0; i < 3; ++i) {
      Eigen::Matrix3d dR;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) dR(r, c) = R_ad(r, c).derivatives()(i);
      const Eigen::Matrix3d expect = gmap::so3::hat(Eigen::Vector3d(J.col(i))) * R;
      EXPECT_LE((dR - expect).cwiseAbs().maxCoeff(), 1e3 * gmap::tol<double>::eps())
          << w.transpose();
    }
  }
}

// Autodiff through log∘exp = id: the derivative must be the identity (checks every log branch,
// the θ≈π one included).
TEST(So3AutoDiff, LogOfExpHasIdentityDerivative) {
  for (const Eigen::Vector3d& w : samples<double>()) {
    if (w.norm() > 3.14159265358979 - 1e-5) continue;  // derivative of log blows up at π
    const Eigen::Matrix<AD, 3, 3> R_ad = gmap::so3::exp(seed(w));
    const Eigen::Matrix<AD, 3, 1> w2 = gmap::so3::log(R_ad);
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(w2(r).value(), w(r), 1e2 * gmap::tol<double>::eps());
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR(w2(r).derivatives()(c), r == c ? 1.0 : 0.0, 1e-6) << w.transpose();
    }
  }
}

}  // namespace
