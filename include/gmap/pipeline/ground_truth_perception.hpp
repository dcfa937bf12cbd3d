/// @file
/// gmap::GroundTruthPerception: a PerceptionPolicy that returns a rendered sample's true labels
/// and joints — what the demo and tests use until trained GMAP weights ship, and the upper bound a
/// learned perception is measured against.
/// Thread safety: an instance (and the policies and network it holds) is used by one thread at a
/// time; separate instances run concurrently (tests/concurrency/pipeline.cpp).
#pragma once

#include <utility>

#include "gmap/core/error.hpp"
#include "gmap/pipeline/perception.hpp"
#include "gmap/scene/point_cloud_sample.hpp"

namespace gmap {

/// Perceives a scene::PointCloudSample by reading its ground truth (seg_label, parts).
/// segment() returns the true labels and semantic classes with no features (0 columns);
/// estimate_joint(κ) the true joint of instance κ. Every part of the sample is an instance, also
/// those the camera does not see.
/// Lifetime: keeps a copy of the labels and joints, not a reference to the sample.
/// \code
///   gmap::GroundTruthPerception<double> truth(sample);   // sample from render_point_cloud
///   gmap::Pipeline<double, gmap::GroundTruthPerception<double>> pipeline{truth};
/// \endcode
template <class Scalar>
class GroundTruthPerception {
 public:
  /// @param[in] sample  a rendered sample (render_point_cloud): labels and joints in the camera
  ///                    frame, the frame its points are in
  explicit GroundTruthPerception(const scene::PointCloudSample<Scalar>& sample) {
    segmentation_.part_label = sample.seg_label;
    for (const auto& g : sample.parts) {
      segmentation_.semantic.push_back(g.semantic);
      joints_.push_back(g.params);
    }
    points_ = sample.points.rows();
    segmentation_.features.resize(points_, 0);
  }

  /// The sample's labels and semantic classes; features with 0 columns.
  /// @param[in] cloud  the sample's points (only their number is checked)
  /// @throws gmap::invalid_argument if the cloud is not the sample's (another number of points)
  Segmentation<Scalar> segment(const PointCloud<Scalar>& cloud) const {
    check(cloud, "GroundTruthPerception::segment");
    return segmentation_;
  }

  /// The true joint of instance κ (the sample's parts[κ − 1]); the segmentation is not read.
  /// @param[in] cloud  the sample's points (only their number is checked)
  /// @param[in] kappa  instance label, 1 ≤ κ ≤ number of parts
  /// @throws gmap::invalid_argument for another cloud or κ out of range
  Joint<Scalar> estimate_joint(const PointCloud<Scalar>& cloud,
                               const Segmentation<Scalar>& /*segmentation*/, int kappa) const {
    constexpr const char* fn = "GroundTruthPerception::estimate_joint";
    check(cloud, fn);
    if (kappa < 1 || kappa > int(joints_.size()))
      detail::raise<invalid_argument>(fn, "kappa = ", kappa, " is outside [1, ", joints_.size(),
                                      "]; pass an instance label k ≥ 1 of the segmentation (0 "
                                      "is the static part, which has no joint)");
    return joints_[std::size_t(kappa - 1)];
  }

 private:
  void check(const PointCloud<Scalar>& cloud, const char* fn) const {
    if (cloud.rows() != points_)
      detail::raise<invalid_argument>(fn, "the cloud has ", cloud.rows(),
                                      " points but the sample had ", points_,
                                      "; pass the sample's own points");
  }

  Segmentation<Scalar> segmentation_;
  std::vector<Joint<Scalar>> joints_;
  Eigen::Index points_ = 0;
};

}  // namespace gmap
