/// @file
/// gmap::scene::forward_kinematics: the pose of every link of an ArticulatedObject at a joint
/// state q (URDF semantics: T_parent_child(q) = T_parent_joint · motion(axis, q)).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/scene/articulated_object.hpp"

namespace gmap::scene {

/// Slack allowed when checking q against a joint's limits: a state computed from a GMAP s by
/// joint_position_from_state may land a few ulps outside [lower, upper].
template <class Scalar>
Scalar limit_slack(const ArticulatedJoint<Scalar>& J) {
  using std::abs;
  return Scalar(16) * Scalar(tol<Scalar>::eps_34()) * (Scalar(1) + abs(J.lower) + abs(J.upper));
}

/// Checks that joint `j` of `obj` accepts the position `q_j`.
/// @throws gmap::invalid_argument if q_j is not finite or (revolute, prismatic) lies outside
///         [lower, upper] by more than limit_slack.
template <class Scalar>
void check_joint_position(const ArticulatedJoint<Scalar>& J, Scalar q_j,
                          const char* fn = "scene::forward_kinematics") {
  using std::isfinite;
  if (!isfinite(q_j))
    gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' position is ", q_j,
                                          "; give a finite value");
  if (J.type == ArticulationType::revolute || J.type == ArticulationType::prismatic) {
    const Scalar slack = limit_slack(J);
    if (q_j < J.lower - slack || q_j > J.upper + slack)
      gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' position ", q_j,
                                            " is outside its limits [", J.lower, ", ", J.upper,
                                            "]; clamp q to the limits");
  }
}

/// The joint's transform T_parent_child(q_j) = T_parent_joint · motion(axis, q_j): a rotation by
/// q_j about `axis` (revolute, continuous), a translation by q_j·axis (prismatic), identity
/// (fixed; q_j ignored). Limits are not checked here.
/// @param[in] J    the joint
/// @param[in] q_j  its position (rad or m)
/// @return T_parent_child
template <class Scalar>
Eigen::Transform<Scalar, 3, Eigen::Isometry> joint_transform(const ArticulatedJoint<Scalar>& J,
                                                             Scalar q_j) {
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  Iso3 M = Iso3::Identity();
  switch (J.type) {
    case ArticulationType::revolute:
    case ArticulationType::continuous:
      M.linear() = Eigen::AngleAxis<Scalar>(q_j, J.axis).toRotationMatrix();
      break;
    case ArticulationType::prismatic:
      M.translation() = q_j * J.axis;
      break;
    case ArticulationType::fixed:
      break;
  }
  return J.T_parent_joint * M;
}

/// Forward kinematics: the world pose of every link at joint state q.
///
/// T_world_link[links[0]] = T_world_root, and for each joint J (parent p, child c)
/// T_world_link[c] = T_world_link[p] · joint_transform(J, q[J]). Joints may be in any order;
/// the call resolves links parent-first without allocating (beyond sizing the output once).
/// @param[in]  obj           the object (see ArticulatedObject's invariants)
/// @param[in]  q             #joints vector of joint positions (rad or m), one per joint; entries
///                           of fixed joints are ignored but must be finite
/// @param[out] T_world_link  #links poses, resized to obj.links.size()
/// @param[in]  T_world_root  the pose of links[0] in the world (default identity: the world is
///                           the object's base frame)
/// @throws gmap::invalid_argument if q has the wrong size, an entry is not finite, a revolute or
///         prismatic position lies outside its limits, or the joints do not form a tree rooted at
///         links[0].
template <class Scalar, class DerivedQ>
void forward_kinematics(const ArticulatedObject<Scalar>& obj, const Eigen::MatrixBase<DerivedQ>& q,
                        std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>>& T_world_link,
                        const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_world_root =
                            Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity()) {
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  constexpr const char* fn = "scene::forward_kinematics";
  const auto nJ = static_cast<Eigen::Index>(obj.joints.size());
  const auto nL = static_cast<int>(obj.links.size());
  if (nL == 0) gmap::detail::raise<invalid_argument>(fn, "object '", obj.name, "' has no links");
  if (q.size() != nJ)
    gmap::detail::raise<invalid_argument>(fn, "q has ", q.size(), " entries but object '", obj.name,
                                          "' has ", nJ, " joints; give one position per joint");
  for (Eigen::Index j = 0; j < nJ; ++j) {
    const auto& J = obj.joints[static_cast<std::size_t>(j)];
    if (J.parent < 0 || J.parent >= nL || J.child < 0 || J.child >= nL)
      gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' has parent ", J.parent,
                                            " / child ", J.child, " outside [0, ", nL,
                                            "); use link indices");
    check_joint_position(J, Scalar(q(j)), fn);
  }
  if (!T_world_root.matrix().allFinite())
    gmap::detail::raise<invalid_argument>(fn, "T_world_root is not finite");

  // A link is "unresolved" while its pose holds NaN; links[0] starts resolved. Each pass
  // resolves the children of resolved parents; a tree of depth d needs at most d passes, and a
  // joint whose child is already resolved (the root, or a link with two parents) never runs.
  T_world_link.resize(static_cast<std::size_t>(nL));
  Iso3 unresolved;
  unresolved.matrix().setConstant(std::numeric_limits<Scalar>::quiet_NaN());
  for (auto& T : T_world_link) T = unresolved;
  T_world_link[0] = T_world_root;
  auto resolved = [&](int l) { return !std::isnan(T_world_link[l](0, 0)); };
  Eigen::Index done = 0;
  for (bool progress = true; progress && done < nJ;) {
    progress = false;
    for (Eigen::Index j = 0; j < nJ; ++j) {
      const auto& J = obj.joints[static_cast<std::size_t>(j)];
      if (resolved(J.child) || !resolved(J.parent)) continue;
      T_world_link[J.child] = T_world_link[J.parent] * joint_transform(J, Scalar(q(j)));
      ++done;
      progress = true;
    }
  }
  if (done != nJ) {
    validate(obj);  // throws the precise reason
    gmap::detail::raise<invalid_argument>(fn, "object '", obj.name,
                                          "' joints do not form a tree rooted at links[0]");
  }
}

/// Forward kinematics returning the poses by value (thin wrapper, see the out-parameter form).
template <class Scalar, class DerivedQ>
std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>> forward_kinematics(
    const ArticulatedObject<Scalar>& obj, const Eigen::MatrixBase<DerivedQ>& q) {
  std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>> T_world_link;
  forward_kinematics(obj, q, T_world_link);
  return T_world_link;
}

/// The rest state: q = 0 clamped into each joint's limits (the closed pose for PartNet-Mobility).
/// @return #joints vector
template <class Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, 1> rest_state(const ArticulatedObject<Scalar>& obj) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> q(static_cast<Eigen::Index>(obj.joints.size()));
  for (std::size_t j = 0; j < obj.joints.size(); ++j) {
    const auto& J = obj.joints[j];
    Scalar v(0);
    if (J.type == ArticulationType::revolute || J.type == ArticulationType::prismatic)
      v = v < J.lower ? J.lower : (v > J.upper ? J.upper : v);
    q(static_cast<Eigen::Index>(j)) = v;
  }
  return q;
}

}  // namespace gmap::scene
