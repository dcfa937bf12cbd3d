/// @file
/// gmap::GmapAffordance: Afford-Net (eq. 14–17) as gmap::Pipeline's affordance policy — the
/// action proposal head gives gripper rotations at each point of the commanded part, the action
/// scoring head the success probability of each (point, rotation, action).
/// Thread safety: an instance (and the policies and network it holds) is used by one thread at a
/// time; separate instances run concurrently (tests/concurrency/pipeline.cpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <random>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/push_pull.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap {

/// Afford-Net as an AffordancePolicy, on the point features of the segmentation (a
/// GmapPerception's Segmentation::features). prepare() runs both heads once over every point
/// of part κ: `proposals` rotations per point (eq. 14, noise from `seed`) and their scores
/// (eq. 16, σ of the logit); propose() and score() then read those. A rotation score() is given
/// that is not one of the cached proposals (the pipeline's geometric grasp pose, or a proposal
/// after projection onto SO(3)) is scored by the head on the spot.
/// Rotations: columns are the gripper's x, y, z axes in the cloud's frame (z the approach), the
/// row-major 3×3 of Afford-Net's output.
template <class Scalar, class Backend = backend::Cpu>
class GmapAffordance {
 public:
  using Network = model::Gmap<Scalar, Backend>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
  using Matrix = RowMatrix<Scalar>;

  /// @param[in] net        the network (shared with the GmapPerception)
  /// @param[in] proposals  rotations per point, ≥ 1 (the paper trains with 100; a few suffice
  ///                       to plan, and each costs a head evaluation per part point)
  /// @param[in] seed       the proposal noise's seed
  /// @throws gmap::invalid_argument for a null network or proposals < 1
  explicit GmapAffordance(std::shared_ptr<Network> net, Eigen::Index proposals = 8,
                          std::uint64_t seed = 0)
      : net_(std::move(net)), n_(proposals), seed_(seed) {
    if (!net_ || n_ < 1)
      detail::raise<invalid_argument>("GmapAffordance", "need a network and proposals >= 1");
  }

  /// Runs AP and AS over the part's points (see the class comment).
  /// @throws gmap::invalid_argument when the segmentation has no features of the network's width
  void prepare(const PointCloud<Scalar>& cloud, const Segmentation<Scalar>& seg,
               const Joint<Scalar>&, int kappa, ContactMode action) {
    constexpr const char* fn = "GmapAffordance::prepare";
    const Eigen::Index d = net_->config().feature_dim();
    if (seg.features.rows() != cloud.rows() || seg.features.cols() != d)
      detail::raise<invalid_argument>(fn, "the segmentation has ", seg.features.rows(), "x",
                                      seg.features.cols(), " features, expected ", cloud.rows(),
                                      "x", d,
                                      "; segment with a GmapPerception of the same network");
    row_.assign(std::size_t(cloud.rows()), -1);
    std::vector<Eigen::Index> pts;
    for (Eigen::Index i = 0; i < cloud.rows(); ++i)
      if (seg.part_label[std::size_t(i)] == kappa) {
        row_[std::size_t(i)] = Eigen::Index(pts.size());
        pts.push_back(i);
      }
    action_ = action;
    const Eigen::Index b = Eigen::Index(pts.size());
    if (b == 0) return;
    Matrix Fp(b, d);
    for (Eigen::Index i = 0; i < b; ++i) Fp.row(i) = seg.features.row(pts[std::size_t(i)]);
    std::mt19937_64 rng(seed_);
    const Matrix z = net_->afford().sample_noise(b * n_, rng);
    const std::vector<int> a(static_cast<std::size_t>(b), static_cast<int>(action));
    R_ = net_->afford().propose(Fp, z, a, pc_);  // eq. 14
    Matrix Fr(b * n_, d);
    for (Eigen::Index i = 0; i < b; ++i) Fr.middleRows(i * n_, n_) = Fp.row(i).replicate(n_, 1);
    const std::vector<int> ar(static_cast<std::size_t>(b * n_), static_cast<int>(action));
    const Matrix& logit = net_->afford().score(Fr, R_, ar, sc_);  // eq. 16
    score_ = logit;
    Fp_ = std::move(Fp);
  }

  /// The cached proposals of a part point.
  /// @throws gmap::invalid_argument before prepare() or for a point outside part κ
  std::vector<Mat3> propose(const PointCloud<Scalar>&, const Segmentation<Scalar>&,
                            const Joint<Scalar>&, Eigen::Index point, ContactMode) const {
    const Eigen::Index r = row("GmapAffordance::propose", point);
    std::vector<Mat3> out;
    for (Eigen::Index j = 0; j < n_; ++j) out.push_back(rotation(R_.row(r * n_ + j)));
    return out;
  }

  /// σ(θ_AS(F_p, R, aᵗ)) (eq. 16): the cached score when R is (within 1e-3) one of the point's
  /// proposals, else evaluated now.
  Scalar score(const PointCloud<Scalar>&, const Segmentation<Scalar>&, const Joint<Scalar>&,
               Eigen::Index point, const Mat3& R, ContactMode action) {
    using std::exp;
    const Eigen::Index r = row("GmapAffordance::score", point);
    if (action == action_)
      for (Eigen::Index j = 0; j < n_; ++j)
        if ((rotation(R_.row(r * n_ + j)) - R).cwiseAbs().maxCoeff() < Scalar(1e-3))
          return sigmoid(score_(r * n_ + j, 0));
    Matrix R9(1, 9);
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) R9(0, 3 * a + c) = R(a, c);
    const int act[1] = {int(action)};
    const Matrix& logit = net_->afford().score(Fp_.row(r), R9, act, one_);
    return sigmoid(logit(0, 0));
  }

 private:
  static Scalar sigmoid(Scalar x) {
    using std::exp;
    return x >= Scalar(0) ? Scalar(1) / (Scalar(1) + exp(-x)) : exp(x) / (Scalar(1) + exp(x));
  }
  template <class Row>
  static Mat3 rotation(const Row& r9) {
    Mat3 R;
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) R(a, c) = r9(3 * a + c);
    return R;
  }
  Eigen::Index row(const char* fn, Eigen::Index point) const {
    if (point < 0 || point >= Eigen::Index(row_.size()) || row_[std::size_t(point)] < 0)
      detail::raise<invalid_argument>(fn, "point ", point,
                                      " is not a point of the part given to prepare(); call "
                                      "prepare() first (gmap::Pipeline does)");
    return row_[std::size_t(point)];
  }

  std::shared_ptr<Network> net_;
  Eigen::Index n_;
  std::uint64_t seed_;
  ContactMode action_ = ContactMode::pull;
  std::vector<Eigen::Index> row_;
  Matrix R_, score_, Fp_;
  typename model::AffordNet<Scalar, Backend>::ProposalCache pc_;
  typename model::AffordNet<Scalar, Backend>::ScoreCache sc_, one_;
};

}  // namespace gmap
