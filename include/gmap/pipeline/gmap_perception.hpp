/// @file
/// gmap::GmapPerception: the learned perception policy of gmap::Pipeline — GMAP's Seg-Net
/// (eq. 7) segments the cloud and gives every point its features (eq. 5–6), Para-Net (eq. 9–10)
/// estimates the joint of the part κ the command selects.
/// Thread safety: an instance (and the policies and network it holds) is used by one thread at a
/// time; separate instances run concurrently (tests/concurrency/pipeline.cpp).
#pragma once

#include <filesystem>
#include <memory>
#include <utility>

#include "gmap/core/error.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap {

/// Seg-Net + Para-Net as a PerceptionPolicy. The network is shared (std::shared_ptr), so a
/// GmapAffordance built from the same policy reads the same features without running it again.
/// segment() must run before estimate_joint() on the same cloud (gmap::Pipeline does so).
/// \code
///   gmap::GmapPerception<float> perception("data/weights/gmap-tiny.safetensors");
///   gmap::Pipeline<float, gmap::GmapPerception<float>> pipeline(perception);
/// \endcode
template <class Scalar, class Backend = backend::Cpu>
class GmapPerception {
 public:
  using Network = model::Gmap<Scalar, Backend>;

  /// Loads a weights file (its gmap.config metadata gives the architecture).
  /// @throws gmap::runtime_error as model::Gmap::from_file
  explicit GmapPerception(const std::filesystem::path& weights)
      : net_(std::make_shared<Network>(Network::from_file(weights))) {}
  /// Uses an existing network (e.g. one being trained, or randomly initialised for a test).
  /// @throws gmap::invalid_argument for a null network
  explicit GmapPerception(std::shared_ptr<Network> net) : net_(std::move(net)) {
    if (!net_) detail::raise<invalid_argument>("GmapPerception", "the network is null");
  }

  /// Seg-Net on the cloud: instance labels, their classes ("door" for a revolute part, "drawer"
  /// for a prismatic part) and the #P × D point features.
  /// @throws gmap::invalid_argument as model::Gmap::segment (too few points, NaN)
  Segmentation<Scalar> segment(const PointCloud<Scalar>& cloud) {
    net_->train(false);
    last_ = std::make_shared<model::SegmentationOutput<Scalar>>(net_->segment(cloud));
    Segmentation<Scalar> s;
    s.part_label = last_->part_label;
    for (int c : last_->part_class) s.semantic.push_back(c == 2 ? "drawer" : "door");
    s.features = last_->features;
    return s;
  }

  /// Para-Net for instance κ of the last segment() (in the cloud's frame).
  /// @throws gmap::invalid_argument before segment(), for another cloud or κ outside [1, K]
  Joint<Scalar> estimate_joint(const PointCloud<Scalar>& cloud,
                               const Segmentation<Scalar>& segmentation, int kappa) {
    constexpr const char* fn = "GmapPerception::estimate_joint";
    if (!last_ || Eigen::Index(last_->part_label.size()) != cloud.rows() ||
        segmentation.part_label != last_->part_label)
      detail::raise<invalid_argument>(fn, "call segment() on this cloud first and pass its result");
    if (kappa < 1 || kappa > int(last_->part_class.size()))
      detail::raise<invalid_argument>(fn, "κ = ", kappa, " is outside [1, ",
                                      last_->part_class.size(), "]; pass an instance label");
    const int k[1] = {kappa};
    return net_->estimate_joints(*last_, k).front();
  }

  /// The shared network.
  std::shared_ptr<Network> network() const { return net_; }
  /// The last segment()'s full output (normalization frame included), or null.
  std::shared_ptr<const model::SegmentationOutput<Scalar>> last() const { return last_; }

 private:
  std::shared_ptr<Network> net_;
  std::shared_ptr<model::SegmentationOutput<Scalar>> last_;
};

}  // namespace gmap
