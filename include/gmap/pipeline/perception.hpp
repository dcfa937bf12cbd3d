/// @file
/// What GMAP's perception produces for one cloud (Seg-Net's labels, eq. 7, and Para-Net's joint
/// parameters, eq. 10, per movable part), and the PerceptionPolicy concept that gmap::Pipeline
/// calls: the trained networks, the renderer's ground truth or a user's own estimator.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <concepts>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/joint.hpp"

namespace gmap {

/// A cloud of #P points, one per row, in the frame the plan is wanted in (e.g. the camera's).
template <class Scalar>
using PointCloud = Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// One movable part as perceived: its label in Perception::part_label and its joint.
template <class Scalar>
struct PerceivedPart {
  std::string semantic;  ///< e.g. "door", "drawer" (may be empty)
  Joint<Scalar> joint;   ///< ρ, o, u, s and the range L, in the cloud's frame (eq. 10)
};

/// Perception of one cloud.
template <class Scalar>
struct Perception {
  /// #P labels: 0 for static (immovable) points, k ≥ 1 for points of parts[k − 1] (eq. 7).
  std::vector<int> part_label;
  /// The movable parts, part k − 1 carrying label k.
  std::vector<PerceivedPart<Scalar>> parts;
};

/// A perception policy: anything with `perceive(cloud)` returning a Perception of that cloud.
/// \code
///   struct MyPerception {
///     gmap::Perception<double> perceive(const gmap::PointCloud<double>& cloud);
///   };
/// \endcode
template <class P, class Scalar>
concept PerceptionPolicy = requires(P& p, const PointCloud<Scalar>& cloud) {
  { p.perceive(cloud) } -> std::convertible_to<Perception<Scalar>>;
};

/// Checks a perception's labels against its cloud: one label per point, each in [0, #parts].
/// @param[in] fn  the calling function's name, for the message
/// @throws gmap::invalid_argument naming the first problem
template <class Scalar>
void validate_labels(const Perception<Scalar>& p, Eigen::Index points, const char* fn) {
  if (Eigen::Index(p.part_label.size()) != points)
    detail::raise<invalid_argument>(
        fn, "the perception labels ", p.part_label.size(), " points but the cloud has ", points,
        "; the policy must label every point of the cloud it was given");
  for (std::size_t i = 0; i < p.part_label.size(); ++i)
    if (p.part_label[i] < 0 || p.part_label[i] > int(p.parts.size()))
      detail::raise<invalid_argument>(fn, "point ", i, " has part label ", p.part_label[i],
                                      " but there are ", p.parts.size(),
                                      " parts; use 0 for static points and k for parts[k − 1]");
}

/// validate_labels, then every joint (Joint::validate: a non-zero finite axis, which it
/// normalizes in place, a finite origin, a state in [0, 1] and a positive range).
/// @throws gmap::invalid_argument naming the first problem
template <class Scalar>
void validate(Perception<Scalar>& p, Eigen::Index points, const char* fn) {
  validate_labels(p, points, fn);
  for (auto& part : p.parts) part.joint.validate(fn);
}

}  // namespace gmap
