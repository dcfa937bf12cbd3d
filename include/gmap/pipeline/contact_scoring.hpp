/// @file
/// Contact scoring for gmap::Pipeline: the ContactScorer concept (Afford-Net's action score, eq.
/// 16, is one) and LeverageScore, the geometric stand-in used until a trained model ships.
#pragma once

#include <Eigen/Core>
#include <concepts>
#include <vector>

#include "gmap/kinematics/joint.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap {

/// A contact scorer: `score(part_points, joint, s_target)` returns one finite score per point of
/// the commanded part (higher is better).
/// \code
///   struct MyScorer {
///     std::vector<double> score(const gmap::PointCloud<double>& part,
///                               const gmap::Joint<double>& joint, double s_target) const;
///   };
/// \endcode
template <class S, class Scalar>
concept ContactScorer = requires(const S& s, const PointCloud<Scalar>& part,
                                 const Joint<Scalar>& joint, Scalar s_target) {
  { s.score(part, joint, s_target) } -> std::convertible_to<std::vector<Scalar>>;
};

/// Geometric contact score. Revolute: the distance from the hinge axis (the longest lever needs
/// the least force and moves the most, where people grasp a door). Prismatic: how far the point
/// lies along the pulling direction o from the part's centroid, minus half its distance from the
/// line through the centroid along o (the front face, near its middle).
template <class Scalar>
struct LeverageScore {
  /// @param[in] part   #K by 3 points of the part
  /// @param[in] joint  its joint (unit axis)
  /// @return #K scores
  std::vector<Scalar> score(const PointCloud<Scalar>& part, const Joint<Scalar>& joint,
                            Scalar /*s_target*/) const {
    using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
    std::vector<Scalar> s(std::size_t(part.rows()));
    const Vec3 c = part.rows() > 0 ? Vec3(part.colwise().mean().transpose()) : Vec3::Zero();
    const Vec3& o = joint.axis;
    for (Eigen::Index r = 0; r < part.rows(); ++r) {
      const Vec3 p = part.row(r).transpose();
      if (joint.type == JointType::revolute) {
        const Vec3 d = p - joint.origin;
        s[std::size_t(r)] = (d - d.dot(o) * o).norm();
      } else {
        const Vec3 d = p - c;
        s[std::size_t(r)] = d.dot(o) - Scalar(0.5) * (d - d.dot(o) * o).norm();
      }
    }
    return s;
  }
};

}  // namespace gmap
