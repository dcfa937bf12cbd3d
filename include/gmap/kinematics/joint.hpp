/// @file
/// gmap::Joint: one articulated joint in GMAP's parametrization (paper, "Para-Net": type ρ,
/// axis direction o, axis position u, normalized state s, range L; eq. 18–19 use it).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "gmap/core/error.hpp"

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
  Vec3 axis = Vec3::UnitZ();    ///< o, unit
  Vec3 origin = Vec3::Zero();   ///< u, a point on the axis (revolute)
  Scalar range = Scalar(1);     ///< L: radians or metres from closed to fully open
  Scalar state = Scalar(0);     ///< s ∈ [0, 1]

  /// The rigid motion M of the part, in F, that takes it from state s_from to s_to:
  /// revolute: M·p = R(o, (s_to − s_from)·L)(p − u) + u (eq. 19); prismatic: M·p = p + (s_to −
  /// s_from)·L·o (eq. 18).
  Iso3 motion(Scalar s_from, Scalar s_to) const {
    const Scalar delta = (s_to - s_from) * range;
    Iso3 M = Iso3::Identity();
    if (type == JointType::prismatic) {
      M.translation() = delta * axis;
    } else {
      const Eigen::Matrix<Scalar, 3, 3> R = Eigen::AngleAxis<Scalar>(delta, axis).toRotationMatrix();
      M.linear() = R;
      M.translation() = origin - R * origin;
    }
    return M;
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
