/// @file
/// gmap::model::AffordNet: GMAP's affordance heads (paper Fig. 2(f), eq. 14–17): the action
/// proposal (AP) maps a point's feature, Gaussian noise z and the action aᵗ to a gripper
/// rotation through the continuous 6D representation; the action scoring (AS) maps the feature,
/// a rotation and aᵗ to the logit of success.
#pragma once

#include <Eigen/Core>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/model/config.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/mlp.hpp"
#include "gmap/nn/rotation_6d.hpp"

namespace gmap::model {

/// Afford-Net (eq. 14, 16):
///   eq. 14:  R_z = Γ(θ_AP([F_p | z | aᵗ]))      B·n × 9, z ~ 𝒩(0, I) of Config::noise_dim
///   eq. 16:  a_s = θ_AS([F_p | vec(R) | aᵗ])     B × 1 (a logit; σ gives the success probability)
/// with Γ the Gram–Schmidt map from 6D to SO(3) (Zhou et al. 2019) and θ an Mlp each. Rotations
/// are row-major 3×3 in the cloud's frame (normalization does not rotate), as loss::min_of_n.
/// Trained with Min-of-N over n proposals (eq. 15) and BCE (eq. 17).
/// Parameters: `proposal.*` (in D + noise_dim + 1) and `score.*` (in D + 10).
template <class Scalar, class Backend = backend::Cpu>
class AffordNet {
 public:
  using Matrix = RowMatrix<Scalar>;
  using Head = nn::Mlp<Scalar, Backend>;
  struct ProposalCache {
    Matrix input;  ///< B·n × (D + noise_dim + 1)
    typename Head::Cache head;
    typename nn::Rotation6d<Scalar, Backend>::Cache rot;
    Eigen::Index per_point = 0;
    Matrix dFp;
  };
  struct ScoreCache {
    Matrix input;  ///< B × (D + 10)
    typename Head::Cache head;
    Matrix dFp;
  };

  explicit AffordNet(const Config& c)
      : d_(c.feature_dim()),
        noise_(c.noise_dim),
        proposal_(c.feature_dim() + c.noise_dim + 1, c.head_hidden, 6),
        score_(c.feature_dim() + 10, c.head_hidden, 1) {
    set_prefix("");
  }
  void set_prefix(const std::string& prefix) {
    proposal_.set_prefix(prefix + "proposal.");
    score_.set_prefix(prefix + "score.");
  }

  /// n standard-normal noise rows per point, (B·n) × noise_dim, from `rng`.
  Matrix sample_noise(Eigen::Index rows, std::mt19937_64& rng) const {
    std::normal_distribution<double> g(0.0, 1.0);
    Matrix z(rows, noise_);
    for (Eigen::Index i = 0; i < z.size(); ++i) z.data()[i] = Scalar(g(rng));
    return z;
  }

  /// Eq. 14: n rotation proposals per point.
  /// @param[in] Fp      B × D features of the points
  /// @param[in] z       (B·n) × noise_dim noise (sample_noise), row b·n + j for point b
  /// @param[in] action  B actions aᵗ (0 push, 1 pull)
  /// @return (B·n) × 9 rotations (reference into the cache)
  /// @throws gmap::invalid_argument for mismatched shapes or an action outside {0, 1}
  template <class DerivedF, class DerivedZ>
  const Matrix& propose(const Eigen::MatrixBase<DerivedF>& Fp, const Eigen::MatrixBase<DerivedZ>& z,
                        std::span<const int> action, ProposalCache& cache) const {
    constexpr const char* fn = "AffordNet::propose";
    const Eigen::Index b = Fp.rows();
    check(fn, Fp, action);
    if (z.cols() != noise_ || b == 0 || z.rows() % b != 0 || z.rows() == 0)
      detail::raise<invalid_argument>(fn, "z is ", z.rows(), "x", z.cols(), ", expected (B·n) x ",
                                      noise_, " for B = ", b, " points");
    const Eigen::Index n = z.rows() / b;
    cache.per_point = n;
    detail::ensure_shape(cache.input, b * n, d_ + noise_ + 1);
    for (Eigen::Index i = 0; i < b; ++i)
      for (Eigen::Index j = 0; j < n; ++j) {
        auto r = cache.input.row(i * n + j);
        r.head(d_) = Fp.row(i).template cast<Scalar>();
        r.segment(d_, noise_) = z.row(i * n + j).template cast<Scalar>();
        r(d_ + noise_) = Scalar(action[std::size_t(i)]);
      }
    // eq. 14: R_z = Γ(θ_AP(F, z, aᵗ))
    return rot_.forward(proposal_.forward(cache.input, cache.head), cache.rot);
  }
  /// Backward of propose; ACCUMULATES θ_AP's gradients.
  /// @param[in] dR (B·n) × 9  @return dF_p, B × D (reference into the cache)
  const Matrix& propose_backward(const Matrix& dR, ProposalCache& cache) {
    if (cache.per_point == 0)
      detail::raise<invalid_argument>("AffordNet::propose_backward", "call propose first");
    const Matrix& din = proposal_.backward(rot_.backward(dR, cache.rot), cache.head);
    const Eigen::Index n = cache.per_point, b = din.rows() / n;
    detail::ensure_shape(cache.dFp, b, d_);
    // forward was: input row b·n + j = [F_p,b | z | a]
    for (Eigen::Index i = 0; i < b; ++i)
      cache.dFp.row(i) = din.block(i * n, 0, n, d_).colwise().sum();
    return cache.dFp;
  }

  /// Eq. 16: the success logit of acting at each point with rotation R.
  /// @param[in] Fp B × D  @param[in] R B × 9 (row-major rotations)  @param[in] action B in {0,1}
  /// @return B × 1 logits (reference into the cache)
  template <class DerivedF, class DerivedR>
  const Matrix& score(const Eigen::MatrixBase<DerivedF>& Fp, const Eigen::MatrixBase<DerivedR>& R,
                      std::span<const int> action, ScoreCache& cache) const {
    constexpr const char* fn = "AffordNet::score";
    check(fn, Fp, action);
    if (R.rows() != Fp.rows() || R.cols() != 9)
      detail::raise<invalid_argument>(fn, "R is ", R.rows(), "x", R.cols(), ", expected ",
                                      Fp.rows(), "x9 (one row-major rotation per point)");
    const Eigen::Index b = Fp.rows();
    detail::ensure_shape(cache.input, b, d_ + 10);
    cache.input.leftCols(d_) = Fp.template cast<Scalar>();
    cache.input.middleCols(d_, 9) = R.template cast<Scalar>();
    for (Eigen::Index i = 0; i < b; ++i) cache.input(i, d_ + 9) = Scalar(action[std::size_t(i)]);
    return score_.forward(cache.input, cache.head);  // eq. 16
  }
  /// Backward of score; ACCUMULATES θ_AS's gradients.
  /// @param[in] dlogit B × 1  @return dF_p, B × D (reference into the cache)
  const Matrix& score_backward(const Matrix& dlogit, ScoreCache& cache) {
    if (cache.input.rows() == 0)
      detail::raise<invalid_argument>("AffordNet::score_backward", "call score first");
    const Matrix& din = score_.backward(dlogit, cache.head);
    cache.dFp = din.leftCols(d_);
    return cache.dFp;
  }

  void zero_grad() {
    proposal_.zero_grad();
    score_.zero_grad();
  }
  std::vector<nn::Parameter<Scalar>> parameters() {
    auto p = proposal_.parameters();
    detail::append(p, score_.parameters());
    return p;
  }
  Eigen::Index noise_dim() const { return noise_; }

 private:
  template <class DerivedF>
  void check(const char* fn, const Eigen::MatrixBase<DerivedF>& Fp,
             std::span<const int> action) const {
    if (Fp.cols() != d_)
      detail::raise<invalid_argument>(fn, "features have ", Fp.cols(),
                                      " columns, expected D = ", d_);
    if (Eigen::Index(action.size()) != Fp.rows())
      detail::raise<invalid_argument>(fn, "got ", action.size(), " actions for ", Fp.rows(),
                                      " points; pass one aᵗ per point");
    for (int a : action)
      if (a != 0 && a != 1)
        detail::raise<invalid_argument>(fn, "action ", a, " is not 0 (push) or 1 (pull)");
  }

  Eigen::Index d_, noise_;
  Head proposal_, score_;
  nn::Rotation6d<Scalar, Backend> rot_;
};

}  // namespace gmap::model
