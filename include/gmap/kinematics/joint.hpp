/// @file
/// gmap::Joint: one articulated joint in GMAP's parametrization (paper, "Para-Net": type ρ,
/// axis direction o, axis position u, normalized state s, range L; eq. 18–19 use it).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/detail/finite.hpp"
#include "gmap/kinematics/se3.hpp"
#include "gmap/kinematics/so3.hpp"

namespace gmap {

/// Joint type ρ: revolute (hinge, rotates about the axis line) or prismatic (slides along o).
enum class JointType { revolute = 0, prismatic = 1 };

/// A revolute or prismatic joint of an articulated part, in some frame F (the cloud's frame for
/// GMAP's predictions).
///
/// Convention (shared by the planner, the data generator and the metrics):
/// - `axis` o is a unit vector in F; opening is positive motion about o (right-hand rule) for a
///   revolute joint and along +o for a prismatic one.
/// - `origin` u is a point on the axis line in F (meaningful for revolute; kept for prismatic
///   as a point on the part, unused by the motion).
/// - `range` L > 0: the full travel from closed to fully open, radians (revolute) or metres
///   (prismatic).
/// - `state` s ∈ [0, 1]: 0 closed, 1 fully open; the joint displacement from closed is s·L.
template <class Scalar>
struct Joint {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;

  JointType type = JointType::revolute;
  Vec3 axis = Vec3::UnitZ();   ///< o, unit
  Vec3 origin = Vec3::Zero();  ///< u, a point on the axis (revolute)
  Scalar range = Scalar(1);    ///< L: radians or metres from closed to fully open
  Scalar state = Scalar(0);    ///< s ∈ [0, 1]

  /// The rigid motion M of the part, in F, that takes it from state s_from to s_to:
  /// revolute: M·p = R(o, (s_to − s_from)·L)(p − u) + u (eq. 19, R from so3::exp);
  /// prismatic: M·p = p + (s_to − s_from)·L·o (eq. 18).
  /// @pre `axis` is unit (call validate() once on joints from outside; it normalizes).
  /// @param[in] s_from  start state (normally in [0, 1]; not checked here, see validate_state)
  /// @param[in] s_to    end state
  Iso3 motion(Scalar s_from, Scalar s_to) const { return motion_se3(s_from, s_to).isometry(); }

  /// motion() as a gmap::SE3.
  SE3<Scalar> motion_se3(Scalar s_from, Scalar s_to) const {
    const Scalar delta = displacement(s_from, s_to);
    if (type == JointType::prismatic) return SE3<Scalar>::Translation(delta * axis);
    const Eigen::Matrix<Scalar, 3, 3> R = so3::exp(Vec3(delta * axis));
    return SE3<Scalar>(R, origin - R * origin);
  }

  /// The joint displacement l = (s_to − s_from)·L: radians (revolute) or metres (prismatic).
  Scalar displacement(Scalar s_from, Scalar s_to) const { return (s_to - s_from) * range; }

  /// Checks the joint and normalizes its axis in place (a non-unit, non-zero axis is accepted
  /// and scaled to unit length; the motion then uses the unit direction).
  /// @param[in] caller  function name used in the error message
  /// @throws gmap::invalid_argument if the axis is zero, NaN or infinite, the origin is not
  ///   finite, the range is not positive and finite, or the state is outside [0, 1].
  void validate(const char* caller = "Joint::validate") {
    using std::sqrt;
    if (!detail::all_finite(axis))
      detail::raise<invalid_argument>(caller, "joint axis has a NaN or infinite component; ",
                                      "pass a finite unit direction o");
    const Scalar n = sqrt(axis.squaredNorm());
    if (!(n > Scalar(tol<Scalar>::eps_12())))
      detail::raise<invalid_argument>(caller, "joint axis is zero (|o| = ", n,
                                      "); pass a non-zero direction o");
    axis /= n;
    if (!detail::all_finite(origin))
      detail::raise<invalid_argument>(caller, "joint origin u is not finite; ",
                                      "pass a finite point on the axis");
    if (!(range > Scalar(0)) || !detail::is_finite(range))
      detail::raise<invalid_argument>(caller, "joint range L = ", range,
                                      " is not positive and finite; pass L > 0 ",
                                      "(radians for revolute, metres for prismatic)");
    validate_state(state, caller, "joint state s");
  }

  /// Throws unless s ∈ [0, 1].
  /// @param[in] s       a normalized state
  /// @param[in] caller  function name used in the error message
  /// @param[in] what    the name of the value in the message ("s", "s_target", ...)
  /// @throws gmap::invalid_argument if s is NaN or outside [0, 1]
  static void validate_state(Scalar s, const char* caller, const char* what = "s") {
    if (!(s >= Scalar(0) && s <= Scalar(1)))
      detail::raise<invalid_argument>(caller, what, " = ", s,
                                      " is outside [0, 1]; states are normalized: 0 closed, ",
                                      "1 fully open");
  }

  /// The same joint with another scalar type.
  template <class NewScalar>
  Joint<NewScalar> cast() const {
    Joint<NewScalar> j;
    j.type = type;
    j.axis = axis.template cast<NewScalar>();
    j.origin = origin.template cast<NewScalar>();
    j.range = NewScalar(range);
    j.state = NewScalar(state);
    return j;
  }
};

using Jointf = Joint<float>;
using Jointd = Joint<double>;

}  // namespace gmap
