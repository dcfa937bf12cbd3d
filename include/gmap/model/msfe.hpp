/// @file
/// gmap::model::Msfe: the multi-scale feature extractor of GMAP (paper Fig. 2(a), eq. 2–4):
/// multi-scale patches, a mini-PointNet and a centre-position MLP for the first scale's tokens,
/// the token merge for the later scales, and one ViT encoder per scale.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/geometry/knn.hpp"
#include "gmap/geometry/multi_scale_patches.hpp"
#include "gmap/model/config.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/gather.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/max_pool.hpp"
#include "gmap/nn/mini_pointnet.hpp"
#include "gmap/nn/mlp.hpp"
#include "gmap/nn/transformer_encoder.hpp"

namespace gmap::model {

/// MSFE (eq. 2–4). With n scales (mᵢ, kᵢ, dᵢ) and the N normalized points X:
///   eq. 2:  Cᵢ = FPS(Cᵢ₋₁, mᵢ), Pᵢ = KNN(Cᵢ₋₁, Cᵢ, kᵢ), C₀ = X        (not differentiated)
///   eq. 3:  T₁ = MiniPointNet(P₁ − C₁) + θ_enc,1(C₁)                    m₁ × d₁
///   eq. 4:  Tᵢ = max_{kᵢ} θ_merge,i(T̂ᵢ₋₁[Pᵢ]) + θ_enc,i(Cᵢ)             mᵢ × dᵢ
///           T̂ᵢ = ViTᵢ(Tᵢ)                                               mᵢ × dᵢ
/// θ_enc is Point-MAE's position MLP (Linear 3→h, GELU, Linear h→dᵢ), θ_merge a Linear
/// dᵢ₋₁→dᵢ. With Config::token_merge = false every scale instead encodes its own patches
/// KNN(X, Cᵢ, kᵢ) with its own MiniPointNet (independent scales, as the public reproduction).
///
/// Parameter names (after the owner's prefix, e.g. "msfe."): `patch_embeds.{i}.*` (MiniPointNet:
/// scale 0 only, or every scale when independent), `merges.{i}.*` (i ≥ 1),
/// `pos_embeds.{i}.fc{1,2}.*`, `encoders.{i}.blocks.{j}.*` and `encoders.{i}.norm.*`.
template <class Scalar, class Backend = backend::Cpu>
class Msfe {
 public:
  using Matrix = RowMatrix<Scalar>;
  using PointNet = nn::MiniPointNet<Scalar, Backend>;
  using Encoder = nn::TransformerEncoder<Scalar, Backend>;
  using Lin = nn::Linear<Scalar, Backend>;
  using PosMlp = nn::Mlp<Scalar, Backend>;

  /// Per-scale caches of one forward.
  struct ScaleCache {
    typename PointNet::Cache pointnet;
    typename nn::Gather<Scalar, Backend>::Cache gather;
    typename Lin::Cache merge;
    typename nn::MaxPool<Scalar, Backend>::Cache pool;
    typename PosMlp::Cache pos;
    typename Encoder::Cache encoder;
    Matrix tokens;                ///< Tᵢ, mᵢ × dᵢ (the encoder's input)
    const Matrix* out = nullptr;  ///< T̂ᵢ, mᵢ × dᵢ (inside `encoder`)
    IndexMatrix neighbors;        ///< independent scales: KNN(X, Cᵢ, kᵢ)
    Matrix squared_distances, relative;
    Matrix dprev;  ///< backward: the merge's gradient w.r.t. T̂ᵢ₋₁
  };
  /// Everything one forward keeps (the caller owns it; reuse it to avoid allocation).
  struct Cache {
    MultiScalePatches<Scalar> patches;
    PatchWorkspace<Scalar> workspace;
    KnnWorkspace<Scalar> knn;
    std::vector<ScaleCache> scales;
    std::vector<PatchScale> sizes;  ///< (mᵢ, kᵢ) for the patching, kept to avoid an allocation
  };

  /// Zero-initialised network of the given sizes (use nn::init or load weights).
  /// @throws gmap::invalid_argument for a bad config (Config::validate)
  explicit Msfe(const Config& c) : config_(c) {
    c.validate("Msfe");
    const std::size_t n = c.scales.size();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Index d = c.scales[i].dim;
      if (i == 0 || !c.token_merge)
        pointnets_.emplace_back(d, c.pointnet_a, c.pointnet_b, c.pointnet_c);
      if (i > 0 && c.token_merge) merges_.emplace_back(c.scales[i - 1].dim, d);
      pos_.emplace_back(3, c.pos_hidden, d);
      encoders_.emplace_back(c.depth, d, c.heads, c.mlp_ratio);
    }
    if (c.cloud_norm)
      for (auto& p : pointnets_) {
        p.bn1().eval_statistics(nn::NormStatistics::batch);
        p.bn2().eval_statistics(nn::NormStatistics::batch);
      }
    set_prefix("");
  }

  /// Sets the names used by parameters() (e.g. "msfe.").
  void set_prefix(const std::string& prefix) {
    for (std::size_t i = 0; i < pointnets_.size(); ++i)
      pointnets_[i].set_prefix(prefix + "patch_embeds." + std::to_string(i) + ".");
    for (std::size_t i = 0; i < merges_.size(); ++i)
      merges_[i].set_prefix(prefix + "merges." + std::to_string(i + 1) + ".");
    for (std::size_t i = 0; i < pos_.size(); ++i) {
      pos_[i].set_prefix(prefix + "pos_embeds." + std::to_string(i) + ".");
      encoders_[i].set_prefix(prefix + "encoders." + std::to_string(i) + ".");
    }
  }
  /// Training mode (BatchNorm batch statistics, attention keeps P for backward) or evaluation.
  void train(bool on = true) {
    for (auto& p : pointnets_) p.train(on);
    for (auto& e : encoders_) e.train(on);
  }

  /// The forward pass (eq. 2–4).
  /// @param[in]  X      N × 3 normalized points (eq. 1), N ≥ m₁
  /// @param[in,out] cache  patches and activations; T̂ᵢ = tokens(cache, i)
  /// @param[in]  seed   FPS start index (0 in inference)
  /// @throws gmap::invalid_argument for a cloud with fewer points than the first scale's
  ///         centres or neighbours, or non-finite points
  template <class DerivedX>
  void forward(const Eigen::MatrixBase<DerivedX>& X, Cache& cache, Eigen::Index seed = 0) {
    const std::size_t n = config_.scales.size();
    std::vector<PatchScale>& ps = cache.sizes;
    ps.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      ps[i] = {config_.scales[i].centers, config_.scales[i].neighbors};
    multi_scale_patches(X, ps, cache.patches, cache.workspace, seed);  // eq. 2
    cache.scales.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      ScaleCache& s = cache.scales[i];
      const PatchLevel<Scalar>& L = cache.patches.scales[i];
      const Eigen::Index m = L.centers.rows(), d = config_.scales[i].dim;
      const Matrix& pos = pos_[i].forward(L.centers, s.pos);  // θ_enc(Cᵢ)
      if (i == 0 || !config_.token_merge) {
        const Matrix* rel = &L.relative;
        if (i > 0) {  // independent scale: its own patches of the N points
          const Eigen::Index k = config_.scales[i].neighbors;
          knn(X, L.centers, k, s.neighbors, s.squared_distances, cache.knn);
          detail::ensure_shape(s.relative, m * k, 3);
          for (Eigen::Index j = 0; j < m; ++j)
            for (Eigen::Index t = 0; t < k; ++t)
              s.relative.row(j * k + t) =
                  X.row(s.neighbors(j, t)).template cast<Scalar>() - L.centers.row(j);
          rel = &s.relative;
        }
        // eq. 3: T₁ = MiniPointNet(P₁) + θ_enc(C₁)
        s.tokens = pointnets_[pointnet_index(i)].forward(*rel, s.pointnet, m);
      } else {
        // eq. 4: Tᵢ = M(θ_merge(T̂ᵢ₋₁^{kᵢ})) + θ_enc(Cᵢ)
        const Matrix& gathered = gather_.forward(*cache.scales[i - 1].out, L.neighbors, s.gather);
        const Matrix& merged = merges_[i - 1].forward(gathered, s.merge);
        s.tokens = pool_.forward(merged, s.pool, m);
      }
      s.tokens += pos;
      if (s.tokens.cols() != d)
        detail::raise<runtime_error>("Msfe::forward", "internal width mismatch at scale ", i);
      s.out = &encoders_[i].forward(s.tokens, s.encoder);  // T̂ᵢ = ViTᵢ(Tᵢ)
    }
  }

  /// T̂ᵢ of the last forward, mᵢ × dᵢ.
  static const Matrix& tokens(const Cache& cache, std::size_t i) { return *cache.scales.at(i).out; }
  /// Cᵢ of the last forward, mᵢ × 3 (normalized frame).
  static const Matrix& centers(const Cache& cache, std::size_t i) {
    return cache.patches.scales.at(i).centers;
  }

  /// Backward; ACCUMULATES every parameter gradient. Point positions are not differentiated.
  /// @param[in,out] dtokens  ∂L/∂T̂ᵢ for every scale (mᵢ × dᵢ; an empty matrix means zero);
  ///                         the merges add their share into the earlier scales' entries
  /// @throws gmap::invalid_argument before a forward or for mis-shaped gradients
  void backward(std::vector<Matrix>& dtokens, Cache& cache) {
    const std::size_t n = config_.scales.size();
    if (cache.scales.size() != n || dtokens.size() != n)
      detail::raise<invalid_argument>("Msfe::backward", "need ", n,
                                      " token gradients and a cache from forward");
    for (std::size_t i = n; i-- > 0;) {
      ScaleCache& s = cache.scales[i];
      Matrix& g = dtokens[i];
      if (g.size() == 0) g = Matrix::Zero(s.out->rows(), s.out->cols());
      if (g.rows() != s.out->rows() || g.cols() != s.out->cols())
        detail::raise<invalid_argument>("Msfe::backward", "dtokens[", i, "] is ", g.rows(), "x",
                                        g.cols(), ", expected ", s.out->rows(), "x", s.out->cols());
      // forward was: T̂ᵢ = ViTᵢ(Tᵢ)
      const Matrix& dT = encoders_[i].backward(g, s.encoder);
      // forward was: Tᵢ = (...) + θ_enc(Cᵢ)   (the centres' gradient is dropped)
      pos_[i].backward(dT, s.pos);
      if (i == 0 || !config_.token_merge) {
        pointnets_[pointnet_index(i)].backward(dT, s.pointnet);
      } else {
        // forward was: Tᵢ = M(θ_merge(gather(T̂ᵢ₋₁)))
        const Matrix& dmerged = pool_.backward(dT, s.pool);
        const Matrix& dgathered = merges_[i - 1].backward(dmerged, s.merge);
        const Matrix& dprev = gather_.backward(dgathered, s.gather);
        Matrix& gp = dtokens[i - 1];
        if (gp.size() == 0)
          gp = dprev;
        else
          gp += dprev;
      }
    }
  }

  /// Resets the accumulated gradients.
  void zero_grad() {
    for (auto& p : pointnets_) p.zero_grad();
    for (auto& m : merges_) m.zero_grad();
    for (auto& p : pos_) p.zero_grad();
    for (auto& e : encoders_) e.zero_grad();
  }
  /// Every parameter and buffer, in a fixed order.
  std::vector<nn::Parameter<Scalar>> parameters() {
    std::vector<nn::Parameter<Scalar>> p;
    for (auto& x : pointnets_) detail::append(p, x.parameters());
    for (auto& x : merges_) detail::append(p, x.parameters());
    for (auto& x : pos_) detail::append(p, x.parameters());
    for (auto& x : encoders_) detail::append(p, x.parameters());
    return p;
  }
  const Config& config() const { return config_; }
  PointNet& pointnet(std::size_t i) { return pointnets_.at(i); }
  Encoder& encoder(std::size_t i) { return encoders_.at(i); }

 private:
  std::size_t pointnet_index(std::size_t scale) const { return config_.token_merge ? 0 : scale; }

  Config config_;
  std::vector<PointNet> pointnets_;
  std::vector<Lin> merges_;
  std::vector<PosMlp> pos_;
  std::vector<Encoder> encoders_;
  nn::Gather<Scalar, Backend> gather_;
  nn::MaxPool<Scalar, Backend> pool_;
};

}  // namespace gmap::model
