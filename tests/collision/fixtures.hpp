// Test helpers for the collision tests: voxel-aligned clouds and a plain axis-aligned-box oracle
// (independent of FCL).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <vector>

#include "gmap/collision/gripper.hpp"

namespace gmap_test {

template <class S>
using Points = Eigen::Matrix<S, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Points at the voxel centres (k + 1/2)·r filling the box [lo, hi] (lo, hi multiples of r), so
/// that the voxelized scene is exactly that box.
template <class S>
Points<S> filled_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, double r) {
  const Eigen::Vector3i n = ((hi - lo) / r).array().round().cast<int>();
  Points<S> P(Eigen::Index(n.prod()), 3);
  Eigen::Index row = 0;
  for (int i = 0; i < n.x(); ++i)
    for (int j = 0; j < n.y(); ++j)
      for (int k = 0; k < n.z(); ++k)
        P.row(row++) = (lo + r * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5)).cast<S>().transpose();
  return P;
}

template <class S>
Points<S> stack(const Points<S>& A, const Points<S>& B) {
  Points<S> C(A.rows() + B.rows(), 3);
  C << A, B;
  return C;
}

/// An axis-aligned box [lo, hi].
struct Aabb {
  Eigen::Vector3d lo, hi;
};

/// Euclidean distance between two axis-aligned boxes (0 when they overlap or touch).
inline double aabb_distance(const Aabb& a, const Aabb& b) {
  Eigen::Vector3d gap;
  for (int c = 0; c < 3; ++c) gap(c) = std::max({0.0, b.lo(c) - a.hi(c), a.lo(c) - b.hi(c)});
  return gap.norm();
}

/// The gripper's boxes in the world for an axis-aligned pose (rotation a signed permutation).
template <class S>
std::vector<Aabb> gripper_boxes(const gmap::Gripper<S>& g,
                                const Eigen::Transform<S, 3, Eigen::Isometry>& T) {
  std::vector<Aabb> out;
  for (int i = 0; i < gmap::Gripper<S>::parts; ++i) {
    const Eigen::Isometry3d P = (T * g.part_pose(i)).template cast<double>();
    const Eigen::Vector3d half = (P.linear().cwiseAbs() * g.size(i).template cast<double>()) / 2;
    out.push_back({P.translation() - half, P.translation() + half});
  }
  return out;
}

/// Plain oracle: min distance between the gripper (axis-aligned pose) and a set of boxes.
template <class S>
double naive_distance(const gmap::Gripper<S>& g, const Eigen::Transform<S, 3, Eigen::Isometry>& T,
                      const std::vector<Aabb>& scene) {
  double d = 1e300;
  for (const Aabb& a : gripper_boxes(g, T))
    for (const Aabb& b : scene) d = std::min(d, aabb_distance(a, b));
  return d;
}

}  // namespace gmap_test
