/// @file
/// gmap::SE3: a rigid transform (R, t) with exp/log, composition, inverse and Eigen interop.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "gmap/kinematics/so3.hpp"

namespace gmap {

/// A rigid-body transform T = (R, t) acting as T·p = R·p + t.
///
/// Frames follow STYLE R2: `SE3d T_world_link = T_world_base * T_base_link`. Tangent vectors
/// (twists) are ξ = (v, ω) ∈ ℝ⁶, translation part first (Sophus' order), and
/// exp(ξ) = (exp_SO3(ω), J_l(ω)·v) (Barfoot eq. 7.83), so the rotation by θ about the line
/// through u with unit direction a (p ↦ R(p − u) + u) is ξ = (u × ω, ω) with ω = θ·a.
///
/// Invariant: `rotation()` is a proper rotation (kept by every member; the constructors from a
/// matrix do not re-orthonormalize, the caller vouches for it).
/// @tparam Scalar float, double or an autodiff scalar
template <class Scalar>
class SE3 {
 public:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Vec6 = Eigen::Matrix<Scalar, 6, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
  using Mat4 = Eigen::Matrix<Scalar, 4, 4>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;

  /// The identity transform.
  SE3() : R_(Mat3::Identity()), t_(Vec3::Zero()) {}
  /// From a rotation matrix and a translation.
  /// @param[in] R  3 by 3 rotation matrix
  /// @param[in] t  translation 3-vector
  SE3(const Mat3& R, const Vec3& t) : R_(R), t_(t) {}
  /// From an Eigen isometry (its linear part must be a rotation).
  explicit SE3(const Iso3& T) : R_(T.linear()), t_(T.translation()) {}

  /// The identity transform.
  static SE3 Identity() { return SE3(); }
  /// A pure translation.
  static SE3 Translation(const Vec3& t) { return SE3(Mat3::Identity(), t); }
  /// A pure rotation exp(ω) about the origin.
  static SE3 Rotation(const Vec3& w) { return SE3(so3::exp(w), Vec3::Zero()); }

  /// SE(3) exponential: R = exp(ω), t = J_l(ω)·v, with so3::exp and so3::left_jacobian (both
  /// switch to their Taylor series below θ² < tol<Scalar>::eps_12()).
  /// @param[in] xi  twist (v, ω), 6-vector
  template <class Derived>
  static SE3 exp(const Eigen::MatrixBase<Derived>& xi) {
    const Vec3 v = xi.template head<3>();
    const Vec3 w = xi.template tail<3>();
    return SE3(so3::exp(w), so3::left_jacobian(w) * v);
  }

  /// SE(3) logarithm: ξ = (J_l⁻¹(ω)·t, ω) with ω = so3::log(R), |ω| ≤ π (so3::log handles θ≈π,
  /// so3::left_jacobian_inverse stays finite up to θ = π).
  /// @return twist (v, ω)
  Vec6 log() const {
    const Vec3 w = so3::log(R_);
    Vec6 xi;
    xi.template head<3>() = so3::left_jacobian_inverse(w) * t_;
    xi.template tail<3>() = w;
    return xi;
  }

  /// The inverse transform (Rᵀ, −Rᵀt).
  SE3 inverse() const {
    const Mat3 Rt = R_.transpose();
    return SE3(Rt, -(Rt * t_));
  }

  /// Composition: (this·other)·p = this·(other·p).
  SE3 operator*(const SE3& other) const { return SE3(R_ * other.R_, R_ * other.t_ + t_); }
  /// In-place composition on the right.
  SE3& operator*=(const SE3& other) { return *this = *this * other; }
  /// Applies the transform to a point: R·p + t.
  /// @param[in] p  3-vector
  template <class Derived>
  Vec3 operator*(const Eigen::MatrixBase<Derived>& p) const {
    return R_ * p + t_;
  }

  /// Rotation part R.
  const Mat3& rotation() const { return R_; }
  /// Mutable rotation part (the caller keeps it a rotation).
  Mat3& rotation() { return R_; }
  /// Translation part t.
  const Vec3& translation() const { return t_; }
  /// Mutable translation part.
  Vec3& translation() { return t_; }

  /// The homogeneous 4 by 4 matrix [R t; 0 1].
  Mat4 matrix() const {
    Mat4 M = Mat4::Identity();
    M.template topLeftCorner<3, 3>() = R_;
    M.template topRightCorner<3, 1>() = t_;
    return M;
  }
  /// As an Eigen isometry.
  Iso3 isometry() const {
    Iso3 T = Iso3::Identity();
    T.linear() = R_;
    T.translation() = t_;
    return T;
  }
  /// Implicit conversion to an Eigen isometry, so SE3 can be passed where Iso3 is expected.
  operator Iso3() const { return isometry(); }

  /// The same transform in another scalar type.
  template <class NewScalar>
  SE3<NewScalar> cast() const {
    return SE3<NewScalar>(R_.template cast<NewScalar>(), t_.template cast<NewScalar>());
  }

 private:
  Mat3 R_;
  Vec3 t_;
};

using SE3f = SE3<float>;
using SE3d = SE3<double>;

}  // namespace gmap
