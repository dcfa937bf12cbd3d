/// @file
/// Push or pull: the action a command asks for (the aᵗ of Afford-Net, eq. 14 and 16, from the
/// current and commanded states), and the geometric classification of the articulation from the
/// contact point's initial motion against the outward surface normal at the contact (paper
/// section "Trajectory Planning").
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "gmap/core/error.hpp"
#include "gmap/geometry/normal_estimation.hpp"
#include "gmap/kinematics/detail/finite.hpp"
#include "gmap/kinematics/joint.hpp"

namespace gmap {

/// How the gripper must act on the part. This is also the action type aᵗ of Afford-Net (eq. 14
/// and 16), with the paper's encoding: aᵗ = 0 push, aᵗ = 1 pull.
enum class ContactMode {
  push = 0,  ///< the contact moves away from the gripper (into the surface): push
  pull = 1   ///< the contact moves toward the gripper (out of the surface): pull
};

/// The action aᵗ (eq. 14, 16) a command asks of a part at state s, chosen, as GMAP does, "based on
/// the discrepancy between the joint's current and desired states" (paper, Experiments):
/// opening (s' > s) is a pull, closing (s' < s) a push. This holds for the parts the paper
/// manipulates, which open toward the robot; push_or_pull() gives the geometric answer at a given
/// contact, which differs when a part opens away from the gripper.
/// \code
///   const double s_target = command.apply(joint.state);         // s'
///   const gmap::ContactMode a = gmap::commanded_action(joint.state, s_target);
/// \endcode
/// @param[in] s         the current state, in [0, 1]
/// @param[in] s_target  the commanded state s', in [0, 1], s' ≠ s
/// @return ContactMode::pull if s' > s, ContactMode::push if s' < s
/// @throws gmap::invalid_argument for a state outside [0, 1] (or NaN), or s' = s (no motion: the
///   part is already where the command wants it)
template <class Scalar>
ContactMode commanded_action(Scalar s, Scalar s_target, const char* fn = "commanded_action") {
  Joint<Scalar>::validate_state(s, fn, "s");
  Joint<Scalar>::validate_state(s_target, fn, "s_target");
  if (s_target == s)
    detail::raise<invalid_argument>(fn, "s_target equals the current state s = ", s,
                                    "; the part is already there, so there is nothing to push or "
                                    "pull: command another target");
  return s_target > s ? ContactMode::pull : ContactMode::push;
}

/// The initial velocity direction of a point of the part when the joint moves from joint.state
/// towards s_target: revolute ±o × (p − u), prismatic ±o, the sign of s_target − s.
/// @param[in] joint     the joint (a non-unit axis is normalized; see Joint::validate)
/// @param[in] s_target  target state s' ∈ [0, 1], s' ≠ s
/// @param[in] p         the contact point, 3-vector
/// @return the (unnormalized) velocity direction of p per unit joint displacement
/// @throws gmap::invalid_argument for an invalid joint, s' ∉ [0, 1], s' = s (no motion),
///   a non-finite p
template <class Scalar, class DerivedP>
Eigen::Matrix<Scalar, 3, 1> contact_velocity(const Joint<Scalar>& joint, Scalar s_target,
                                             const Eigen::MatrixBase<DerivedP>& p,
                                             const char* fn = "contact_velocity") {
  Joint<Scalar> j = joint;
  j.validate(fn);
  Joint<Scalar>::validate_state(s_target, fn, "s_target");
  if (s_target == j.state)
    detail::raise<invalid_argument>(fn, "s_target equals the current state s = ", j.state,
                                    "; there is no motion to classify, pass s_target != s");
  const Eigen::Matrix<Scalar, 3, 1> q = p;
  if (!detail::all_finite(q)) detail::raise<invalid_argument>(fn, "contact point p is not finite");
  const Scalar sign = s_target > j.state ? Scalar(1) : Scalar(-1);
  if (j.type == JointType::prismatic) return sign * j.axis;
  return sign * j.axis.cross(q - j.origin);
}

/// Push/pull classification. The outward normal n points out of the part's surface, toward
/// the side the gripper comes from (orient it toward the viewpoint, e.g. with
/// gmap::estimate_normal). With d the initial velocity of the contact (contact_velocity):
/// d·n > 0 (moving toward the gripper) is a pull, d·n ≤ 0 a push.
/// @param[in] joint     the joint
/// @param[in] s_target  target state s' ≠ s
/// @param[in] p         contact point, 3-vector
/// @param[in] n         outward surface normal at p, 3-vector (any non-zero length)
/// @throws gmap::invalid_argument as contact_velocity, for a zero/NaN normal, or when the
///   contact lies on the hinge axis (it does not move: pick a contact away from the axis)
template <class Scalar, class DerivedP, class DerivedN>
ContactMode push_or_pull(const Joint<Scalar>& joint, Scalar s_target,
                         const Eigen::MatrixBase<DerivedP>& p,
                         const Eigen::MatrixBase<DerivedN>& n) {
  using std::sqrt;
  constexpr const char* fn = "push_or_pull";
  const Eigen::Matrix<Scalar, 3, 1> d = contact_velocity(joint, s_target, p, fn);
  const Eigen::Matrix<Scalar, 3, 1> nn = n;
  if (!detail::all_finite(nn) || !(nn.squaredNorm() > Scalar(0)))
    detail::raise<invalid_argument>(fn,
                                    "normal n is zero or not finite; pass the outward "
                                    "surface normal at the contact");
  // Relative to the contact's distance from the axis: below sqrt(eps)·scale it is on the axis.
  const Scalar scale = Scalar(1) + sqrt(Eigen::Matrix<Scalar, 3, 1>(p).squaredNorm());
  if (!(sqrt(d.squaredNorm()) > Scalar(tol<Scalar>::eps_12()) * scale))
    detail::raise<invalid_argument>(fn, "the contact lies on the joint axis and does not move; ",
                                    "pick a contact point away from the hinge");
  return d.dot(nn) > Scalar(0) ? ContactMode::pull : ContactMode::push;
}

/// Push/pull with the normal estimated from the cloud: n = gmap::estimate_normal(P, p, K,
/// viewpoint) (PCA of the K points of P nearest to p, oriented toward the viewpoint, i.e. toward
/// the side the camera and the gripper see), then push_or_pull(joint, s_target, p, n).
/// @param[in] joint      the joint
/// @param[in] s_target   target state s' ≠ s
/// @param[in] P          #P by 3 cloud around the contact (the part's points suffice)
/// @param[in] p          contact point, 3-vector
/// @param[in] K          neighbourhood size for the normal, 3 ≤ K ≤ #P
/// @param[in] viewpoint  3-vector, e.g. the camera centre
/// @throws gmap::invalid_argument as push_or_pull and gmap::estimate_normal (bad cloud, K)
template <class Scalar, class DerivedCloud, class DerivedP, class DerivedV>
ContactMode push_or_pull(const Joint<Scalar>& joint, Scalar s_target,
                         const Eigen::MatrixBase<DerivedCloud>& P,
                         const Eigen::MatrixBase<DerivedP>& p, Eigen::Index K,
                         const Eigen::MatrixBase<DerivedV>& viewpoint) {
  const Eigen::Matrix<Scalar, 3, 1> n = estimate_normal(P, p, K, viewpoint);
  return push_or_pull(joint, s_target, p, n);
}

}  // namespace gmap
