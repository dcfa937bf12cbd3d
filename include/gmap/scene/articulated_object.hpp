/// @file
/// gmap::scene::ArticulatedObject: links with triangle meshes connected by a tree of joints
/// (revolute, prismatic, continuous, fixed), the URDF model GMAP's data and planner work with.
/// Forward kinematics and GMAP ground truth are free functions in scene/ (see scene.hpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"

namespace gmap::scene {

/// A triangle mesh in its link's frame.
/// V: #V×3 vertex positions; F: #F×3 vertex indices (counter-clockwise seen from outside).
template <class Scalar>
struct TriangleMesh {
  Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor> V;
  Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> F;

  /// The same mesh with another scalar type.
  template <class NewScalar>
  TriangleMesh<NewScalar> cast() const {
    TriangleMesh<NewScalar> m;
    m.V = V.template cast<NewScalar>();
    m.F = F;
    return m;
  }
};

/// A rigid body of the object.
template <class Scalar>
struct Link {
  std::string name;      ///< URDF link name, e.g. "link_0"
  std::string semantic;  ///< part label, e.g. "door", "drawer", "handle", "base"
  std::vector<TriangleMesh<Scalar>> meshes;  ///< visual geometry, in the link frame

  /// The same link with another scalar type.
  template <class NewScalar>
  Link<NewScalar> cast() const {
    Link<NewScalar> l;
    l.name = name;
    l.semantic = semantic;
    l.meshes.reserve(meshes.size());
    for (const auto& m : meshes) l.meshes.push_back(m.template cast<NewScalar>());
    return l;
  }
};

/// URDF joint types.
enum class ArticulationType { fixed, revolute, prismatic, continuous };

/// True for the joint types that move (revolute, prismatic, continuous).
inline constexpr bool is_movable(ArticulationType t) { return t != ArticulationType::fixed; }

/// Which end of a joint's URDF range [lower, upper] is "closed" (GMAP state s = 0).
/// - `nearest_zero` (default): the limit with the smaller magnitude, ties going to `lower`.
///   PartNet-Mobility models every part in its closed pose at q = 0, so the closed end is the
///   limit nearest 0: [0, 1.57] → 0, [-1.57, -0] → -0 (upper), [-0.576, 0.136] → 0.136 (upper).
/// - `lower` / `upper`: explicit, for generated objects or URDFs with another convention.
enum class ClosedEnd { nearest_zero, lower, upper };

/// A joint between two links, as URDF describes it: the child frame is
/// T_parent_child(q) = T_parent_joint · motion(axis, q), where motion is a rotation by q about
/// `axis` (revolute, continuous) or a translation by q·axis (prismatic), axis in the joint frame.
template <class Scalar>
struct ArticulatedJoint {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  std::string name;
  ArticulationType type = ArticulationType::fixed;
  int parent = -1;                         ///< index into ArticulatedObject::links
  int child = -1;                          ///< index into ArticulatedObject::links
  Iso3 T_parent_joint = Iso3::Identity();  ///< URDF <origin xyz rpy>
  Vec3 axis = Vec3::UnitX();               ///< URDF <axis>, unit, in the joint frame
  Scalar lower = Scalar(0);                ///< URDF <limit lower> (rad or m); unused for fixed
  Scalar upper = Scalar(0);  ///< URDF <limit upper>; continuous: lower = -π, upper = π
  ClosedEnd closed_end = ClosedEnd::nearest_zero;  ///< which limit is GMAP's s = 0 (see ClosedEnd)

  /// The same joint with another scalar type.
  template <class NewScalar>
  ArticulatedJoint<NewScalar> cast() const {
    ArticulatedJoint<NewScalar> j;
    j.name = name;
    j.type = type;
    j.parent = parent;
    j.child = child;
    j.T_parent_joint = T_parent_joint.template cast<NewScalar>();
    j.axis = axis.template cast<NewScalar>();
    j.lower = NewScalar(lower);
    j.upper = NewScalar(upper);
    j.closed_end = closed_end;
    return j;
  }
};

/// An articulated object: `links[0]` is the root (base); `joints` form a tree over links.
/// The joint state vector q has one entry per joint (ignored for fixed joints).
///
/// Invariants (checked by gmap::scene::validate and by forward_kinematics): every joint's
/// parent/child index is a valid link index; links[0] is no joint's child; every other link is
/// the child of exactly one joint and reachable from links[0]. Joints need not be sorted.
template <class Scalar>
struct ArticulatedObject {
  std::string name;      ///< e.g. PartNet-Mobility id or generator category + seed
  std::string category;  ///< e.g. "StorageFurniture", "Microwave"
  std::vector<Link<Scalar>> links;
  std::vector<ArticulatedJoint<Scalar>> joints;

  /// Index of the link called `link_name`, or -1 if there is none.
  int link_index(std::string_view link_name) const {
    for (std::size_t i = 0; i < links.size(); ++i)
      if (links[i].name == link_name) return static_cast<int>(i);
    return -1;
  }

  /// Index of the joint called `joint_name`, or -1 if there is none.
  int joint_index(std::string_view joint_name) const {
    for (std::size_t i = 0; i < joints.size(); ++i)
      if (joints[i].name == joint_name) return static_cast<int>(i);
    return -1;
  }

  /// Index of the joint whose child is link `link`, or -1 (the root, or an invalid index).
  int parent_joint(int link) const {
    for (std::size_t i = 0; i < joints.size(); ++i)
      if (joints[i].child == link) return static_cast<int>(i);
    return -1;
  }

  /// Number of movable (revolute, prismatic, continuous) joints.
  std::size_t num_movable_joints() const {
    std::size_t n = 0;
    for (const auto& j : joints) n += is_movable(j.type) ? 1 : 0;
    return n;
  }

  /// The same object with another scalar type.
  template <class NewScalar>
  ArticulatedObject<NewScalar> cast() const {
    ArticulatedObject<NewScalar> o;
    o.name = name;
    o.category = category;
    o.links.reserve(links.size());
    for (const auto& l : links) o.links.push_back(l.template cast<NewScalar>());
    o.joints.reserve(joints.size());
    for (const auto& j : joints) o.joints.push_back(j.template cast<NewScalar>());
    return o;
  }
};

using ArticulatedObjectf = ArticulatedObject<float>;
using ArticulatedObjectd = ArticulatedObject<double>;

/// Checks the invariants of ArticulatedObject (tree structure, unit axes, finite origins,
/// ordered limits, valid mesh indices).
/// @param[in] obj  the object
/// @throws gmap::invalid_argument naming the offending joint or link and how to fix it.
template <class Scalar>
void validate(const ArticulatedObject<Scalar>& obj) {
  using std::abs;
  using std::isfinite;
  constexpr const char* fn = "scene::validate";
  const int L = static_cast<int>(obj.links.size());
  if (L == 0)
    gmap::detail::raise<invalid_argument>(fn, "object '", obj.name,
                                          "' has no links; add a root link");
  if (obj.joints.size() + 1 != obj.links.size())
    gmap::detail::raise<invalid_argument>(
        fn, "object '", obj.name, "' has ", obj.links.size(), " links and ", obj.joints.size(),
        " joints; a tree needs exactly one joint per non-root link");
  for (std::size_t j = 0; j < obj.joints.size(); ++j) {
    const auto& J = obj.joints[j];
    if (J.parent < 0 || J.parent >= L || J.child < 0 || J.child >= L)
      gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' has parent ", J.parent,
                                            " / child ", J.child, " outside [0, ", L,
                                            "); use link indices");
    if (J.child == 0)
      gmap::detail::raise<invalid_argument>(
          fn, "joint '", J.name, "' has the root links[0] as child; links[0] must be the base");
    if (J.parent == J.child)
      gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' connects link ", J.child,
                                            " to itself");
    for (std::size_t k = 0; k < j; ++k)
      if (obj.joints[k].child == J.child)
        gmap::detail::raise<invalid_argument>(fn, "link '", obj.links[J.child].name,
                                              "' is the child of two joints ('", obj.joints[k].name,
                                              "', '", J.name, "'); each link has one parent joint");
    if (!J.T_parent_joint.matrix().allFinite())
      gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' has a non-finite origin");
    if (is_movable(J.type)) {
      const Scalar n = J.axis.norm();
      if (!isfinite(n) || abs(n - Scalar(1)) > Scalar(16) * Scalar(tol<Scalar>::eps_12()))
        gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' axis has norm ", n,
                                              "; give a unit axis");
      if (!isfinite(J.lower) || !isfinite(J.upper) || J.lower > J.upper)
        gmap::detail::raise<invalid_argument>(fn, "joint '", J.name, "' has limits [", J.lower,
                                              ", ", J.upper, "]; need finite lower <= upper");
    }
  }
  // Reachability: walk each link up to the root; a walk longer than L means a cycle.
  for (int l = 1; l < L; ++l) {
    int cur = l;
    int steps = 0;
    while (cur != 0) {
      const int pj = obj.parent_joint(cur);
      if (pj < 0 || ++steps > L)
        gmap::detail::raise<invalid_argument>(
            fn, "link '", obj.links[l].name,
            "' is not connected to the root links[0]; fix the joints' "
            "parent/child indices");
      cur = obj.joints[pj].parent;
    }
  }
  for (const auto& link : obj.links)
    for (const auto& m : link.meshes) {
      if (m.F.size() > 0 && (m.F.minCoeff() < 0 || m.F.maxCoeff() >= m.V.rows()))
        gmap::detail::raise<invalid_argument>(fn, "a mesh of link '", link.name,
                                              "' has face indices outside [0, #V)");
      if (!m.V.allFinite())
        gmap::detail::raise<invalid_argument>(fn, "a mesh of link '", link.name,
                                              "' has non-finite vertices");
    }
}

}  // namespace gmap::scene
