/// @file
/// gmap::scene::ArticulatedObject: links with triangle meshes connected by a tree of joints
/// (revolute, prismatic, continuous, fixed), the URDF model GMAP's data and planner work with.
/// Forward kinematics and GMAP ground truth are free functions in scene/ (see scene.hpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace gmap::scene {

/// A triangle mesh in its link's frame.
/// V: #V×3 vertex positions; F: #F×3 vertex indices (counter-clockwise seen from outside).
template <class Scalar>
struct TriangleMesh {
  Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor> V;
  Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> F;
};

/// A rigid body of the object.
template <class Scalar>
struct Link {
  std::string name;                          ///< URDF link name, e.g. "link_0"
  std::string semantic;                      ///< part label, e.g. "door", "drawer", "handle", "base"
  std::vector<TriangleMesh<Scalar>> meshes;  ///< visual geometry, in the link frame
};

/// URDF joint types.
enum class ArticulationType { fixed, revolute, prismatic, continuous };

/// A joint between two links, as URDF describes it: the child frame is
/// T_parent_child(q) = T_parent_joint · motion(axis, q), where motion is a rotation by q about
/// `axis` (revolute, continuous) or a translation by q·axis (prismatic), axis in the joint frame.
template <class Scalar>
struct ArticulatedJoint {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  std::string name;
  ArticulationType type = ArticulationType::fixed;
  int parent = -1;                        ///< index into ArticulatedObject::links
  int child = -1;                         ///< index into ArticulatedObject::links
  Iso3 T_parent_joint = Iso3::Identity(); ///< URDF <origin xyz rpy>
  Vec3 axis = Vec3::UnitX();              ///< URDF <axis>, unit, in the joint frame
  Scalar lower = Scalar(0);               ///< URDF <limit lower> (rad or m); unused for fixed
  Scalar upper = Scalar(0);               ///< URDF <limit upper>; continuous: lower = -π, upper = π
};

/// An articulated object: `links[0]` is the root (base); `joints` form a tree over links.
/// The joint state vector q has one entry per joint (ignored for fixed joints).
template <class Scalar>
struct ArticulatedObject {
  std::string name;      ///< e.g. PartNet-Mobility id or generator category + seed
  std::string category;  ///< e.g. "StorageFurniture", "Microwave"
  std::vector<Link<Scalar>> links;
  std::vector<ArticulatedJoint<Scalar>> joints;
};

}  // namespace gmap::scene
