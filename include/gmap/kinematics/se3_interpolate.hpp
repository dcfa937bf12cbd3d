/// @file
/// Screw (geodesic) interpolation between two poses on SE(3).
#pragma once

#include <cmath>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/detail/finite.hpp"
#include "gmap/kinematics/se3.hpp"

namespace gmap {

/// Geodesic interpolation on SE(3) along the constant screw that takes T0 to T1:
/// T(t) = T0 · exp(t · log(T0⁻¹ · T1)), t ∈ [0, 1]; T(0) = T0, T(1) = T1. The relative twist
/// is expressed in T0's frame, so the result is independent of the world frame (left
/// invariance). When the relative rotation is exactly π the screw is not unique; so3::log
/// picks one of the two axes.
/// @param[in] T0  start pose
/// @param[in] T1  end pose
/// @param[in] t   interpolation parameter; values outside [0, 1] extrapolate along the screw
/// @throws gmap::invalid_argument if t is not finite
template <class Scalar>
SE3<Scalar> interpolate(const SE3<Scalar>& T0, const SE3<Scalar>& T1, Scalar t) {
  if (!detail::is_finite(t))
    detail::raise<invalid_argument>("interpolate", "t is not finite; pass t in [0, 1]");
  const typename SE3<Scalar>::Vec6 xi = (T0.inverse() * T1).log();
  return T0 * SE3<Scalar>::exp(t * xi);
}

/// Interpolation on SO(3) along the geodesic, R(t) = R0 · exp(t · log(R0ᵀ R1)) (slerp).
/// @param[in] R0  3 by 3 start rotation
/// @param[in] R1  3 by 3 end rotation
/// @param[in] t   interpolation parameter
template <class Scalar>
so3::Mat3<Scalar> interpolate(const so3::Mat3<Scalar>& R0, const so3::Mat3<Scalar>& R1, Scalar t) {
  const so3::Vec3<Scalar> w = so3::log(R0.transpose() * R1);
  return R0 * so3::exp(t * w);
}

}  // namespace gmap
