/// @file
/// SO(3): hat/vee, the exponential (Rodrigues' formula) and logarithm, and the left Jacobian.
///
/// All functions are templated on `Scalar` and call the math through ADL (`using std::sin;
/// sin(x)`), so float, double and Eigen's AutoDiffScalar all work (STYLE R3). Conventions:
/// a rotation vector ω = θ·a (unit axis a, angle θ = |ω|), right-hand rule; R acts on column
/// vectors, p' = R·p.
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "gmap/core/tolerance.hpp"

namespace gmap::so3 {

/// 3-vector in the precision of `Scalar`.
template <class Scalar>
using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
/// 3×3 matrix in the precision of `Scalar`.
template <class Scalar>
using Mat3 = Eigen::Matrix<Scalar, 3, 3>;

/// The skew-symmetric matrix [ω]× with [ω]×·v = ω × v.
/// @param[in] w  3-vector ω
/// @return 3 by 3 skew-symmetric matrix
template <class Derived>
Mat3<typename Derived::Scalar> hat(const Eigen::MatrixBase<Derived>& w) {
  using Scalar = typename Derived::Scalar;
  Mat3<Scalar> W;
  W << Scalar(0), -w(2), w(1),  //
      w(2), Scalar(0), -w(0),   //
      -w(1), w(0), Scalar(0);
  return W;
}

/// The inverse of hat: the 3-vector ω of a skew-symmetric matrix. Only the antisymmetric part
/// of W is read: vee(W) = ½·(W₂₁−W₁₂, W₀₂−W₂₀, W₁₀−W₀₁), so vee(hat(ω)) = ω exactly.
/// @param[in] W  3 by 3 matrix (skew-symmetric for a true inverse of hat)
template <class Derived>
Vec3<typename Derived::Scalar> vee(const Eigen::MatrixBase<Derived>& W) {
  using Scalar = typename Derived::Scalar;
  return Vec3<Scalar>(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1)) * Scalar(0.5);
}

/// SO(3) exponential, Rodrigues' formula (Murray–Li–Sastry 1994, eq. 2.14):
/// R = I + A·[ω]× + B·[ω]×², A = sin θ / θ, B = (1 − cos θ)/θ².
///
/// Below θ² < tol<Scalar>::eps_12() the coefficients come from their Taylor series
/// A = 1 − θ²/6, B = ½ − θ²/24 (truncation error θ⁴/120 < ε): sin θ/θ would otherwise divide
/// by a tiny θ, and the series keeps autodiff derivatives finite at ω = 0 (no √ of zero).
/// @param[in] w  rotation vector ω (3-vector), any norm
/// @return proper rotation matrix (RᵀR = I, det R = 1 up to rounding)
template <class Derived>
Mat3<typename Derived::Scalar> exp(const Eigen::MatrixBase<Derived>& w) {
  using Scalar = typename Derived::Scalar;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Scalar theta_sq = w.squaredNorm();
  Scalar A, B;
  if (theta_sq < Scalar(tol<Scalar>::eps_12())) {
    A = Scalar(1) - theta_sq / Scalar(6);
    B = Scalar(0.5) - theta_sq / Scalar(24);
  } else {
    const Scalar theta = sqrt(theta_sq);
    A = sin(theta) / theta;
    // B multiplies [ω]×² (size θ²), so the cancellation in 1 − cos θ costs only ~ε absolute.
    B = (Scalar(1) - cos(theta)) / theta_sq;
  }
  // [ω]×² = ωωᵀ − θ²I, so R = (1 − Bθ²)·I + A·[ω]× + B·ωωᵀ: no 3×3 product needed.
  const Scalar d = Scalar(1) - B * theta_sq;
  const Scalar x = w(0), y = w(1), z = w(2);
  const Scalar Ax = A * x, Ay = A * y, Az = A * z;
  const Scalar Bxy = B * x * y, Bxz = B * x * z, Byz = B * y * z;
  Mat3<Scalar> R;
  R << d + B * x * x, Bxy - Az, Bxz + Ay,  //
      Bxy + Az, d + B * y * y, Byz - Ax,   //
      Bxz - Ay, Byz + Ax, d + B * z * z;
  return R;
}

/// SO(3) logarithm: the rotation vector ω with exp(ω) = R and θ = |ω| ∈ [0, π].
///
/// θ = atan2(|v|, (tr R − 1)/2) with v = vee(R) = ½·vee(R − Rᵀ) = sin θ·a. Three branches:
/// - θ² < tol<Scalar>::eps_12(): ω = (1 + θ²/6)·v (series of θ / sin θ);
/// - cos θ > −½ (θ < 2π/3): ω = θ / sin θ · v;
/// - otherwise (θ near π, where sin θ → 0 makes v meaningless): the axis comes from the
///   symmetric part, a·aᵀ = (½(R + Rᵀ) − cos θ·I)/(1 − cos θ), read from the column with the
///   largest diagonal entry, its sign from v (either sign is exact at θ = π).
/// @param[in] R  3 by 3 rotation matrix (orthonormal, det 1); not re-orthonormalized
/// @return rotation vector ω, |ω| ≤ π
template <class Derived>
Vec3<typename Derived::Scalar> log(const Eigen::MatrixBase<Derived>& R) {
  using Scalar = typename Derived::Scalar;
  using std::atan2;
  using std::sqrt;
  const Vec3<Scalar> v = vee(R);  // sin θ · a
  Scalar c = (R(0, 0) + R(1, 1) + R(2, 2) - Scalar(1)) * Scalar(0.5);
  // Rounding can push the trace slightly outside [−1, 3].
  if (c > Scalar(1)) c = Scalar(1);
  if (c < Scalar(-1)) c = Scalar(-1);
  const Scalar s_sq = v.squaredNorm();
  if (c > Scalar(-0.5)) {
    // sin θ ≥ 0 here and θ < 2π/3, so θ ≈ sin θ when small.
    if (s_sq < Scalar(tol<Scalar>::eps_12())) {
      return (Scalar(1) + s_sq / Scalar(6)) * v;
    }
    const Scalar s = sqrt(s_sq);
    const Scalar theta = atan2(s, c);
    return (theta / s) * v;
  }
  // θ ∈ [2π/3, π]: 1 − cos θ ≥ 3/2, so the symmetric part gives a well-conditioned axis.
  const Scalar s = sqrt(s_sq);
  const Scalar theta = atan2(s, c);
  const Mat3<Scalar> S =
      ((R + R.transpose()) * Scalar(0.5) - c * Mat3<Scalar>::Identity()) / (Scalar(1) - c);
  int k = 0;
  if (S(1, 1) > S(k, k)) k = 1;
  if (S(2, 2) > S(k, k)) k = 2;
  Vec3<Scalar> a = S.col(k) / sqrt(S(k, k));
  a.normalize();
  if (a.dot(v) < Scalar(0)) a = -a;
  return theta * a;
}

/// Left Jacobian of SO(3), J_l(ω) = I + B·[ω]× + C·[ω]×², B = (1 − cos θ)/θ²,
/// C = (θ − sin θ)/θ³ (Barfoot, "State Estimation for Robotics", eq. 7.77a).
/// It maps a tangent perturbation to the left: exp(ω + δ) ≈ exp(J_l(ω)·δ)·exp(ω), and it is
/// the V matrix of the SE(3) exponential (t = J_l(ω)·v). Series below θ² < eps_12():
/// B = ½ − θ²/24, C = 1/6 − θ²/120.
/// @param[in] w  rotation vector ω
/// @return 3 by 3 matrix J_l(ω)
template <class Derived>
Mat3<typename Derived::Scalar> left_jacobian(const Eigen::MatrixBase<Derived>& w) {
  using Scalar = typename Derived::Scalar;
  using std::sin;
  using std::sqrt;
  const Scalar theta_sq = w.squaredNorm();
  Scalar B, C;
  if (theta_sq < Scalar(tol<Scalar>::eps_12())) {
    B = Scalar(0.5) - theta_sq / Scalar(24);
    C = Scalar(1) / Scalar(6) - theta_sq / Scalar(120);
  } else {
    const Scalar theta = sqrt(theta_sq);
    // 1 − cos θ = 2 sin²(θ/2) without the cancellation: B multiplies [ω]× (size θ) here, so
    // the naive form would leave an absolute error ε/θ.
    const Scalar sh = sin(theta * Scalar(0.5));
    B = Scalar(2) * sh * sh / theta_sq;
    C = (theta - sin(theta)) / (theta_sq * theta);
  }
  // [ω]×² = ωωᵀ − θ²I: J_l = (1 − Cθ²)·I + B·[ω]× + C·ωωᵀ.
  Mat3<Scalar> J = (C * w) * w.transpose();
  J += B * hat(w);
  J.diagonal().array() += Scalar(1) - C * theta_sq;
  return J;
}

/// Inverse of the left Jacobian, J_l⁻¹(ω) = I − ½[ω]× + D·[ω]×² with
/// D = (1 − (θ/2)·cot(θ/2))/θ² (Barfoot eq. 7.77b, rewritten with cot(θ/2) = (1+cos θ)/sin θ
/// so it stays finite up to θ = π). Series below θ² < eps_12(): D = 1/12 + θ²/720.
/// @pre |ω| < 2π (J_l is singular at θ = 2π)
/// @param[in] w  rotation vector ω
template <class Derived>
Mat3<typename Derived::Scalar> left_jacobian_inverse(const Eigen::MatrixBase<Derived>& w) {
  using Scalar = typename Derived::Scalar;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Scalar theta_sq = w.squaredNorm();
  Scalar D;
  if (theta_sq < Scalar(tol<Scalar>::eps_12())) {
    D = Scalar(1) / Scalar(12) + theta_sq / Scalar(720);
  } else {
    const Scalar half = sqrt(theta_sq) * Scalar(0.5);
    D = (Scalar(1) - half * cos(half) / sin(half)) / theta_sq;
  }
  const Mat3<Scalar> W = hat(w);
  return Mat3<Scalar>::Identity() - Scalar(0.5) * W + D * (W * W);
}

}  // namespace gmap::so3
