/// @file
/// What GMAP's perception produces for one cloud, in the paper's two steps: Seg-Net's
/// segmentation (eq. 7, with the point features F the later heads read) and Para-Net's joint of
/// one selected part κ (eq. 9–10). The SegmentationPolicy, JointEstimationPolicy and
/// PerceptionPolicy concepts that gmap::Pipeline calls (the trained networks, the renderer's ground
/// truth or a user's own estimator), and Perception, every part's joint at once (perceive()).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <concepts>
#include <string>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/kinematics/joint.hpp"

namespace gmap {

/// A cloud of #P points, one per row, in the frame the plan is wanted in (e.g. the camera's).
template <class Scalar>
using PointCloud = Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Seg-Net's output for one cloud (eq. 7): which instance every point belongs to, and the point
/// features F that Para-Net (eq. 9) and Afford-Net (eq. 14, 16) read.
///
/// The number of instances K is `semantic.size()`; labels run over [0, K].
/// \code
///   gmap::Segmentation<double> seg;
///   seg.part_label = {0, 0, 1, 1, 2};   // #P labels: 0 static, k ≥ 1 instance k
///   seg.semantic = {"door", ""};        // K = 2 instances; "" when the policy has no class
///   // seg.features: #P × D (a network's F), or #P × 0 for a non-learned policy
/// \endcode
template <class Scalar>
struct Segmentation {
  /// #P labels: 0 for static (immovable) points, k ≥ 1 for points of instance k (eq. 7).
  std::vector<int> part_label;
  /// K entries: the class of instance k at k − 1 ("door", "drawer", ...; may be empty strings).
  /// Its size is the number of instances, including ones without points in this cloud.
  std::vector<std::string> semantic;
  /// #P × D point features (PFE's F, eq. 5–6), row i for point i; 0 columns (and 0 or #P rows)
  /// when the policy has none.
  RowMatrix<Scalar> features;

  /// The number of instances K (labels 1..K).
  int instances() const { return int(semantic.size()); }
};

/// One movable part as perceived: its label in Perception::part_label and its joint.
template <class Scalar>
struct PerceivedPart {
  std::string semantic;  ///< e.g. "door", "drawer" (may be empty)
  Joint<Scalar> joint;   ///< ρ, o, u, s and the range L, in the cloud's frame (eq. 10)
};

/// Perception of one cloud: the segmentation's labels and every part's joint.
template <class Scalar>
struct Perception {
  /// #P labels: 0 for static (immovable) points, k ≥ 1 for points of parts[k − 1] (eq. 7).
  std::vector<int> part_label;
  /// The movable parts, part k − 1 carrying label k.
  std::vector<PerceivedPart<Scalar>> parts;
};

/// A segmentation policy (Seg-Net, eq. 7): `segment(cloud)` labels every point of the cloud.
/// \code
///   struct MySegmenter {
///     gmap::Segmentation<double> segment(const gmap::PointCloud<double>& cloud);
///   };
/// \endcode
template <class P, class Scalar>
concept SegmentationPolicy = requires(P& p, const PointCloud<Scalar>& cloud) {
  { p.segment(cloud) } -> std::convertible_to<Segmentation<Scalar>>;
};

/// A joint-estimation policy (Para-Net, eq. 9–10): `estimate_joint(cloud, segmentation, kappa)`
/// returns the joint of instance κ = kappa (1 ≤ κ ≤ segmentation.instances()), from the cloud
/// and the segmentation that segment() returned for it (its labels γ select the part, eq. 9, and
/// its features F feed the heads). The axis need not be unit (the pipeline normalizes it).
/// \code
///   struct MyJoints {
///     gmap::Joint<double> estimate_joint(const gmap::PointCloud<double>& cloud,
///                                        const gmap::Segmentation<double>& segmentation,
///                                        int kappa);
///   };
/// \endcode
template <class P, class Scalar>
concept JointEstimationPolicy = requires(P& p, const PointCloud<Scalar>& cloud,
                                         const Segmentation<Scalar>& segmentation, int kappa) {
  { p.estimate_joint(cloud, segmentation, kappa) } -> std::convertible_to<Joint<Scalar>>;
};

/// A perception policy: a type that both segments and estimates joints, what gmap::Pipeline
/// needs (GroundTruthPerception is one; the trained Seg-Net + Para-Net another).
/// \code
///   struct MyPerception {
///     gmap::Segmentation<double> segment(const gmap::PointCloud<double>& cloud);
///     gmap::Joint<double> estimate_joint(const gmap::PointCloud<double>& cloud,
///                                        const gmap::Segmentation<double>& segmentation,
///                                        int kappa);
///   };
/// \endcode
template <class P, class Scalar>
concept PerceptionPolicy = SegmentationPolicy<P, Scalar> && JointEstimationPolicy<P, Scalar>;

/// Checks a segmentation against its cloud: one label per point, each in [0, K] with K =
/// semantic.size(), and features with #P rows (or none).
/// @param[in] fn  the calling function's name, for the message
/// @throws gmap::invalid_argument naming the first problem and how to fix it
template <class Scalar>
void validate(const Segmentation<Scalar>& s, Eigen::Index points, const char* fn) {
  if (Eigen::Index(s.part_label.size()) != points)
    detail::raise<invalid_argument>(
        fn, "the segmentation labels ", s.part_label.size(), " points but the cloud has ", points,
        "; the policy must label every point of the cloud it was given");
  const int k = s.instances();
  for (std::size_t i = 0; i < s.part_label.size(); ++i)
    if (s.part_label[i] < 0 || s.part_label[i] > k)
      detail::raise<invalid_argument>(fn, "point ", i, " has part label ", s.part_label[i],
                                      " but the segmentation has ", k,
                                      " instances (semantic.size()); use 0 for static points and "
                                      "k for instance k, with one semantic entry (\"\" if none) "
                                      "per instance");
  if (s.features.cols() > 0 && s.features.rows() != points)
    detail::raise<invalid_argument>(fn, "the segmentation has ", s.features.rows(),
                                    " feature rows for ", points,
                                    " points; give one feature row per point (or 0 columns)");
}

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

namespace detail {

/// perceive() with the segmentation kept (gmap::Pipeline needs its features) and `fn` in the
/// messages.
template <class Scalar, class P>
Perception<Scalar> perceive_parts(P& policy, const PointCloud<Scalar>& cloud,
                                  Segmentation<Scalar>& segmentation, const char* fn) {
  segmentation = policy.segment(cloud);
  validate(segmentation, cloud.rows(), fn);
  Perception<Scalar> p;
  p.part_label = segmentation.part_label;
  p.parts.reserve(segmentation.semantic.size());
  for (int kappa = 1; kappa <= segmentation.instances(); ++kappa) {
    p.parts.push_back({segmentation.semantic[std::size_t(kappa - 1)],
                       Joint<Scalar>(policy.estimate_joint(cloud, segmentation, kappa))});
    p.parts.back().joint.validate(fn);
  }
  return p;
}

}  // namespace detail

/// Perceives every part of a cloud: `segment(cloud)`, then `estimate_joint(cloud, segmentation,
/// κ)` once for each instance κ = 1..K, in order (the demo's printout, tests, visualization).
/// \code
///   MyPerception policy;
///   const gmap::Perception<double> p = gmap::perceive(policy, cloud);
///   for (const auto& part : p.parts) print(part.semantic, part.joint);
/// \endcode
/// @param[in,out] policy  a PerceptionPolicy (non-const: a policy may count or cache)
/// @param[in]     cloud   #P by 3 points
/// @return the labels and the K parts (axes normalized)
/// @throws gmap::invalid_argument for a segmentation that does not fit the cloud (see
///         validate(Segmentation)) or an invalid joint (Joint::validate), and whatever the policy
///         throws
template <class Scalar, class P>
requires PerceptionPolicy<P, Scalar> Perception<Scalar> perceive(P& policy,
                                                                 const PointCloud<Scalar>& cloud) {
  Segmentation<Scalar> segmentation;
  return detail::perceive_parts(policy, cloud, segmentation, "perceive");
}

}  // namespace gmap
