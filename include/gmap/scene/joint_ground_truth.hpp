/// @file
/// gmap::scene::joint_ground_truth: for each movable joint of an ArticulatedObject at state q,
/// the GMAP joint parameters (type ρ, unit axis o, axis point u, normalized state s, range L;
/// paper "Para-Net", eq. 18–19) in any frame, as a gmap::Joint the planner consumes directly;
/// plus the conversions between a URDF joint position q and GMAP's normalized state s.
///
/// Convention (which end of a URDF range is closed):
/// - revolute / prismatic: the closed position c is chosen by ArticulatedJoint::closed_end; by
///   default (`nearest_zero`) it is the limit nearest 0, because PartNet-Mobility models every
///   part closed at q = 0 (ties go to `lower`). The open end is the other limit, L = upper −
///   lower, and σ = +1 if c = lower, −1 if c = upper. Then s = σ·(q − c)/L ∈ [0, 1] and the
///   GMAP axis is o = σ·axis, so opening (s increasing) is positive motion about / along o as
///   gmap::Joint requires.
/// - continuous: c = 0, σ = +1, L = 2π, s = (q mod 2π)/2π ∈ [0, 1); q from s is s·2π.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/kinematics/joint.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/forward_kinematics.hpp"

namespace gmap::detail {
/// Throws unless J is movable with a non-empty range (continuous joints have no range).
template <class Scalar>
void require_movable(const scene::ArticulatedJoint<Scalar>& J, const char* fn) {
  using scene::ArticulationType;
  if (!scene::is_movable(J.type))
    gmap::detail::raise<invalid_argument>(fn, "joint '", J.name,
                                          "' is fixed and has no GMAP state; pass a revolute, "
                                          "prismatic or continuous joint");
  if (J.type != ArticulationType::continuous && !(J.upper > J.lower))
    gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' has an empty range [", J.lower,
                                          ", ", J.upper,
                                          "]; it cannot open (make it fixed or widen the limits)");
}
}  // namespace gmap::detail

namespace gmap::scene {

/// The joint position c at which the part is closed (s = 0); see the file comment.
/// @throws gmap::invalid_argument for a fixed joint or an empty range.
template <class Scalar>
Scalar closed_position(const ArticulatedJoint<Scalar>& J) {
  using std::abs;
  gmap::detail::require_movable(J, "scene::closed_position");
  if (J.type == ArticulationType::continuous) return Scalar(0);
  switch (J.closed_end) {
    case ClosedEnd::lower:
      return J.lower;
    case ClosedEnd::upper:
      return J.upper;
    case ClosedEnd::nearest_zero:
      break;
  }
  // + Scalar(0) turns a URDF "-0.0" into +0.
  return (abs(J.upper) < abs(J.lower) ? J.upper : J.lower) + Scalar(0);
}

/// σ: +1 if the joint opens towards increasing q (closed at the lower limit), −1 otherwise.
/// @throws gmap::invalid_argument for a fixed joint or an empty range.
template <class Scalar>
Scalar opening_sign(const ArticulatedJoint<Scalar>& J) {
  const Scalar c = closed_position(J);
  if (J.type == ArticulationType::continuous) return Scalar(1);
  return c == J.lower ? Scalar(1) : Scalar(-1);
}

/// GMAP range L: upper − lower (rad or m); 2π for a continuous joint.
/// @throws gmap::invalid_argument for a fixed joint or an empty range.
template <class Scalar>
Scalar joint_range(const ArticulatedJoint<Scalar>& J) {
  gmap::detail::require_movable(J, "scene::joint_range");
  if (J.type == ArticulationType::continuous) return constants<Scalar>::two_pi();
  return J.upper - J.lower;
}

/// GMAP normalized state s of joint J at position q_j: s = σ·(q_j − c)/L, clamped to [0, 1]
/// against rounding (continuous: (q_j mod 2π)/2π ∈ [0, 1)).
/// @throws gmap::invalid_argument for a fixed joint, an empty range, a non-finite q_j or one
///         outside the limits (beyond limit_slack).
template <class Scalar>
Scalar normalized_state(const ArticulatedJoint<Scalar>& J, Scalar q_j) {
  using std::floor;
  gmap::detail::require_movable(J, "scene::normalized_state");
  check_joint_position(J, q_j, "scene::normalized_state");
  const Scalar L = joint_range(J);
  if (J.type == ArticulationType::continuous) {
    const Scalar t = q_j / L;
    Scalar s = t - floor(t);
    return s >= Scalar(1) ? Scalar(0) : s;
  }
  Scalar s = opening_sign(J) * (q_j - closed_position(J)) / L;
  return s < Scalar(0) ? Scalar(0) : (s > Scalar(1) ? Scalar(1) : s);
}

/// The inverse of normalized_state: the joint position q = c + σ·s·L for GMAP state s.
/// @param[in] s  state in [0, 1] (continuous: any finite s, q = s·2π)
/// @throws gmap::invalid_argument for a fixed joint, an empty range, or s outside [0, 1]
///         (beyond tol<Scalar>::eps_34()) or not finite.
template <class Scalar>
Scalar joint_position_from_state(const ArticulatedJoint<Scalar>& J, Scalar s) {
  using std::isfinite;
  constexpr const char* fn = "scene::joint_position_from_state";
  gmap::detail::require_movable(J, fn);
  const Scalar L = joint_range(J);
  if (!isfinite(s)) gmap::detail::raise<invalid_argument>(fn, "state s = ", s, " is not finite");
  if (J.type == ArticulationType::continuous) return s * L;
  const Scalar slack = Scalar(tol<Scalar>::eps_34());
  if (s < -slack || s > Scalar(1) + slack)
    gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' state s = ", s,
                                          " is outside [0, 1]; 0 is closed, 1 fully open");
  const Scalar q = closed_position(J) + opening_sign(J) * s * L;
  return q < J.lower ? J.lower : (q > J.upper ? J.upper : q);
}

/// The GMAP ground truth of one movable joint with everything it refers to.
template <class Scalar>
struct JointGroundTruth {
  int joint = -1;              ///< index into ArticulatedObject::joints
  int link = -1;               ///< the moving (child) link, index into ArticulatedObject::links
  std::string name;            ///< joint name
  std::string link_name;       ///< child link name
  std::string semantic;        ///< child link semantic label
  gmap::Joint<Scalar> params;  ///< type, o, u, s, L in the requested frame
};

/// GMAP ground truth of joint `j`, from link poses already computed by forward_kinematics.
///
/// With T_world_joint = T_world_link[parent] · T_parent_joint:
/// o = σ · R_frame_world · R_world_joint · axis (unit); u = T_frame_world · T_world_joint · 0 for
/// a revolute/continuous joint (the axis passes through the joint frame's origin), and for a
/// prismatic joint a point on the moving part: the centre of the child link's mesh bounding
/// box (the child frame's origin if it has no geometry) posed by T_frame_world · T_world_link[c].
/// s = normalized_state(J, q_j), L = joint_range(J); continuous joints report type revolute.
/// @param[in] obj            the object
/// @param[in] T_world_link   #links poses from forward_kinematics at a state q
/// @param[in] j              joint index (movable)
/// @param[in] q_j            q[j], the position FK used
/// @param[in] T_frame_world  the frame F to express the result in (e.g. camera from world)
/// @throws gmap::invalid_argument for a bad index, a fixed joint, an empty range, a q_j outside
///         the limits or a wrong number of poses.
template <class Scalar>
gmap::Joint<Scalar> joint_ground_truth(
    const ArticulatedObject<Scalar>& obj,
    const std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>>& T_world_link, int j,
    Scalar q_j, const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_frame_world) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  constexpr const char* fn = "scene::joint_ground_truth";
  if (j < 0 || j >= static_cast<int>(obj.joints.size()))
    gmap::detail::raise<invalid_argument>(fn, "joint index ", j, " outside [0, ", obj.joints.size(),
                                          ")");
  if (T_world_link.size() != obj.links.size())
    gmap::detail::raise<invalid_argument>(fn, "got ", T_world_link.size(), " link poses for ",
                                          obj.links.size(),
                                          " links; pass forward_kinematics' output");
  const auto& J = obj.joints[static_cast<std::size_t>(j)];
  if (J.parent < 0 || J.parent >= static_cast<int>(obj.links.size()) || J.child < 0 ||
      J.child >= static_cast<int>(obj.links.size()))
    gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' has invalid link indices");
  gmap::Joint<Scalar> g;
  g.type = J.type == ArticulationType::prismatic ? JointType::prismatic : JointType::revolute;
  g.range = joint_range(J);
  g.state = normalized_state(J, q_j);
  const Iso3 T_frame_joint = T_frame_world * T_world_link[J.parent] * J.T_parent_joint;
  g.axis = (opening_sign(J) * (T_frame_joint.linear() * J.axis)).normalized();
  if (g.type == JointType::revolute) {
    g.origin = T_frame_joint.translation();
  } else {
    Vec3 p_child = Vec3::Zero();
    const auto& link = obj.links[static_cast<std::size_t>(J.child)];
    bool any = false;
    Vec3 lo, hi;
    for (const auto& m : link.meshes) {
      if (m.V.rows() == 0) continue;
      const Vec3 mlo = m.V.colwise().minCoeff().transpose();
      const Vec3 mhi = m.V.colwise().maxCoeff().transpose();
      lo = any ? Vec3(lo.cwiseMin(mlo)) : mlo;
      hi = any ? Vec3(hi.cwiseMax(mhi)) : mhi;
      any = true;
    }
    if (any) p_child = Scalar(0.5) * (lo + hi);
    g.origin = T_frame_world * (T_world_link[static_cast<std::size_t>(J.child)] * p_child);
  }
  return g;
}

/// GMAP ground truth of every movable joint, from link poses already computed by
/// forward_kinematics at state q (no second FK pass; `out` keeps its capacity between calls).
/// @param[in]  obj            the object
/// @param[in]  T_world_link   #links poses from forward_kinematics(obj, q, ...)
/// @param[in]  q              #joints positions that FK used
/// @param[in]  T_frame_world  F from world
/// @param[out] out            one entry per movable joint, in joint order
/// @throws gmap::invalid_argument as the single-joint joint_ground_truth, or if q has the wrong
///         size.
template <class Scalar, class DerivedQ>
void joint_ground_truth(
    const ArticulatedObject<Scalar>& obj,
    const std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>>& T_world_link,
    const Eigen::MatrixBase<DerivedQ>& q,
    const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_frame_world,
    std::vector<JointGroundTruth<Scalar>>& out) {
  if (q.size() != static_cast<Eigen::Index>(obj.joints.size()))
    gmap::detail::raise<invalid_argument>("scene::joint_ground_truth", "q has ", q.size(),
                                          " entries for ", obj.joints.size(), " joints");
  out.resize(obj.num_movable_joints());
  std::size_t k = 0;
  for (std::size_t j = 0; j < obj.joints.size(); ++j) {
    const auto& J = obj.joints[j];
    if (!is_movable(J.type)) continue;
    JointGroundTruth<Scalar>& gt = out[k++];
    // The single-joint form checks J's link indices: call it before indexing links by J.child.
    gt.params = joint_ground_truth(obj, T_world_link, static_cast<int>(j),
                                   Scalar(q(static_cast<Eigen::Index>(j))), T_frame_world);
    gt.joint = static_cast<int>(j);
    gt.link = J.child;
    gt.name = J.name;
    gt.link_name = obj.links[static_cast<std::size_t>(J.child)].name;
    gt.semantic = obj.links[static_cast<std::size_t>(J.child)].semantic;
  }
}

/// GMAP ground truth of every movable joint at state q, in frame F (runs forward_kinematics).
/// @param[in]  obj            the object
/// @param[in]  q              #joints positions (see forward_kinematics)
/// @param[in]  T_frame_world  F from world (world = the object's base frame, links[0])
/// @param[out] out            one entry per movable joint, in joint order
/// @throws gmap::invalid_argument as forward_kinematics, or for a movable joint with an empty
///         range.
template <class Scalar, class DerivedQ>
void joint_ground_truth(const ArticulatedObject<Scalar>& obj, const Eigen::MatrixBase<DerivedQ>& q,
                        const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_frame_world,
                        std::vector<JointGroundTruth<Scalar>>& out) {
  std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>> T_world_link;
  forward_kinematics(obj, q, T_world_link);
  joint_ground_truth(obj, T_world_link, q, T_frame_world, out);
}

/// The joint state vector q that puts every movable joint at GMAP state s (one s for all), or
/// per joint with `s_of_joint` (#joints, entries of fixed joints ignored).
/// @throws gmap::invalid_argument as joint_position_from_state, or if s_of_joint has the wrong
///         size.
template <class Scalar, class DerivedS>
Eigen::Matrix<Scalar, Eigen::Dynamic, 1> joint_positions_from_states(
    const ArticulatedObject<Scalar>& obj, const Eigen::MatrixBase<DerivedS>& s_of_joint) {
  if (s_of_joint.size() != static_cast<Eigen::Index>(obj.joints.size()))
    gmap::detail::raise<invalid_argument>("scene::joint_positions_from_states", "got ",
                                          s_of_joint.size(), " states for ", obj.joints.size(),
                                          " joints");
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> q(s_of_joint.size());
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    const auto& J = obj.joints[static_cast<std::size_t>(j)];
    q(j) = is_movable(J.type) ? joint_position_from_state(J, Scalar(s_of_joint(j))) : Scalar(0);
  }
  return q;
}

}  // namespace gmap::scene
