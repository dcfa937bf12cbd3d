/// @file
/// gmap::GroundTruthPerception: a PerceptionPolicy that returns a rendered sample's true labels
/// and joints — what the demo and tests use until trained GMAP weights ship, and the upper bound a
/// learned perception is measured against.
#pragma once

#include <utility>

#include "gmap/core/error.hpp"
#include "gmap/pipeline/perception.hpp"
#include "gmap/scene/point_cloud_sample.hpp"

namespace gmap {

/// Perceives a scene::PointCloudSample by reading its ground truth (seg_label, parts).
/// Lifetime: keeps a copy of the labels and joints, not a reference to the sample.
template <class Scalar>
class GroundTruthPerception {
 public:
  /// @param[in] sample  a rendered sample (render_point_cloud): labels and joints in the camera
  ///                    frame, the frame its points are in
  explicit GroundTruthPerception(const scene::PointCloudSample<Scalar>& sample) {
    truth_.part_label = sample.seg_label;
    for (const auto& g : sample.parts) truth_.parts.push_back({g.semantic, g.params});
    points_ = sample.points.rows();
  }
  /// @param[in] cloud  the sample's points (only their number is checked)
  /// @throws gmap::invalid_argument if the cloud is not the sample's (another number of points)
  Perception<Scalar> perceive(const PointCloud<Scalar>& cloud) const {
    if (cloud.rows() != points_)
      detail::raise<invalid_argument>("GroundTruthPerception::perceive", "the cloud has ",
                                      cloud.rows(), " points but the sample had ", points_,
                                      "; pass the sample's own points");
    return truth_;
  }

 private:
  Perception<Scalar> truth_;
  Eigen::Index points_ = 0;
};

}  // namespace gmap
