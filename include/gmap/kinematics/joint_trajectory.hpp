/// @file
/// The paper's trajectory generators (section "Trajectory Planning"): eq. 18 (prismatic) and
/// eq. 19 (revolute, Rodrigues), as point and as pose trajectories.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/kinematics/detail/finite.hpp"
#include "gmap/kinematics/se3.hpp"
#include "gmap/kinematics/so3.hpp"

namespace gmap {

namespace detail {

template <class Scalar>
void check_steps(Eigen::Index steps, const char* caller) {
  if (steps < 2)
    raise<invalid_argument>(caller, "steps = ", steps,
                            " < 2; pass steps >= 2 (both endpoints t = 0 and t = 1 are included)");
}

/// Validates and normalizes a joint direction (see Joint::validate for the convention).
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> unit_axis(const Eigen::MatrixBase<Derived>& o,
                                                        const char* caller) {
  using Scalar = typename Derived::Scalar;
  using std::sqrt;
  if (o.size() != 3) raise<invalid_argument>(caller, "axis o has ", o.size(), " entries; pass 3");
  const Eigen::Matrix<Scalar, 3, 1> v = o;
  if (!all_finite(v))
    raise<invalid_argument>(caller, "axis o has a NaN or infinite component; pass a finite ",
                            "direction");
  const Scalar n = sqrt(v.squaredNorm());
  if (!(n > Scalar(tol<Scalar>::eps_12())))
    raise<invalid_argument>(caller, "axis o is zero; pass a non-zero direction");
  return v / n;
}

template <class Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> finite_point(const Eigen::MatrixBase<Derived>& p,
                                                           const char* caller, const char* what) {
  if (p.size() != 3) raise<invalid_argument>(caller, what, " has ", p.size(), " entries; pass 3");
  const Eigen::Matrix<typename Derived::Scalar, 3, 1> v = p;
  if (!all_finite(v)) raise<invalid_argument>(caller, what, " is not finite; pass finite values");
  return v;
}

}  // namespace detail

/// Prismatic trajectory, paper eq. 18: p(t) = p + t·l·o for t = i/(steps − 1), i = 0..steps−1.
/// A non-unit axis is normalized first (documented convention; a zero axis throws).
/// @param[in]  p      contact point, 3-vector
/// @param[in]  o      joint axis direction, 3-vector (normalized internally)
/// @param[in]  l      signed travel in metres, l = (s' − s)·L
/// @param[in]  steps  number of waypoints, ≥ 2, endpoints included
/// @param[out] P      steps by 3 waypoints (resized; no allocation when already steps by 3)
/// @throws gmap::invalid_argument for steps < 2, a zero/NaN axis, non-finite p or l
template <class DerivedP, class DerivedO, class DerivedOut>
void prismatic_trajectory(const Eigen::MatrixBase<DerivedP>& p,
                          const Eigen::MatrixBase<DerivedO>& o, typename DerivedP::Scalar l,
                          Eigen::Index steps, Eigen::PlainObjectBase<DerivedOut>& P) {
  using Scalar = typename DerivedP::Scalar;
  constexpr const char* fn = "prismatic_trajectory";
  detail::check_steps<Scalar>(steps, fn);
  const auto p0 = detail::finite_point(p, fn, "contact point p");
  const auto a = detail::unit_axis(o, fn);
  if (!detail::is_finite(l)) detail::raise<invalid_argument>(fn, "travel l is not finite");
  P.resize(steps, 3);
  for (Eigen::Index i = 0; i < steps; ++i) {
    const Scalar t = Scalar(i) / Scalar(steps - 1);
    P.row(i) = (p0 + (t * l) * a).transpose();
  }
}

/// Return-by-value wrapper of prismatic_trajectory(p, o, l, steps, P).
/// @return steps by 3 row-major waypoints
template <class DerivedP, class DerivedO>
RowMatrix<typename DerivedP::Scalar> prismatic_trajectory(const Eigen::MatrixBase<DerivedP>& p,
                                                          const Eigen::MatrixBase<DerivedO>& o,
                                                          typename DerivedP::Scalar l,
                                                          Eigen::Index steps) {
  RowMatrix<typename DerivedP::Scalar> P;
  prismatic_trajectory(p, o, l, steps, P);
  return P;
}

/// Revolute trajectory, paper eq. 19 (Rodrigues): p(t) = R(o, angle·t)(p − u) + u for
/// t = i/(steps − 1). R(o, θ) is so3::exp(θ·o); a non-unit axis is normalized first.
/// @param[in]  p      contact point, 3-vector
/// @param[in]  o      joint axis direction, 3-vector (normalized internally)
/// @param[in]  u      a point on the axis line, 3-vector
/// @param[in]  angle  signed rotation in radians, (s' − s)·L; positive = right-hand about o
/// @param[in]  steps  number of waypoints, ≥ 2, endpoints included
/// @param[out] P      steps by 3 waypoints
/// @throws gmap::invalid_argument for steps < 2, a zero/NaN axis, non-finite p, u or angle
template <class DerivedP, class DerivedO, class DerivedU, class DerivedOut>
void revolute_trajectory(const Eigen::MatrixBase<DerivedP>& p, const Eigen::MatrixBase<DerivedO>& o,
                         const Eigen::MatrixBase<DerivedU>& u, typename DerivedP::Scalar angle,
                         Eigen::Index steps, Eigen::PlainObjectBase<DerivedOut>& P) {
  using Scalar = typename DerivedP::Scalar;
  constexpr const char* fn = "revolute_trajectory";
  detail::check_steps<Scalar>(steps, fn);
  const auto p0 = detail::finite_point(p, fn, "contact point p");
  const auto u0 = detail::finite_point(u, fn, "axis point u");
  const auto a = detail::unit_axis(o, fn);
  if (!detail::is_finite(angle)) detail::raise<invalid_argument>(fn, "angle is not finite");
  const Eigen::Matrix<Scalar, 3, 1> r = p0 - u0;
  P.resize(steps, 3);
  for (Eigen::Index i = 0; i < steps; ++i) {
    const Scalar t = Scalar(i) / Scalar(steps - 1);
    const Eigen::Matrix<Scalar, 3, 3> R = so3::exp(Eigen::Matrix<Scalar, 3, 1>((angle * t) * a));
    P.row(i) = (R * r + u0).transpose();
  }
}

/// Return-by-value wrapper of revolute_trajectory(p, o, u, angle, steps, P).
/// @return steps by 3 row-major waypoints
template <class DerivedP, class DerivedO, class DerivedU>
RowMatrix<typename DerivedP::Scalar> revolute_trajectory(const Eigen::MatrixBase<DerivedP>& p,
                                                         const Eigen::MatrixBase<DerivedO>& o,
                                                         const Eigen::MatrixBase<DerivedU>& u,
                                                         typename DerivedP::Scalar angle,
                                                         Eigen::Index steps) {
  RowMatrix<typename DerivedP::Scalar> P;
  revolute_trajectory(p, o, u, angle, steps, P);
  return P;
}

/// Pose version of eq. 18: the gripper moves rigidly with the part,
/// T_ee(t) = M(t)·T_ee(0), M(t) = translation by t·l·o.
/// @param[in]  T_ee0  initial gripper pose (world frame)
/// @param[in]  o      joint axis direction (normalized internally)
/// @param[in]  l      signed travel in metres
/// @param[in]  steps  number of waypoints, ≥ 2
/// @param[out] poses  steps poses (cleared and refilled; reuses its capacity)
/// @throws gmap::invalid_argument as the point version
template <class Scalar, class DerivedO>
void prismatic_trajectory(const SE3<Scalar>& T_ee0, const Eigen::MatrixBase<DerivedO>& o, Scalar l,
                          Eigen::Index steps, std::vector<SE3<Scalar>>& poses) {
  constexpr const char* fn = "prismatic_trajectory";
  detail::check_steps<Scalar>(steps, fn);
  const auto a = detail::unit_axis(o, fn);
  if (!detail::is_finite(l)) detail::raise<invalid_argument>(fn, "travel l is not finite");
  poses.clear();
  for (Eigen::Index i = 0; i < steps; ++i) {
    const Scalar t = Scalar(i) / Scalar(steps - 1);
    poses.push_back(SE3<Scalar>::Translation((t * l) * a) * T_ee0);
  }
}

/// Pose version of eq. 19: T_ee(t) = M(t)·T_ee(0), M(t)·p = R(o, angle·t)(p − u) + u.
/// @param[in]  T_ee0  initial gripper pose (world frame)
/// @param[in]  o      joint axis direction (normalized internally)
/// @param[in]  u      a point on the axis line
/// @param[in]  angle  signed rotation in radians
/// @param[in]  steps  number of waypoints, ≥ 2
/// @param[out] poses  steps poses (cleared and refilled; reuses its capacity)
/// @throws gmap::invalid_argument as the point version
template <class Scalar, class DerivedO, class DerivedU>
void revolute_trajectory(const SE3<Scalar>& T_ee0, const Eigen::MatrixBase<DerivedO>& o,
                         const Eigen::MatrixBase<DerivedU>& u, Scalar angle, Eigen::Index steps,
                         std::vector<SE3<Scalar>>& poses) {
  constexpr const char* fn = "revolute_trajectory";
  detail::check_steps<Scalar>(steps, fn);
  const auto u0 = detail::finite_point(u, fn, "axis point u");
  const auto a = detail::unit_axis(o, fn);
  if (!detail::is_finite(angle)) detail::raise<invalid_argument>(fn, "angle is not finite");
  poses.clear();
  for (Eigen::Index i = 0; i < steps; ++i) {
    const Scalar t = Scalar(i) / Scalar(steps - 1);
    const Eigen::Matrix<Scalar, 3, 3> R = so3::exp(Eigen::Matrix<Scalar, 3, 1>((angle * t) * a));
    poses.push_back(SE3<Scalar>(R, u0 - R * u0) * T_ee0);
  }
}

/// Return-by-value wrapper of the pose prismatic_trajectory.
template <class Scalar, class DerivedO>
std::vector<SE3<Scalar>> prismatic_trajectory(const SE3<Scalar>& T_ee0,
                                              const Eigen::MatrixBase<DerivedO>& o, Scalar l,
                                              Eigen::Index steps) {
  std::vector<SE3<Scalar>> poses;
  prismatic_trajectory(T_ee0, o, l, steps, poses);
  return poses;
}

/// Return-by-value wrapper of the pose revolute_trajectory.
template <class Scalar, class DerivedO, class DerivedU>
std::vector<SE3<Scalar>> revolute_trajectory(const SE3<Scalar>& T_ee0,
                                             const Eigen::MatrixBase<DerivedO>& o,
                                             const Eigen::MatrixBase<DerivedU>& u, Scalar angle,
                                             Eigen::Index steps) {
  std::vector<SE3<Scalar>> poses;
  revolute_trajectory(T_ee0, o, u, angle, steps, poses);
  return poses;
}

}  // namespace gmap
