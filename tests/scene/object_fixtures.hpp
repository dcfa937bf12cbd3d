// Small hand-built articulated objects for the scene tests (not part of the library).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <string>

#include "gmap/core/error.hpp"
#include "gmap/scene/articulated_object.hpp"

namespace gmap_test {

/// The message of the gmap::invalid_argument that f() throws, or "" if it throws none.
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const gmap::invalid_argument& e) {
    return e.what();
  }
  return "";
}

/// Axis-aligned box [lo, hi] as 12 outward-facing triangles.
template <class S>
gmap::scene::TriangleMesh<S> box_mesh(const Eigen::Matrix<S, 3, 1>& lo,
                                      const Eigen::Matrix<S, 3, 1>& hi) {
  gmap::scene::TriangleMesh<S> m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    m.V.row(i) << ((i & 1) ? hi.x() : lo.x()), ((i & 2) ? hi.y() : lo.y()),
        ((i & 4) ? hi.z() : lo.z());
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3,  // z = lo
      4, 5, 6, 5, 7, 6,     // z = hi
      0, 1, 4, 1, 5, 4,     // y = lo
      2, 6, 3, 3, 6, 7,     // y = hi
      0, 4, 2, 2, 4, 6,     // x = lo
      1, 3, 5, 3, 7, 5;     // x = hi
  return m;
}

/// A rotation matrix from roll-pitch-yaw (URDF: R = Rz(yaw)·Ry(pitch)·Rx(roll)), written with
/// plain trigonometry so that it is independent of Eigen's AngleAxis.
template <class S>
Eigen::Matrix<S, 3, 3> rpy_matrix(S r, S p, S y) {
  using std::cos;
  using std::sin;
  Eigen::Matrix<S, 3, 3> Rx, Ry, Rz;
  Rx << 1, 0, 0, 0, cos(r), -sin(r), 0, sin(r), cos(r);
  Ry << cos(p), 0, sin(p), 0, 1, 0, -sin(p), 0, cos(p);
  Rz << cos(y), -sin(y), 0, sin(y), cos(y), 0, 0, 0, 1;
  return Rz * Ry * Rx;
}

/// A cabinet: base (0) with a side-hinged door (revolute, tilted joint frame, range [-1.2, 0]
/// so closed is the upper end), a drawer (prismatic [0, 0.3]), a knob on the door (continuous,
/// a chain of two movable joints) and a handle fixed to the drawer. Joints are deliberately
/// not in parent-first order.
template <class S>
gmap::scene::ArticulatedObject<S> cabinet() {
  using namespace gmap::scene;
  using V3 = Eigen::Matrix<S, 3, 1>;
  using Iso3 = Eigen::Transform<S, 3, Eigen::Isometry>;
  ArticulatedObject<S> o;
  o.name = "cabinet";
  o.category = "StorageFurniture";
  o.links.resize(5);
  const char* names[] = {"base", "door", "drawer", "knob", "handle"};
  const char* sems[] = {"base", "rotation_door", "drawer", "knob", "handle"};
  for (int i = 0; i < 5; ++i) {
    o.links[i].name = names[i];
    o.links[i].semantic = sems[i];
  }
  o.links[0].meshes.push_back(box_mesh<S>(V3(-0.4, -0.3, 0), V3(0.4, 0.3, 0.8)));
  o.links[1].meshes.push_back(box_mesh<S>(V3(0, -0.01, 0), V3(0.4, 0.01, 0.4)));
  o.links[2].meshes.push_back(box_mesh<S>(V3(-0.3, -0.25, -0.1), V3(0.3, 0.25, 0.1)));
  o.links[3].meshes.push_back(box_mesh<S>(V3(-0.02, 0, -0.02), V3(0.02, 0.04, 0.02)));
  o.links[4].meshes.push_back(box_mesh<S>(V3(-0.1, 0, -0.01), V3(0.1, 0.03, 0.01)));
  o.links[4].meshes.push_back(box_mesh<S>(V3(-0.1, 0.03, -0.02), V3(0.1, 0.035, 0.02)));

  ArticulatedJoint<S> knob;  // listed first although its parent (door) comes later
  knob.name = "knob_joint";
  knob.type = ArticulationType::continuous;
  knob.parent = 1;
  knob.child = 3;
  knob.T_parent_joint = Iso3::Identity();
  knob.T_parent_joint.linear() = rpy_matrix<S>(S(1.5707963267948966), S(0), S(0));
  knob.T_parent_joint.translation() = V3(0.35, 0.01, 0.2);
  knob.axis = V3(0, 0, 1);
  knob.lower = -gmap::constants<S>::pi();
  knob.upper = gmap::constants<S>::pi();

  ArticulatedJoint<S> door;
  door.name = "door_joint";
  door.type = ArticulationType::revolute;
  door.parent = 0;
  door.child = 1;
  door.T_parent_joint.linear() = rpy_matrix<S>(S(0.1), S(-0.2), S(0.3));
  door.T_parent_joint.translation() = V3(-0.4, -0.3, 0.4);
  door.axis = V3(0.1, -0.2, 0.95).normalized();
  door.lower = S(-1.2);
  door.upper = S(-0.0);

  ArticulatedJoint<S> handle;
  handle.name = "handle_joint";
  handle.type = ArticulationType::fixed;
  handle.parent = 2;
  handle.child = 4;
  handle.T_parent_joint.translation() = V3(0, -0.25, 0);

  ArticulatedJoint<S> drawer;
  drawer.name = "drawer_joint";
  drawer.type = ArticulationType::prismatic;
  drawer.parent = 0;
  drawer.child = 2;
  drawer.T_parent_joint.linear() = rpy_matrix<S>(S(0), S(0), S(0.05));
  drawer.T_parent_joint.translation() = V3(0, -0.05, 0.15);
  drawer.axis = V3(0, -1, 0);
  drawer.lower = S(0);
  drawer.upper = S(0.3);

  o.joints = {knob, door, handle, drawer};
  return o;
}

}  // namespace gmap_test
