/// @file
/// gmap::model::Pfe: GMAP's point-wise feature extractor (paper Fig. 2(b), eq. 5–6): each
/// scale's output tokens propagated to the dense points Y (PointNet++ 3-NN interpolation),
/// concatenated, the (max + average) pool of the result broadcast to every point and
/// concatenated in front, then pointwise convolutions (Linear + BatchNorm + ReLU) down to D.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/model/config.hpp"
#include "gmap/nn/batch_norm.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/max_pool.hpp"
#include "gmap/nn/mean_pool.hpp"
#include "gmap/nn/propagation.hpp"
#include "gmap/nn/relu.hpp"

namespace gmap::model {

/// PFE (eq. 5–6) for N' query points Y and n scales of tokens T̂ᵢ at centres Cᵢ:
///   eq. 5:  f = ⊕ᵢ 𝒫(Y; Cᵢ, T̂ᵢ)                      N' × Σdᵢ   (3-NN, weights 1/(d² + ε))
///   eq. 6:  g = M(f) + A(f)                             1 × Σdᵢ    (max and mean over points)
///           h = [g broadcast | f]                       N' × 2Σdᵢ
///           F = θ_conv(h)                               N' × D
/// with θ_conv = (Linear, BatchNorm1d, ReLU) per entry of Config::pfe_dims, like Point-MAE's
/// segmentation head's convs. Positions are not differentiated.
/// Parameter names (after the owner's prefix, e.g. "pfe."): `convs.{j}.0.*` (Linear),
/// `convs.{j}.1.*` (BatchNorm1d).
template <class Scalar, class Backend = backend::Cpu>
class Pfe {
 public:
  using Matrix = RowMatrix<Scalar>;
  using Lin = nn::Linear<Scalar, Backend>;
  using BN = nn::BatchNorm1d<Scalar, Backend>;
  using Prop = nn::FeaturePropagation<Scalar, Backend>;

  /// One conv layer's caches.
  struct ConvCache {
    typename Lin::Cache lin;
    typename BN::Cache bn;
    typename nn::ReLU<Scalar, Backend>::Cache relu;
  };
  /// Everything one forward keeps.
  struct Cache {
    std::vector<typename Prop::Cache> props;  ///< per scale
    Matrix f;                                 ///< N' × Σdᵢ (eq. 5)
    typename nn::MaxPool<Scalar, Backend>::Cache max;
    typename nn::MeanPool<Scalar, Backend>::Cache mean;
    std::vector<ConvCache> convs;
    Matrix df, dg;
    const Matrix* out = nullptr;  ///< F, N' × D
  };

  /// @throws gmap::invalid_argument for a bad config
  explicit Pfe(const Config& c) : config_(c) {
    c.validate("Pfe");
    Eigen::Index in = 2 * c.propagated_dim();
    for (auto d : c.pfe_dims) {
      lins_.emplace_back(in, d);
      bns_.emplace_back(d);
      if (c.cloud_norm) bns_.back().eval_statistics(nn::NormStatistics::batch);
      in = d;
    }
    set_prefix("");
  }
  /// Sets the names used by parameters() (e.g. "pfe.").
  void set_prefix(const std::string& prefix) {
    for (std::size_t j = 0; j < lins_.size(); ++j) {
      lins_[j].set_prefix(prefix + "convs." + std::to_string(j) + ".0.");
      bns_[j].set_prefix(prefix + "convs." + std::to_string(j) + ".1.");
    }
  }
  /// Training (BatchNorm batch statistics) or evaluation mode.
  void train(bool on = true) {
    for (auto& b : bns_) b.train(on);
  }

  /// The forward pass (eq. 5–6).
  /// @param[in] Y        N' × 3 query points (normalized frame)
  /// @param[in] centers  Cᵢ, mᵢ × 3 per scale
  /// @param[in] tokens   T̂ᵢ, mᵢ × dᵢ per scale
  /// @return F, N' × D (reference into the cache)
  /// @throws gmap::invalid_argument for mismatched scales, widths or too few centres (< 3)
  template <class DerivedY>
  const Matrix& forward(const Eigen::MatrixBase<DerivedY>& Y,
                        const std::vector<const Matrix*>& centers,
                        const std::vector<const Matrix*>& tokens, Cache& cache) {
    constexpr const char* fn = "Pfe::forward";
    const std::size_t n = config_.scales.size();
    if (centers.size() != n || tokens.size() != n)
      detail::raise<invalid_argument>(fn, "expected ", n, " scales of centres and tokens");
    const Eigen::Index np = Y.rows(), sd = config_.propagated_dim();
    cache.props.resize(n);
    // eq. 5: f = ⊕ᵢ 𝒫(T̂ᵢ), written straight into the right half of θ_conv's first input
    cache.convs.resize(lins_.size());
    Matrix& h = cache.convs[0].lin.x;
    detail::ensure_shape(h, np, 2 * sd);
    detail::ensure_shape(cache.f, np, sd);
    Eigen::Index off = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index d = config_.scales[i].dim;
      if (tokens[i]->cols() != d || tokens[i]->rows() != centers[i]->rows())
        detail::raise<invalid_argument>(fn, "scale ", i, " has ", tokens[i]->rows(), "x",
                                        tokens[i]->cols(), " tokens for ", centers[i]->rows(),
                                        " centres; expected width ", d);
      const Eigen::Index k = std::min<Eigen::Index>(3, centers[i]->rows());
      const Matrix& fi = prop_.forward(Y, *centers[i], *tokens[i], k, cache.props[i]);
      cache.f.middleCols(off, d) = fi;
      off += d;
    }
    // eq. 6: h = (M(f) + A(f)) ⊕ f
    const Matrix& mx = max_.forward(cache.f, cache.max);
    const Matrix& av = mean_.forward(cache.f, cache.mean);
    // Row by row: replicate() of the sum would evaluate it into a heap temporary per call.
    for (Eigen::Index i = 0; i < np; ++i) h.row(i).head(sd) = mx + av;
    h.rightCols(sd) = cache.f;
    // F = θ_conv(h)
    const Matrix* x = &lins_[0].forward_cached(cache.convs[0].lin);
    for (std::size_t j = 0; j < lins_.size(); ++j) {
      if (j > 0) x = &lins_[j].forward(*x, cache.convs[j].lin);
      x = &relu_.forward(bns_[j].forward(*x, cache.convs[j].bn), cache.convs[j].relu);
    }
    cache.out = x;
    return *x;
  }

  /// Backward; ACCUMULATES the conv parameters' gradients and writes ∂L/∂T̂ᵢ.
  /// @param[in]  dF       N' × D
  /// @param[out] dtokens  resized to the scales, mᵢ × dᵢ each (overwritten)
  /// @throws gmap::invalid_argument before a forward or for a mis-shaped dF
  template <class DerivedD>
  void backward(const Eigen::MatrixBase<DerivedD>& dF, Cache& cache, std::vector<Matrix>& dtokens) {
    if (!cache.out || dF.rows() != cache.out->rows() || dF.cols() != cache.out->cols())
      detail::raise<invalid_argument>("Pfe::backward", "dF is ", dF.rows(), "x", dF.cols(),
                                      "; call forward with this cache first and pass N' × D");
    const Matrix* g = nullptr;
    Matrix tmp = dF;
    g = &tmp;
    for (std::size_t j = lins_.size(); j-- > 0;) {
      // forward was: x_{j+1} = ReLU(BN(Linear(x_j)))
      g = &lins_[j].backward(
          bns_[j].backward(relu_.backward(*g, cache.convs[j].relu), cache.convs[j].bn),
          cache.convs[j].lin);
    }
    const Eigen::Index sd = config_.propagated_dim();
    // forward was: h = [(M(f) + A(f)) repeated | f]
    cache.dg = g->leftCols(sd).colwise().sum();
    cache.df = g->rightCols(sd);
    cache.df += max_.backward(cache.dg, cache.max);
    cache.df += mean_.backward(cache.dg, cache.mean);
    // forward was: f = ⊕ᵢ 𝒫(T̂ᵢ)
    const std::size_t n = config_.scales.size();
    dtokens.resize(n);
    Eigen::Index off = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index d = config_.scales[i].dim;
      dtokens[i] = prop_.backward(cache.df.middleCols(off, d), cache.props[i]);
      off += d;
    }
  }

  void zero_grad() {
    for (auto& l : lins_) l.zero_grad();
    for (auto& b : bns_) b.zero_grad();
  }
  /// convs.{j}.0.* and convs.{j}.1.* in order.
  std::vector<nn::Parameter<Scalar>> parameters() {
    std::vector<nn::Parameter<Scalar>> p;
    for (std::size_t j = 0; j < lins_.size(); ++j) {
      detail::append(p, lins_[j].parameters());
      detail::append(p, bns_[j].parameters());
    }
    return p;
  }
  const Config& config() const { return config_; }

 private:
  Config config_;
  std::vector<Lin> lins_;
  std::vector<BN> bns_;
  Prop prop_;
  nn::MaxPool<Scalar, Backend> max_;
  nn::MeanPool<Scalar, Backend> mean_;
  nn::ReLU<Scalar, Backend> relu_;
};

}  // namespace gmap::model
