/// @file
/// gmap::nn::TransformerBlock: the pre-norm ViT block (timm's Block, Point-MAE's Block).
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/layer_norm.hpp"
#include "gmap/nn/mlp.hpp"
#include "gmap/nn/multi_head_attention.hpp"

namespace gmap::nn {

/// Pre-norm transformer block: x₁ = x + attn(norm1(x)), y = x₁ + mlp(norm2(x₁)), with
/// mlp hidden width round(C·mlp_ratio). Parameters: `norm1.*`, `attn.qkv.*`, `attn.proj.*`,
/// `norm2.*`, `mlp.fc1.*`, `mlp.fc2.*`. Drop-path and dropout are identities (inference and
/// deterministic fine-tuning).
template <class Scalar, class Backend = backend::Cpu>
class TransformerBlock {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The sub-layers' caches and the residual stream.
  struct Cache {
    typename LayerNorm<Scalar, Backend>::Cache norm1, norm2;
    typename MultiHeadAttention<Scalar, Backend>::Cache attn;
    typename Mlp<Scalar, Backend>::Cache mlp;
    Matrix x1, y, dx1, dx;
    /// Overrides the block's mode (train()) for this cache: whether the forward keeps the
    /// attention probabilities (6 MiB for one sequence of T = 512 with 6 heads: B·H·T² floats)
    /// so that the backward does not recompute them; see
    /// MultiHeadAttention::Cache::keep_probabilities (same results; false trains with less
    /// memory, the block's forward+backward then 2–3% slower on 2 threads).
    void keep_for_backward(bool on) { attn.keep_probabilities = on; }
  };

  /// @param dim       C
  /// @param heads     H (divides C)
  /// @param mlp_ratio hidden width / C (ViT: 4)
  /// @param qkv_bias  whether attn.qkv has a bias
  /// @param eps       LayerNorm eps (PyTorch default 1e-5; timm's ViT 1e-6)
  /// @throws gmap::invalid_argument for inconsistent sizes
  TransformerBlock(Eigen::Index dim, Eigen::Index heads, double mlp_ratio = 4.0,
                   bool qkv_bias = true, double eps = 1e-5)
      : norm1_(dim, eps),
        attn_(dim, heads, qkv_bias),
        norm2_(dim, eps),
        mlp_(dim, hidden(dim, mlp_ratio)) {
    set_prefix("");
  }

  /// Loads every tensor under `prefix` (e.g. "blocks.0.").
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    norm1_.load(weights, prefix + "norm1.");
    attn_.load(weights, prefix + "attn.");
    norm2_.load(weights, prefix + "norm2.");
    mlp_.load(weights, prefix + "mlp.");
  }
  /// Sets the name prefix used by parameters().
  void set_prefix(const std::string& prefix) {
    norm1_.set_prefix(prefix + "norm1.");
    attn_.set_prefix(prefix + "attn.");
    norm2_.set_prefix(prefix + "norm2.");
    mlp_.set_prefix(prefix + "mlp.");
  }

  /// Training mode (on) or evaluation mode (off, the initial mode): in training mode the
  /// forward keeps the attention probabilities for the backward (see
  /// MultiHeadAttention::train); the results are the same in both.
  void train(bool on = true) { attn_.train(on); }
  bool training() const { return attn_.training(); }

  /// @param[in] x (B·T) × C  @param[in] batch B  @return (B·T) × C (reference to cache.y)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache,
                        Eigen::Index batch = 1) const {
    // x₁ = x + attn(norm1(x)). Each norm's output becomes the next layer's cached input by a
    // swap, not a copy (LayerNorm's backward does not use its y).
    // The residual sums are fused into the stores of proj and fc2 where the backend can.
    norm1_.forward(x, cache.norm1);
    cache.attn.qkv.x.swap(cache.norm1.y);
    if constexpr (std::is_same_v<Derived, Matrix>) {
      attn_.forward_cached_residual(cache.attn, batch, x.derived(), cache.x1);
    } else {
      add_rows(x, attn_.forward_cached(cache.attn, batch), cache.x1);
    }
    // y = x₁ + mlp(norm2(x₁))
    norm2_.forward(cache.x1, cache.norm2);
    cache.mlp.fc1.x.swap(cache.norm2.y);
    return mlp_.forward_cached_residual(cache.mlp, cache.x1, cache.y);
  }

  /// Backward; ACCUMULATES into every parameter gradient.
  /// @param[in] dy (B·T) × C  @return dx (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    if (dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("TransformerBlock::backward", "dy is ", dy.rows(), "x",
                                      dy.cols(), ", expected ", cache.y.rows(), "x", cache.y.cols(),
                                      "; call forward with this cache first");
    // forward was: y = x₁ + mlp(norm2(x₁))
    const Matrix& dh2 = mlp_.backward(dy, cache.mlp);
    norm2_.backward_add(dh2, cache.norm2, dy, cache.dx1);  // dx₁ = dy + norm2'(dh2)
    // forward was: x₁ = x + attn(norm1(x))
    const Matrix& dh1 = attn_.backward(cache.dx1, cache.attn);
    norm1_.backward_add(dh1, cache.norm1, cache.dx1, cache.dx);  // dx = dx₁ + norm1'(dh1)
    return cache.dx;
  }

  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    norm1_.zero_grad();
    attn_.zero_grad();
    norm2_.zero_grad();
    mlp_.zero_grad();
  }
  /// norm1.*, attn.qkv.*, attn.proj.*, norm2.*, mlp.fc1.*, mlp.fc2.* (state_dict order).
  std::vector<Parameter<Scalar>> parameters() {
    auto p = norm1_.parameters();
    detail::append(p, attn_.parameters());
    detail::append(p, norm2_.parameters());
    detail::append(p, mlp_.parameters());
    return p;
  }
  LayerNorm<Scalar, Backend>& norm1() { return norm1_; }
  LayerNorm<Scalar, Backend>& norm2() { return norm2_; }
  MultiHeadAttention<Scalar, Backend>& attn() { return attn_; }
  Mlp<Scalar, Backend>& mlp() { return mlp_; }

 private:
  // out = a + b (N × C), rows split over the backend's threads (a residual of the block).
  template <class DA>
  static void add_rows(const Eigen::MatrixBase<DA>& a, const Matrix& b, Matrix& out) {
    detail::ensure_shape(out, b.rows(), b.cols());
    Backend::parallel_for(b.rows(), [&](std::ptrdiff_t r0, std::ptrdiff_t r1, unsigned) {
      out.middleRows(r0, r1 - r0) = a.middleRows(r0, r1 - r0) + b.middleRows(r0, r1 - r0);
    });
  }
  static Eigen::Index hidden(Eigen::Index dim, double ratio) {
    const auto hdim = Eigen::Index(std::lround(double(dim) * ratio));
    if (!(ratio > 0) || hdim < 1)
      detail::raise<invalid_argument>("TransformerBlock", "mlp_ratio must give a hidden width ",
                                      ">= 1, got ", ratio);
    return hdim;
  }
  LayerNorm<Scalar, Backend> norm1_;
  MultiHeadAttention<Scalar, Backend> attn_;
  LayerNorm<Scalar, Backend> norm2_;
  Mlp<Scalar, Backend> mlp_;
};

}  // namespace gmap::nn
