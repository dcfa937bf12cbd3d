/// @file
/// gmap::model::MaskedPointModel: self-supervised pre-training of the MSFE's first scale by
/// masked point modelling, in the Point-MAE form (Pang et al., ECCV 2022).
///
/// The paper (GMAP, "Pre-training") pre-trains its MSFE following Point-MGE (a VQ-VAE tokenizer
/// and masked generative modelling of the token ids). gmap implements the simpler Point-MAE
/// variant instead: no tokenizer, the masked patches' points are regressed directly and
/// compared with the true ones by the Chamfer distance. Both teach the same thing to the part
/// that transfers (the patch embedding and the first encoder): to describe a patch well enough
/// that its hidden neighbours can be inferred from the visible ones.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/geometry/multi_scale_patches.hpp"
#include "gmap/loss/chamfer.hpp"
#include "gmap/model/config.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/init.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/mini_pointnet.hpp"
#include "gmap/nn/mlp.hpp"
#include "gmap/nn/transformer_encoder.hpp"

namespace gmap::model {

/// The masked patches of one forward: `masked` and `visible` partition {0, …, m₁ − 1}, both
/// sorted; |masked| = round(ratio · m₁).
struct PatchMask {
  std::vector<Eigen::Index> masked, visible;
};

/// A seeded random mask of round(ratio · m) of m patches (Point-MAE's random masking).
/// The subset is the first round(ratio · m) entries of a std::shuffle of 0…m−1 by
/// std::mt19937_64(seed), so it is a function of (m, ratio, seed) only.
/// @throws gmap::invalid_argument unless 1 ≤ round(ratio · m) ≤ m − 1 (something must be both
///         hidden and visible)
inline PatchMask random_patch_mask(Eigen::Index m, double ratio, std::uint64_t seed) {
  constexpr const char* fn = "random_patch_mask";
  const double r = std::isfinite(ratio) ? ratio : -1.0;
  const auto n_mask = Eigen::Index(std::llround(r * double(m)));
  if (!(r > 0.0 && r < 1.0) || n_mask < 1 || n_mask > m - 1)
    detail::raise<invalid_argument>(fn, "mask ratio ", ratio, " of ", m, " patches hides ", n_mask,
                                    "; pass a ratio in (0, 1) that hides at least one patch and "
                                    "keeps one visible (Point-MAE: 0.6)");
  std::vector<Eigen::Index> order(static_cast<std::size_t>(m));
  for (Eigen::Index i = 0; i < m; ++i) order[std::size_t(i)] = i;
  std::mt19937_64 rng(seed);
  std::shuffle(order.begin(), order.end(), rng);
  PatchMask out;
  out.masked.assign(order.begin(), order.begin() + n_mask);
  out.visible.assign(order.begin() + n_mask, order.end());
  std::sort(out.masked.begin(), out.masked.end());
  std::sort(out.visible.begin(), out.visible.end());
  return out;
}

/// Point-MAE pre-training of the MSFE's first scale (eq. 2–3 and ViT₁), with a light decoder:
///   patches:   C = FPS(X, m₁), P = KNN(X, C, k₁) − C                    (eq. 2, scale 1)
///   mask:      M ∪ V = {1…m₁}, |M| = round(ratio · m₁), seeded          (random_patch_mask)
///   encoder:   H_V = ViT₁(MiniPointNet(P_V) + θ_enc,1(C_V))             (eq. 3, visible only)
///   decoder:   Z = Dec([H_V ; t_mask ⋯ t_mask], pos = θ_dec([C_V ; C_M]))   (pos before every
///              block, as Point-MAE's TransformerDecoder), Z_M its masked rows
///   head:      P̂_M = reshape(Z_M · W_headᵀ + b, |M|·k₁ × 3)
///   loss:      L = Chamfer(P̂_M, P_M), squared distances, averaged over the masked patches
///              (loss::chamfer_distance; Point-MAE's ChamferDistanceL2)
///
/// Only the first scale is pre-trained: the later scales of the MSFE (eq. 4) merge the first
/// scale's tokens, so what transfers from unlabelled shapes to articulated objects is the patch
/// embedding and the first encoder; the merges and later encoders start from their
/// initialisation when fine-tuning (gmap-train seg --init loads the msfe.*.0 tensors by name).
///
/// Parameter names: the scale-0 modules carry the Msfe's names (`msfe.patch_embeds.0.*`,
/// `msfe.pos_embeds.0.fc{1,2}.*`, `msfe.encoders.0.{blocks.j,norm}.*`), so a pre-trained file
/// loads into a Gmap by name; the rest is `pretrain.mask_token` (PyTorch shape (1, 1, d₁)),
/// `pretrain.decoder_pos.fc{1,2}.*`, `pretrain.decoder.blocks.{j}.*`, `pretrain.decoder.norm.*`
/// and `pretrain.head.{weight,bias}` (d₁ → 3k₁).
///
/// With Config::token_merge = false the first scale's modules are the same (scale 0 of an
/// independent-scales MSFE has the same names), so the file loads there too.
template <class Scalar, class Backend = backend::Cpu>
class MaskedPointModel {
 public:
  using Matrix = RowMatrix<Scalar>;
  using PointNet = nn::MiniPointNet<Scalar, Backend>;
  using Encoder = nn::TransformerEncoder<Scalar, Backend>;
  using PosMlp = nn::Mlp<Scalar, Backend>;
  using Lin = nn::Linear<Scalar, Backend>;

  /// Everything one forward keeps for backward (the caller owns it; reuse it across steps).
  struct Cache {
    MultiScalePatches<Scalar> patches;
    PatchWorkspace<Scalar> workspace;
    std::vector<PatchScale> sizes;
    PatchMask mask;
    Matrix visible_relative;  ///< |V|·k₁ × 3, the visible patches' points
    Matrix visible_centers;   ///< |V| × 3
    Matrix target;            ///< |M|·k₁ × 3, the masked patches' true points (relative)
    Matrix all_centers;       ///< m₁ × 3, [C_V ; C_M]
    Matrix tokens;            ///< |V| × d₁, T_V
    Matrix decoder_in;        ///< m₁ × d₁, [H_V ; mask tokens]
    Matrix masked_out;        ///< |M| × d₁, Z_M
    Matrix predicted;         ///< |M|·k₁ × 3, P̂_M
    Matrix dpredicted, dz;
    typename PointNet::Cache pointnet;
    typename PosMlp::Cache pos, decoder_pos;
    typename Encoder::Cache encoder, decoder;
    typename Lin::Cache head;
    Scalar loss = Scalar(0);
    bool ready = false;
  };

  /// A network of the config's first scale with weights from `seed` (see initialize()).
  /// @param config         the GMAP config whose scale 0 (m₁, k₁, d₁), depth, heads, MLP ratio,
  ///                       MiniPointNet and position-MLP widths are used
  /// @param decoder_depth  decoder blocks (Point-MAE: 4; gmap's default 2, a light decoder)
  /// @param seed           initialisation seed
  /// @throws gmap::invalid_argument for a bad config or decoder_depth < 1
  explicit MaskedPointModel(const Config& config, Eigen::Index decoder_depth = 2,
                            std::uint64_t seed = 0)
      : config_(checked(config, decoder_depth)),
        dim_(config.scales[0].dim),
        k_(config.scales[0].neighbors),
        pointnet_(dim_, config.pointnet_a, config.pointnet_b, config.pointnet_c),
        pos_(3, config.pos_hidden, dim_),
        encoder_(config.depth, dim_, config.heads, config.mlp_ratio),
        decoder_pos_(3, config.pos_hidden, dim_),
        decoder_(decoder_depth, dim_, config.heads, config.mlp_ratio),
        head_(dim_, 3 * k_),
        mask_token_(Matrix::Zero(1, dim_)),
        dmask_token_(Matrix::Zero(1, dim_)) {
    if (config.cloud_norm) {  // as Msfe: the same normalisation in every mode
      pointnet_.bn1().eval_statistics(nn::NormStatistics::batch);
      pointnet_.bn2().eval_statistics(nn::NormStatistics::batch);
    }
    pointnet_.set_prefix("msfe.patch_embeds.0.");
    pos_.set_prefix("msfe.pos_embeds.0.");
    encoder_.set_prefix("msfe.encoders.0.");
    decoder_pos_.set_prefix("pretrain.decoder_pos.");
    decoder_.set_prefix("pretrain.decoder.");
    head_.set_prefix("pretrain.head.");
    initialize(seed);
  }

  /// Re-initialises every trainable weight from `seed`: the same rule as Gmap::initialize for
  /// the msfe.* tensors (truncated normal σ = 0.02 for the encoder, Xavier uniform otherwise),
  /// truncated normal σ = 0.02 for the decoder blocks and the mask token (Point-MAE), Xavier
  /// uniform for the decoder's position MLP and the head; biases zero, norms unit.
  void initialize(std::uint64_t seed) {
    auto ps = parameters();
    std::uint64_t k = 0;
    for (auto& p : ps) {
      ++k;
      if (!p.trainable || p.shape.size() < 2) continue;
      const std::uint64_t s = seed * 0x9E3779B97F4A7C15ull + k;
      if (p.name.find("encoders.") != std::string::npos ||
          p.name.find("pretrain.decoder.") != std::string::npos || p.name == mask_token_name)
        nn::trunc_normal(p, 0.0, 0.02, -0.04, 0.04, s);
      else
        nn::xavier_uniform(p, 1.0, s);
    }
  }

  /// Training mode (BatchNorm batch statistics, attention keeps P for backward) or evaluation.
  /// backward() needs training mode.
  void train(bool on = true) {
    pointnet_.train(on);
    encoder_.train(on);
    decoder_.train(on);
  }

  /// The forward pass and the loss (see the class comment).
  /// @param[in]  X          N × 3 normalized points (gmap::normalize), N ≥ max(m₁, k₁), finite
  /// @param[in]  mask_ratio fraction of the m₁ patches hidden, 0 < ratio < 1 (Point-MAE: 0.6)
  /// @param[in]  seed       the mask's seed (random_patch_mask(m₁, ratio, seed))
  /// @param[in,out] cache   patches, mask and activations, for backward
  /// @param[in]  fps_seed   FPS start index into X (0 as Msfe's inference)
  /// @return the Chamfer loss, averaged over the masked patches
  /// @throws gmap::invalid_argument for too few or non-finite points (multi_scale_patches) or a
  ///         ratio that hides no patch or every patch
  template <class DerivedX>
  Scalar forward(const Eigen::MatrixBase<DerivedX>& X, double mask_ratio, std::uint64_t seed,
                 Cache& cache, Eigen::Index fps_seed = 0) {
    constexpr const char* fn = "MaskedPointModel::forward";
    cache.ready = false;
    const Eigen::Index m = config_.scales[0].centers, k = k_;
    cache.mask = random_patch_mask(m, mask_ratio, seed);
    if (X.cols() != 3 || X.rows() < std::max(m, k))
      detail::raise<invalid_argument>(fn, "X is ", X.rows(), "x", X.cols(),
                                      "; pass N × 3 points, N ≥ ", std::max(m, k),
                                      " (the first scale's centres/neighbours)");
    cache.sizes.assign(1, PatchScale{m, k});
    multi_scale_patches(X, cache.sizes, cache.patches, cache.workspace, fps_seed);  // eq. 2
    const PatchLevel<Scalar>& L = cache.patches.scales[0];
    const auto& V = cache.mask.visible;
    const auto& M = cache.mask.masked;
    const auto nv = Eigen::Index(V.size()), nm = Eigen::Index(M.size());
    detail::ensure_shape(cache.visible_relative, nv * k, 3);
    detail::ensure_shape(cache.visible_centers, nv, 3);
    detail::ensure_shape(cache.target, nm * k, 3);
    detail::ensure_shape(cache.all_centers, m, 3);
    for (Eigen::Index j = 0; j < nv; ++j) {
      const Eigen::Index p = V[std::size_t(j)];
      cache.visible_relative.middleRows(j * k, k) = L.relative.middleRows(p * k, k);
      cache.visible_centers.row(j) = L.centers.row(p);
      cache.all_centers.row(j) = L.centers.row(p);
    }
    for (Eigen::Index j = 0; j < nm; ++j) {
      const Eigen::Index p = M[std::size_t(j)];
      cache.target.middleRows(j * k, k) = L.relative.middleRows(p * k, k);
      cache.all_centers.row(nv + j) = L.centers.row(p);
    }
    // eq. 3 on the visible patches: T_V = MiniPointNet(P_V) + θ_enc(C_V)
    cache.tokens = pointnet_.forward(cache.visible_relative, cache.pointnet, nv);
    cache.tokens += pos_.forward(cache.visible_centers, cache.pos);
    // H_V = ViT₁(T_V)
    const Matrix& H = encoder_.forward(cache.tokens, cache.encoder);
    // decoder input [H_V ; t_mask …], position θ_dec([C_V ; C_M]) added before every block
    detail::ensure_shape(cache.decoder_in, m, dim_);
    cache.decoder_in.topRows(nv) = H;
    cache.decoder_in.bottomRows(nm) = mask_token_.replicate(nm, 1);
    const Matrix& dpos = decoder_pos_.forward(cache.all_centers, cache.decoder_pos);
    const Matrix& Z = decoder_.forward(cache.decoder_in, dpos, cache.decoder);
    // head on the masked rows: P̂_M = Z_M · Wᵀ + b, |M| × 3k → |M|·k × 3 (row-major reshape)
    cache.masked_out = Z.bottomRows(nm);
    const Matrix& y = head_.forward(cache.masked_out, cache.head);
    cache.predicted = Eigen::Map<const Matrix>(y.data(), nm * k, 3);
    cache.loss = loss::chamfer_distance(cache.predicted, k, cache.target, k);
    cache.ready = true;
    return cache.loss;
  }

  /// Backward of forward()'s loss; ACCUMULATES every parameter gradient (mask token included).
  /// Point positions are not differentiated.
  /// @param[in,out] cache  from the matching forward
  /// @param[in]     dloss  ∂(objective)/∂loss, e.g. 1/B to average a batch of B clouds
  /// @throws gmap::invalid_argument before a forward with this cache
  void backward(Cache& cache, Scalar dloss = Scalar(1)) {
    if (!cache.ready)
      detail::raise<invalid_argument>("MaskedPointModel::backward",
                                      "call forward with this cache first");
    const Eigen::Index m = config_.scales[0].centers, k = k_;
    const auto nv = Eigen::Index(cache.mask.visible.size()),
               nm = Eigen::Index(cache.mask.masked.size());
    // forward was: L = Chamfer(P̂_M, P_M)
    cache.dpredicted.resize(0, 3);
    loss::chamfer_distance_backward(cache.predicted, k, cache.target, k, loss::ChamferNorm::squared,
                                    dloss, cache.dpredicted);
    // forward was: P̂_M = reshape(Z_M · Wᵀ + b)
    const Matrix dy = Eigen::Map<const Matrix>(cache.dpredicted.data(), nm, 3 * k);
    const Matrix& dZm = head_.backward(dy, cache.head);
    // forward was: Z_M = Z.bottomRows(|M|); the visible rows of Z feed nothing
    detail::ensure_shape(cache.dz, m, dim_);
    cache.dz.topRows(nv).setZero();
    cache.dz.bottomRows(nm) = dZm;
    // forward was: Z = Dec(decoder_in, pos = θ_dec(C))
    const Matrix& din = decoder_.backward(cache.dz, cache.decoder);
    decoder_pos_.backward(cache.decoder.dpos, cache.decoder_pos);
    // forward was: decoder_in = [H_V ; t_mask repeated |M| times]
    dmask_token_ += din.bottomRows(nm).colwise().sum();
    const Matrix dH = din.topRows(nv);
    // forward was: H_V = ViT₁(T_V)
    const Matrix& dT = encoder_.backward(dH, cache.encoder);
    // forward was: T_V = MiniPointNet(P_V) + θ_enc(C_V)   (centres not differentiated)
    pos_.backward(dT, cache.pos);
    pointnet_.backward(dT, cache.pointnet);
  }

  /// Resets the accumulated gradients.
  void zero_grad() {
    pointnet_.zero_grad();
    pos_.zero_grad();
    encoder_.zero_grad();
    decoder_pos_.zero_grad();
    decoder_.zero_grad();
    head_.zero_grad();
    dmask_token_.setZero();
  }

  /// Every parameter and buffer: the msfe.* tensors of scale 0 (Msfe's order), then pretrain.*.
  std::vector<nn::Parameter<Scalar>> parameters() {
    std::vector<nn::Parameter<Scalar>> p;
    detail::append(p, pointnet_.parameters());
    detail::append(p, pos_.parameters());
    detail::append(p, encoder_.parameters());
    p.push_back(detail::make_parameter(std::string(mask_token_name), mask_token_, dmask_token_,
                                       {1, 1, dim_}));
    detail::append(p, decoder_pos_.parameters());
    detail::append(p, decoder_.parameters());
    detail::append(p, head_.parameters());
    return p;
  }

  /// The name of the learned mask token.
  static constexpr const char* mask_token_name = "pretrain.mask_token";

  const Config& config() const { return config_; }
  Eigen::Index decoder_depth() const { return Eigen::Index(decoder_.depth()); }
  PointNet& pointnet() { return pointnet_; }
  PosMlp& pos_embed() { return pos_; }
  Encoder& encoder() { return encoder_; }
  Encoder& decoder() { return decoder_; }
  Lin& head() { return head_; }
  /// 1 × d₁ learned mask token and its gradient.
  Matrix& mask_token() { return mask_token_; }
  const Matrix& mask_token_grad() const { return dmask_token_; }

 private:
  static const Config& checked(const Config& c, Eigen::Index decoder_depth) {
    c.validate("MaskedPointModel");
    if (decoder_depth < 1)
      detail::raise<invalid_argument>("MaskedPointModel", "decoder depth ", decoder_depth,
                                      " < 1; Point-MAE uses 4, a light decoder 2");
    return c;
  }

  Config config_;
  Eigen::Index dim_, k_;
  PointNet pointnet_;
  PosMlp pos_;
  Encoder encoder_;
  PosMlp decoder_pos_;
  Encoder decoder_;
  Lin head_;
  Matrix mask_token_, dmask_token_;
};

}  // namespace gmap::model
