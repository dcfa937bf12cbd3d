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
///
/// The first Linear is computed in factored form, exactly (up to rounding) the same function:
/// with its weight split by input columns as W = [W_g | W_f₁ … W_fₙ] and 𝒫ᵢ the (sparse,
/// N' × mᵢ) interpolation matrix, h·Wᵀ + b = 1·(g·W_gᵀ + b) + Σᵢ 𝒫ᵢ(T̂ᵢ·W_fᵢᵀ). The product is
/// taken on the Σmᵢ tokens instead of the N' points and the N' × 2Σdᵢ matrix h is never
/// formed: for GMAP-B (N' = 8192, Σmᵢ = 832) this removes 19 of the network's 63 GFLOP. f is
/// still interpolated, for the max pool. The backward is the transpose of the same form.
/// Parameter names (after the owner's prefix, e.g. "pfe."): `convs.{j}.0.*` (Linear),
/// `convs.{j}.1.*` (BatchNorm1d).
template <class Scalar, class Backend = backend::Cpu>
class Pfe {
 public:
  using Matrix = RowMatrix<Scalar>;
  using Lin = nn::Linear<Scalar, Backend>;
  using BN = nn::BatchNorm1d<Scalar, Backend>;
  using Prop = nn::FeaturePropagation<Scalar, Backend>;

  /// One conv layer's caches (the Linear's is unused for the first, factored layer).
  struct ConvCache {
    typename Lin::Cache lin;
    typename BN::Cache bn;
    typename nn::ReLU<Scalar, Backend>::Cache relu;
  };
  /// Everything one forward keeps.
  struct Cache {
    std::vector<typename Prop::Cache> props;  ///< per scale: neighbours and weights of 𝒫ᵢ
    std::vector<Matrix> tokens;               ///< T̂ᵢ, mᵢ × dᵢ (for the weight gradient)
    std::vector<Matrix> u;  ///< T̂ᵢ·W_fᵢᵀ, mᵢ × D₁; after backward its gradient 𝒫ᵢᵀ·dY₁
    Matrix f;               ///< N' × Σdᵢ (eq. 5)
    Matrix g;               ///< 1 × Σdᵢ, M(f) + A(f) (eq. 6)
    Matrix c0;              ///< 1 × D₁, g·W_gᵀ + b
    Matrix y0;              ///< N' × D₁, the first Linear's output h·Wᵀ + b
    typename nn::MaxPool<Scalar, Backend>::Cache max;
    typename nn::MeanPool<Scalar, Backend>::Cache mean;
    std::vector<ConvCache> convs;
    Matrix df, dg, ds;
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
    cache.tokens.resize(n);
    cache.u.resize(n);
    cache.convs.resize(lins_.size());
    cache.out = nullptr;
    // eq. 5: f = ⊕ᵢ 𝒫(T̂ᵢ)
    detail::ensure_shape(cache.f, np, sd);
    Eigen::Index off = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index d = config_.scales[i].dim;
      if (tokens[i]->cols() != d || tokens[i]->rows() != centers[i]->rows())
        detail::raise<invalid_argument>(fn, "scale ", i, " has ", tokens[i]->rows(), "x",
                                        tokens[i]->cols(), " tokens for ", centers[i]->rows(),
                                        " centres; expected width ", d);
      const Eigen::Index k = std::min<Eigen::Index>(3, centers[i]->rows());
      prop_.prepare(Y, *centers[i], k, cache.props[i]);
      prop_.apply_to(*tokens[i], cache.props[i], cache.f.middleCols(off, d), false);
      detail::ensure_shape(cache.tokens[i], tokens[i]->rows(), d);
      cache.tokens[i] = *tokens[i];
      off += d;
    }
    // eq. 6: g = M(f) + A(f)
    const Matrix& mx = max_.forward(cache.f, cache.max);
    const Matrix& av = mean_.forward(cache.f, cache.mean);
    detail::ensure_shape(cache.g, 1, sd);
    cache.g = mx + av;
    // θ_conv's first Linear on h = [g broadcast | f], factored: 1·(g·W_gᵀ + b) + Σᵢ 𝒫ᵢ(T̂ᵢ·W_fᵢᵀ)
    const Lin& l0 = lins_[0];
    const Matrix& W = l0.weight();  // D₁ × 2Σdᵢ
    const Eigen::Index d1 = l0.out_features();
    detail::ensure_shape(cache.c0, 1, d1);
    Backend::gemm(cache.g, false, W.leftCols(sd), true, Scalar(1), Scalar(0), cache.c0);
    if (l0.has_bias()) cache.c0 += l0.bias();
    detail::ensure_shape(cache.y0, np, d1);
    for (Eigen::Index q = 0; q < np; ++q) cache.y0.row(q) = cache.c0;
    off = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index d = config_.scales[i].dim;
      detail::ensure_shape(cache.u[i], tokens[i]->rows(), d1);
      Backend::gemm(*tokens[i], false, W.middleCols(sd + off, d), true, Scalar(1), Scalar(0),
                    cache.u[i]);
      prop_.apply_to(cache.u[i], cache.props[i], cache.y0, true);
      off += d;
    }
    // F = θ_conv(h): BatchNorm + ReLU, then the other (Linear, BatchNorm, ReLU) layers
    const Matrix* x = &cache.y0;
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
    // forward was: x_{j+1} = ReLU(BN(Linear(x_j))), the first Linear factored
    const Matrix* g = nullptr;
    for (std::size_t j = lins_.size(); j-- > 0;) {
      const Matrix& dr =
          g ? relu_.backward(*g, cache.convs[j].relu) : relu_.backward(dF, cache.convs[j].relu);
      g = &bns_[j].backward(dr, cache.convs[j].bn);
      if (j > 0) g = &lins_[j].backward(*g, cache.convs[j].lin);
    }
    const Matrix& dy0 = *g;  // N' × D₁
    Lin& l0 = lins_[0];
    const Matrix& W = l0.weight();
    const Eigen::Index sd = config_.propagated_dim(), d1 = l0.out_features();
    // forward was: y0 = 1·(g·W_gᵀ + b) + Σᵢ 𝒫ᵢ(T̂ᵢ·W_fᵢᵀ)
    detail::ensure_shape(cache.ds, 1, d1);
    cache.ds = dy0.colwise().sum();
    if (l0.has_bias()) l0.bias_grad() += cache.ds;
    Backend::gemm(cache.ds, true, cache.g, false, Scalar(1), Scalar(1),
                  l0.weight_grad().leftCols(sd));
    detail::ensure_shape(cache.dg, 1, sd);
    Backend::gemm(cache.ds, false, W.leftCols(sd), false, Scalar(1), Scalar(0), cache.dg);
    // forward was: g = M(f) + A(f)
    detail::ensure_shape(cache.df, dy0.rows(), sd);
    cache.df = max_.backward(cache.dg, cache.max);
    cache.df += mean_.backward(cache.dg, cache.mean);
    // forward was: f = ⊕ᵢ 𝒫(T̂ᵢ) and uᵢ = T̂ᵢ·W_fᵢᵀ
    const std::size_t n = config_.scales.size();
    dtokens.resize(n);
    Eigen::Index off = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index d = config_.scales[i].dim, m = cache.tokens[i].rows();
      Matrix& du = cache.u[i];  // mᵢ × D₁
      prop_.transpose_to(dy0, cache.props[i], du, false);
      Backend::gemm(du, true, cache.tokens[i], false, Scalar(1), Scalar(1),
                    l0.weight_grad().middleCols(sd + off, d));
      detail::ensure_shape(dtokens[i], m, d);
      Backend::gemm(du, false, W.middleCols(sd + off, d), false, Scalar(1), Scalar(0), dtokens[i]);
      prop_.transpose_to(cache.df.middleCols(off, d), cache.props[i], dtokens[i], true);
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
