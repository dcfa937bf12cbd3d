/// @file
/// gmap::plan_articulation: the full gripper plan (approach, articulate, retreat) for one joint
/// command, with time stamps (paper section "Trajectory Planning", eq. 18–19).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/detail/finite.hpp"
#include "gmap/kinematics/joint.hpp"
#include "gmap/kinematics/se3.hpp"
#include "gmap/kinematics/time_scaling.hpp"

namespace gmap {

/// Phase label of a plan waypoint.
enum class PlanPhase {
  approach = 0,    ///< pre-contact: the gripper moves along its +z axis onto the contact
  articulate = 1,  ///< the gripper moves rigidly with the part (eq. 18 or 19)
  retreat = 2      ///< post-release: the gripper backs off along its −z axis
};

/// One plan waypoint: a gripper pose, its time stamp and its phase.
template <class Scalar>
struct Waypoint {
  SE3<Scalar> T_world_ee;   ///< gripper pose in the joint's frame F
  Scalar time = Scalar(0);  ///< seconds from the start of the plan
  PlanPhase phase = PlanPhase::approach;
  Scalar state = Scalar(0);  ///< joint state s at this waypoint
};

/// Options of plan_articulation. Distances in metres, angles in radians, times in seconds.
///
/// Gripper frame convention: the gripper's approach axis is its local +z (the direction from the
/// palm towards the fingertips, as for the Franka hand); T_contact places the gripper frame's
/// origin at the grasp point on the part.
template <class Scalar>
struct PlanOptions {
  Scalar approach_distance = Scalar(0.10);  ///< stand-off of the pre-contact pose along −z, ≥ 0
  Scalar retreat_distance = Scalar(0.10);   ///< back-off after the motion along −z, ≥ 0
  Scalar max_angle_step = Scalar(0.05);     ///< largest joint rotation between waypoints, > 0
  Scalar max_distance_step = Scalar(0.01);  ///< largest gripper translation between waypoints, > 0
  Scalar max_linear_speed = Scalar(0.2);    ///< gripper speed limit, > 0
  Scalar max_linear_acceleration = Scalar(0.5);   ///< gripper acceleration limit, > 0
  Scalar max_angular_speed = Scalar(0.5);         ///< joint angular speed limit, > 0
  Scalar max_angular_acceleration = Scalar(1.0);  ///< joint angular acceleration limit, > 0
};

/// The gripper plan: waypoints in time order. The approach phase ends at T_contact (included);
/// the articulate phase starts with the first pose after it and ends at the final articulated
/// pose; the retreat phase follows. Each phase is time-scaled with its own rest-to-rest
/// trapezoidal profile, so the gripper stops at the phase boundaries (grasp and release).
template <class Scalar>
struct Plan {
  std::vector<Waypoint<Scalar>> waypoints;  ///< time-ordered
  JointType type = JointType::revolute;     ///< joint type ρ of the plan
  Scalar displacement = Scalar(0);          ///< l = (s' − s)·L, radians or metres
  Scalar s_start = Scalar(0);               ///< joint state s before the motion
  Scalar s_target = Scalar(0);              ///< joint state s' after the motion

  /// Number of waypoints with the given phase label.
  std::size_t count(PlanPhase phase) const {
    return std::size_t(std::count_if(waypoints.begin(), waypoints.end(),
                                     [&](const Waypoint<Scalar>& w) { return w.phase == phase; }));
  }
  /// Time stamp of the last waypoint (0 for an empty plan).
  Scalar duration() const { return waypoints.empty() ? Scalar(0) : waypoints.back().time; }
};

namespace detail {

template <class Scalar>
void check_positive(Scalar x, const char* fn, const char* what) {
  if (!(x > Scalar(0)) || !is_finite(x))
    raise<invalid_argument>(fn, "options.", what, " = ", x, " must be positive and finite");
}

template <class Scalar>
void check_nonnegative(Scalar x, const char* fn, const char* what) {
  if (!(x >= Scalar(0)) || !is_finite(x))
    raise<invalid_argument>(fn, "options.", what, " = ", x, " must be >= 0 and finite");
}

template <class Scalar>
void check_pose(const SE3<Scalar>& T, const char* fn, const char* what) {
  using std::abs;
  const auto& R = T.rotation();
  bool finite = all_finite(T.translation());
  for (int i = 0; i < 9; ++i) finite = finite && is_finite(R(i));
  if (!finite) raise<invalid_argument>(fn, what, " is not finite; pass a finite pose");
  // A loose threshold: poses composed from a few float products drift by a few eps.
  const Scalar err =
      (R.transpose() * R - Eigen::Matrix<Scalar, 3, 3>::Identity()).cwiseAbs().maxCoeff();
  if (err > Scalar(10 * tol<Scalar>::eps_12()) || R.determinant() < Scalar(0))
    raise<invalid_argument>(fn, what, " has a rotation that is not orthonormal (|RᵀR − I| = ", err,
                            "); re-orthonormalize it");
}

/// Appends waypoints along the straight line T0·Translation(t·d·ẑ), t from k0/n to 1.
template <class Scalar>
void append_line(std::vector<Waypoint<Scalar>>& out, const SE3<Scalar>& T0, Scalar signed_distance,
                 Scalar max_step, const TrapezoidalProfile<Scalar>& profile, Scalar t0,
                 PlanPhase phase, Scalar state, bool include_first) {
  using std::abs;
  using std::ceil;
  const Scalar d = abs(signed_distance);
  const long n = std::max(1L, long(ceil(d / max_step)));
  for (long k = include_first ? 0 : 1; k <= n; ++k) {
    const Scalar f = Scalar(k) / Scalar(n);
    Waypoint<Scalar> w;
    w.T_world_ee = T0 * SE3<Scalar>::Translation(
                            Eigen::Matrix<Scalar, 3, 1>(Scalar(0), Scalar(0), f * signed_distance));
    w.time = t0 + profile.time_at(f * d);
    w.phase = phase;
    w.state = state;
    out.push_back(w);
    if (d <= Scalar(0)) break;
  }
}

}  // namespace detail

/// Plans the articulation of `joint` from its current state s = joint.state to s_target while
/// the gripper holds the part at T_contact.
///
/// 1. Approach: from T_contact·Trans(0, 0, −approach_distance) to T_contact along the gripper's
///    local +z, one waypoint per max_distance_step.
/// 2. Articulate: l = (s' − s)·L; T_ee(t) = M(t)·T_contact with M(t) = joint.motion(s,
///    s + t(s' − s)) (eq. 18 prismatic, eq. 19 revolute); the number of segments is the smallest
///    that keeps both the joint step ≤ max_angle_step (revolute) and the contact's travel
///    ≤ max_distance_step (arc r·|Δθ| for revolute, r = distance of the contact to the axis).
/// 3. Retreat: from the final pose back along its local −z by retreat_distance.
///
/// Times: each phase is a rest-to-rest trapezoidal profile in its own path parameter (distance
/// for approach/retreat/prismatic, angle for revolute, whose angular limits are lowered to
/// max_linear_speed/r and max_linear_acceleration/r when the contact would otherwise move
/// faster than the linear limits).
/// @param[in]  joint     the joint (validated here; a non-unit axis is normalized)
/// @param[in]  s_target  target state s' ∈ [0, 1]
/// @param[in]  T_contact gripper pose at the grasp, in the joint's frame (the origin is the
///                       contact point)
/// @param[in]  options   step sizes, stand-offs and limits (PlanOptions)
/// @param[out] plan      the plan; its waypoint vector is cleared and refilled (no allocation
///                       once its capacity suffices)
/// @throws gmap::invalid_argument for an invalid joint (zero/NaN axis, L ≤ 0, s ∉ [0, 1]),
///   s_target ∉ [0, 1], a non-finite or non-orthonormal T_contact, or non-positive options.
template <class Scalar>
void plan_articulation(const Joint<Scalar>& joint, Scalar s_target, const SE3<Scalar>& T_contact,
                       const PlanOptions<Scalar>& options, Plan<Scalar>& plan) {
  using std::abs;
  using std::ceil;
  using std::max;
  using std::min;
  constexpr const char* fn = "plan_articulation";
  Joint<Scalar> j = joint;
  j.validate(fn);
  Joint<Scalar>::validate_state(s_target, fn, "s_target");
  detail::check_pose(T_contact, fn, "T_contact");
  detail::check_nonnegative(options.approach_distance, fn, "approach_distance");
  detail::check_nonnegative(options.retreat_distance, fn, "retreat_distance");
  detail::check_positive(options.max_angle_step, fn, "max_angle_step");
  detail::check_positive(options.max_distance_step, fn, "max_distance_step");
  detail::check_positive(options.max_linear_speed, fn, "max_linear_speed");
  detail::check_positive(options.max_linear_acceleration, fn, "max_linear_acceleration");
  detail::check_positive(options.max_angular_speed, fn, "max_angular_speed");
  detail::check_positive(options.max_angular_acceleration, fn, "max_angular_acceleration");

  plan.type = j.type;
  plan.s_start = j.state;
  plan.s_target = s_target;
  plan.displacement = j.displacement(j.state, s_target);
  plan.waypoints.clear();
  auto& out = plan.waypoints;

  // 1. Approach along +z of the gripper: start at −approach_distance on its z axis.
  const Scalar d_app = options.approach_distance;
  const SE3<Scalar> T_pre =
      T_contact * SE3<Scalar>::Translation(Eigen::Matrix<Scalar, 3, 1>(0, 0, -d_app));
  const TrapezoidalProfile<Scalar> prof_app(d_app, options.max_linear_speed,
                                            options.max_linear_acceleration);
  detail::append_line(out, T_pre, d_app, options.max_distance_step, prof_app, Scalar(0),
                      PlanPhase::approach, j.state, true);
  Scalar t_end = out.back().time;

  // 2. Articulate.
  const Scalar l = plan.displacement;
  const Scalar mag = abs(l);
  SE3<Scalar> T_final = T_contact;
  if (mag > Scalar(0)) {
    long n;
    TrapezoidalProfile<Scalar> prof;
    if (j.type == JointType::revolute) {
      const Eigen::Matrix<Scalar, 3, 1> r_vec = T_contact.translation() - j.origin;
      const Scalar r = (r_vec - r_vec.dot(j.axis) * j.axis).norm();  // distance to the axis
      n = long(ceil(mag / options.max_angle_step));
      n = max(n, long(ceil(mag * r / options.max_distance_step)));
      Scalar w_max = options.max_angular_speed, a_max = options.max_angular_acceleration;
      if (r > Scalar(0)) {
        w_max = min(w_max, options.max_linear_speed / r);
        a_max = min(a_max, options.max_linear_acceleration / r);
      }
      prof = TrapezoidalProfile<Scalar>(mag, w_max, a_max);
    } else {
      n = long(ceil(mag / options.max_distance_step));
      prof = TrapezoidalProfile<Scalar>(mag, options.max_linear_speed,
                                        options.max_linear_acceleration);
    }
    n = max(n, 1L);
    for (long k = 1; k <= n; ++k) {
      const Scalar f = Scalar(k) / Scalar(n);
      const Scalar s_k = j.state + f * (s_target - j.state);
      Waypoint<Scalar> w;
      w.T_world_ee = j.motion_se3(j.state, s_k) * T_contact;
      w.time = t_end + prof.time_at(f * mag);
      w.phase = PlanPhase::articulate;
      w.state = s_k;
      out.push_back(w);
    }
    T_final = out.back().T_world_ee;
    t_end = out.back().time;
  }

  // 3. Retreat along −z of the final gripper pose.
  const Scalar d_ret = options.retreat_distance;
  if (d_ret > Scalar(0)) {
    const TrapezoidalProfile<Scalar> prof_ret(d_ret, options.max_linear_speed,
                                              options.max_linear_acceleration);
    detail::append_line(out, T_final, -d_ret, options.max_distance_step, prof_ret, t_end,
                        PlanPhase::retreat, s_target, false);
  }
}

/// Return-by-value wrapper of plan_articulation(joint, s_target, T_contact, options, plan).
template <class Scalar>
Plan<Scalar> plan_articulation(const Joint<Scalar>& joint, Scalar s_target,
                               const SE3<Scalar>& T_contact,
                               const PlanOptions<Scalar>& options = PlanOptions<Scalar>()) {
  Plan<Scalar> plan;
  plan_articulation(joint, s_target, T_contact, options, plan);
  return plan;
}

/// plan_articulation with the contact pose as an Eigen isometry.
template <class Scalar>
Plan<Scalar> plan_articulation(const Joint<Scalar>& joint, Scalar s_target,
                               const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_contact,
                               const PlanOptions<Scalar>& options = PlanOptions<Scalar>()) {
  return plan_articulation(joint, s_target, SE3<Scalar>(T_contact), options);
}

}  // namespace gmap
