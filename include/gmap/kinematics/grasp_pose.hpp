/// @file
/// gmap::grasp_pose: the geometric gripper pose at a contact point — approaching against the
/// surface normal, the fingers closing across a given direction — used by gmap::Pipeline when an
/// affordance policy proposes no rotation, and by Afford-Net's label sampling.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace gmap {

/// A gripper pose at p approaching along −n (into the surface, the gripper's +z), the fingers
/// closing across `across` (its y axis ⟂ z and `across`; any perpendicular when they are
/// parallel). Columns of the rotation: the gripper's x, y, z in the cloud's frame.
/// @param[in] p       contact point (3-vector)
/// @param[in] n       surface normal facing the gripper (need not be unit)
/// @param[in] across  direction the fingers close across (e.g. a hinge axis)
template <class Scalar>
Eigen::Transform<Scalar, 3, Eigen::Isometry> grasp_pose(const Eigen::Matrix<Scalar, 3, 1>& p,
                                                        const Eigen::Matrix<Scalar, 3, 1>& n,
                                                        const Eigen::Matrix<Scalar, 3, 1>& across) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  const Vec3 z = -n.normalized();
  Vec3 y = z.cross(across);
  if (y.norm() < Scalar(1e-6)) y = z.unitOrthogonal();
  y.normalize();
  Eigen::Transform<Scalar, 3, Eigen::Isometry> T =
      Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
  T.linear() << y.cross(z), y, z;
  T.translation() = p;
  return T;
}

}  // namespace gmap
