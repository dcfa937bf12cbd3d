/// @file
/// gmap::nn::MultiHeadAttention: self-attention with a fused qkv projection (timm's Attention).
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/backend/detail/attention_avx512.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/softmax.hpp"

namespace gmap::nn {

/// Multi-head self-attention (Vaswani et al. 2017, eq. 1–2), as timm/Point-MAE's `Attention`:
/// [Q | K | V] = x·W_qkvᵀ + b_qkv (columns: q, k, v, each H heads of D = C/H),
/// O_h = softmax(Q_h·K_hᵀ/√D)·V_h, y = [O_1 … O_H]·W_projᵀ + b_proj.
/// B sequences of T tokens are stacked as (B·T) × C and attend only within their sequence;
/// the B·H (sequence, head) pairs run in parallel through Backend::parallel_for.
///
/// With float, backend::Cpu and an AVX-512 target the core is fused per block of query rows
/// (backend/detail/attention_avx512.hpp). In evaluation mode the forward keeps only each score
/// row's log-sum-exp, so no (B·H·T) × T matrix is stored, and a backward recomputes the
/// probabilities; in training mode (train()) the forward stores P and the backward reuses it
/// (Cache::keep_probabilities overrides either). Other instantiations always store P.
///
/// Parameters: `qkv.weight` (3C × C), `qkv.bias` (3C,) when qkv_bias, `proj.weight` (C × C),
/// `proj.bias` (C,).
template <class Scalar, class Backend = backend::Cpu>
class MultiHeadAttention {
  GMAP_NN_CHECK_BACKEND(Backend);
  // The fused AVX-512 core applies (when compiled in) to float on backend::Cpu.
  static constexpr bool fused =
      std::is_same_v<Scalar, float> && std::is_same_v<Backend, backend::Cpu>;

 public:
  using Matrix = RowMatrix<Scalar>;
  /// Saved by forward: the projections' caches and the attention probabilities.
  struct Cache {
    typename Linear<Scalar, Backend>::Cache qkv, proj;
    Matrix p;     ///< (B·H·T) × T, softmax probabilities, block (b·H + h) per sequence and head
                  ///< (fused path: empty, or with keep_probabilities its rows padded to
                  ///< detail::avx512::attention_score_stride(T) columns, the padding unspecified)
    Matrix dp;    ///< same shape, backward workspace (empty on the fused path)
    Matrix lse;   ///< (B·H·T) × 1, log-sum-exp of each score row (fused path only)
    Matrix dqkv;  ///< (B·T) × 3C, backward workspace
    Eigen::Index batch = 1;
    /// Fused path only (the other paths always store P): whether forward keeps the
    /// probabilities in `p` so that backward reads them instead of recomputing Q·Kᵀ and its
    /// exponentials. Unset (the default): kept in training mode (train(true), as PyTorch's
    /// autograd saves softmax's output), not in evaluation mode, so that inference never holds
    /// them. true / false override the mode, e.g. false to train with less memory. Keeping
    /// costs B·H·T² floats (6 MiB for one sequence of T = 512 with 6 heads); the attention
    /// core's backward is then ~20% faster, and a whole TransformerBlock's forward+backward
    /// 2–3% faster on 2 threads (benchmarks/nn/README.md).
    std::optional<bool> keep_probabilities;
    bool p_kept = false;  ///< set by forward: whether `p` holds this forward's kept P
  };

  /// @param dim      C, divisible by heads
  /// @param heads    H ≥ 1
  /// @param qkv_bias whether qkv has a bias (timm: True; Point-MAE's configs: False)
  /// @throws gmap::invalid_argument when H does not divide C
  MultiHeadAttention(Eigen::Index dim, Eigen::Index heads, bool qkv_bias = true)
      : c_(dim), h_(heads), qkv_(check(dim, heads), 3 * dim, qkv_bias), proj_(dim, dim, true) {
    set_prefix("");
  }

  /// Loads prefix + "qkv.*" and prefix + "proj.*".
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    qkv_.load(weights, prefix + "qkv.");
    proj_.load(weights, prefix + "proj.");
  }
  /// Sets the name prefix used by parameters().
  void set_prefix(const std::string& prefix) {
    qkv_.set_prefix(prefix + "qkv.");
    proj_.set_prefix(prefix + "proj.");
  }

  /// Training mode (on) or evaluation mode (off, the initial mode, as for BatchNorm1d): only
  /// what the forward keeps for the backward differs (Cache::keep_probabilities), never the
  /// results; backward works after a forward in either mode.
  void train(bool on = true) { training_ = on; }
  bool training() const { return training_; }

  /// @param[in]  x     (B·T) × C, B sequences of T tokens
  /// @param[out] cache saved for backward
  /// @param[in]  batch B ≥ 1 dividing x.rows()
  /// @return (B·T) × C (reference into the cache)
  /// @throws gmap::invalid_argument for a shape mismatch
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache,
                        Eigen::Index batch = 1) const {
    // x: (B·T, C) -> qkv: (B·T, 3C) -> per (b, h): S = Q·Kᵀ/√D (T, T) -> y: (B·T, C)
    if (x.cols() != c_)
      detail::raise<invalid_argument>("MultiHeadAttention::forward", "input has ", x.cols(),
                                      " columns, expected ", c_);
    if (batch < 1 || x.rows() % batch != 0 || x.rows() == 0)
      detail::raise<invalid_argument>("MultiHeadAttention::forward", "cannot split ", x.rows(),
                                      " rows into ", batch, " sequences");
    cache.qkv.x = x;
    return forward_cached(cache, batch);
  }

  /// forward() on the input already stored in `cache.qkv.x` ((B·T) × C), e.g. swapped in by the
  /// caller instead of copied (TransformerBlock does so with norm1's output).
  /// @throws gmap::invalid_argument as forward()
  const Matrix& forward_cached(Cache& cache, Eigen::Index batch = 1) const {
    heads_forward(cache, batch, "MultiHeadAttention::forward_cached");
    return proj_forward_inplace(cache.proj);
  }

  /// out = residual + forward_cached(cache, batch), the residual sum fused into proj's store
  /// where the backend can (TransformerBlock's x + attn(norm1(x))); cache.proj.y is then not
  /// written. residual: (B·T) × C, another matrix than `out`.
  /// @throws gmap::invalid_argument as forward(), or for a residual of another shape
  const Matrix& forward_cached_residual(Cache& cache, Eigen::Index batch, const Matrix& residual,
                                        Matrix& out) const {
    heads_forward(cache, batch, "MultiHeadAttention::forward_cached_residual");
    const Matrix& o = cache.proj.x;
    if (residual.rows() != o.rows() || residual.cols() != c_ || &residual == &out)
      detail::raise<invalid_argument>("MultiHeadAttention::forward_cached_residual", "residual is ",
                                      residual.rows(), "x", residual.cols(), ", expected ",
                                      o.rows(), "x", c_, " and another matrix than out");
    if constexpr (detail::fused_epilogue<Backend, Scalar>) {
      Backend::linear_epilogue(o, proj_.weight(), &proj_.bias(), &residual, out, nullptr);
    } else {
      const Matrix& y = proj_forward_inplace(cache.proj);
      detail::ensure_shape(out, y.rows(), y.cols());
      out = residual + y;
    }
    return out;
  }

  /// Backward; ACCUMULATES into the qkv and proj gradients.
  /// dV = Pᵀ·dO, dP = dO·Vᵀ, dS = P ⊙ (dP − rowsum(P ⊙ dP)), dQ = dS·K/√D, dK = dSᵀ·Q/√D.
  /// @param[in] dy (B·T) × C  @return dx, (B·T) × C (reference into the cache)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    if (dy.rows() != cache.proj.x.rows() || dy.cols() != c_)
      detail::raise<invalid_argument>("MultiHeadAttention::backward", "dy is ", dy.rows(), "x",
                                      dy.cols(), ", expected ", cache.proj.x.rows(), "x", c_,
                                      "; call forward with this cache first");
    using std::sqrt;
    const Eigen::Index batch = cache.batch, t = dy.rows() / batch, d = c_ / h_;
    const Scalar scale = Scalar(1) / sqrt(Scalar(d));
    const Matrix& dout = proj_.backward(dy, cache.proj);
    const Matrix& qkv = cache.qkv.y;
    detail::ensure_shape(cache.dqkv, batch * t, 3 * c_);
#if defined(GMAP_HAS_SGEMM_AVX512)
    if constexpr (fused) {
      const bool kept = cache.p_kept && cache.p.rows() == batch * h_ * t &&
                        cache.p.cols() == detail::avx512::attention_score_stride(t);
      detail::avx512::attention_backward(batch, t, c_, h_, qkv.data(), cache.proj.x.data(),
                                         dout.data(), cache.lse.data(),
                                         kept ? cache.p.data() : nullptr, cache.dqkv.data());
      return qkv_.backward(cache.dqkv, cache.qkv);
    }
#endif
    detail::ensure_shape(cache.dp, cache.p.rows(), t);
    Backend::parallel_for(batch * h_, [&](std::ptrdiff_t b0, std::ptrdiff_t e0, unsigned) {
      for (std::ptrdiff_t bh = b0; bh < e0; ++bh) {
        const auto [b, h, q, k, v, p] = head(qkv, cache.p, bh, t);
        auto dp = cache.dp.middleRows(bh * t, t);
        auto dO = dout.block(b * t, h * d, t, d);
        // forward was: O = P·V
        Backend::gemm(p, true, dO, false, Scalar(1), Scalar(0),
                      cache.dqkv.block(b * t, 2 * c_ + h * d, t, d));
        Backend::gemm(dO, false, v, true, Scalar(1), Scalar(0), dp);
        // forward was: P = softmax(S) row-wise
        for (Eigen::Index i = 0; i < t; ++i) {
          const Scalar s = p.row(i).dot(dp.row(i));
          dp.row(i) = p.row(i).cwiseProduct((dp.row(i).array() - s).matrix());
        }
        // forward was: S = Q·Kᵀ·scale
        Backend::gemm(dp, false, k, false, scale, Scalar(0), cache.dqkv.block(b * t, h * d, t, d));
        Backend::gemm(dp, true, q, false, scale, Scalar(0),
                      cache.dqkv.block(b * t, c_ + h * d, t, d));
      }
    });
    return qkv_.backward(cache.dqkv, cache.qkv);
  }

  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    qkv_.zero_grad();
    proj_.zero_grad();
  }
  /// qkv.weight, qkv.bias, proj.weight, proj.bias.
  std::vector<Parameter<Scalar>> parameters() {
    auto p = qkv_.parameters();
    detail::append(p, proj_.parameters());
    return p;
  }
  Linear<Scalar, Backend>& qkv() { return qkv_; }
  Linear<Scalar, Backend>& proj() { return proj_; }
  Eigen::Index dim() const { return c_; }
  Eigen::Index heads() const { return h_; }

 private:
  static Eigen::Index check(Eigen::Index dim, Eigen::Index heads) {
    if (dim < 1 || heads < 1 || dim % heads != 0)
      detail::raise<invalid_argument>("MultiHeadAttention", "dim ", dim,
                                      " must be a positive multiple of heads ", heads);
    return dim;
  }
  // Head h of sequence b (bh = b·H + h, sequences of t rows): b, h, its Q, K and V columns of
  // qkv (t × D each) and its t × t block of the probabilities p.
  template <class QKV, class P>
  auto head(const QKV& qkv, P& probabilities, Eigen::Index bh, Eigen::Index t) const {
    const Eigen::Index b = bh / h_, h = bh % h_, d = c_ / h_;
    struct Views {
      Eigen::Index b, h;
      decltype(qkv.block(0, 0, 0, 0)) q, k, v;
      decltype(probabilities.middleRows(0, 0)) p;
    };
    return Views{b,
                 h,
                 qkv.block(b * t, h * d, t, d),
                 qkv.block(b * t, c_ + h * d, t, d),
                 qkv.block(b * t, 2 * c_ + h * d, t, d),
                 probabilities.middleRows(bh * t, t)};
  }
  // qkv = qkv(cache.qkv.x), then every head's output into cache.proj.x ((B·T) × C).
  void heads_forward(Cache& cache, Eigen::Index batch, const char* who) const {
    const Matrix& x = cache.qkv.x;
    if (x.cols() != c_)
      detail::raise<invalid_argument>(who, "cache.qkv.x has ", x.cols(), " columns, expected ", c_);
    if (batch < 1 || x.rows() % batch != 0 || x.rows() == 0)
      detail::raise<invalid_argument>(who, "cannot split ", x.rows(), " rows into ", batch,
                                      " sequences");
    using std::sqrt;
    const Eigen::Index t = x.rows() / batch, d = c_ / h_;
    const Scalar scale = Scalar(1) / sqrt(Scalar(d));
    cache.batch = batch;
    const Matrix& qkv = qkv_.forward_cached(cache.qkv);
    Matrix& o = cache.proj.x;  // the heads' outputs are proj's input: write them in place
    detail::ensure_shape(o, batch * t, c_);
#if defined(GMAP_HAS_SGEMM_AVX512)
    if constexpr (fused) {
      detail::ensure_shape(cache.lse, batch * h_ * t, 1);
      float* keep = nullptr;
      cache.p_kept = cache.keep_probabilities.value_or(training_);
      if (cache.p_kept) {
        detail::ensure_shape(cache.p, batch * h_ * t, detail::avx512::attention_score_stride(t));
        keep = cache.p.data();
      }
      detail::avx512::attention_forward(batch, t, c_, h_, qkv.data(), o.data(), cache.lse.data(),
                                        keep);
      return;
    }
#endif
    detail::ensure_shape(cache.p, batch * h_ * t, t);
    Backend::parallel_for(batch * h_, [&](std::ptrdiff_t b0, std::ptrdiff_t e0, unsigned) {
      for (std::ptrdiff_t bh = b0; bh < e0; ++bh) {
        auto [b, h, q, k, v, p] = head(qkv, cache.p, bh, t);
        Backend::gemm(q, false, k, true, scale, Scalar(0), p);
        detail::softmax_rows_inplace(p, 0, t);
        Backend::gemm(p, false, v, false, Scalar(1), Scalar(0), o.block(b * t, h * d, t, d));
      }
    });
  }

  // proj.forward on its own cached input (already written by the heads), without a copy.
  const Matrix& proj_forward_inplace(typename Linear<Scalar, Backend>::Cache& pc) const {
    detail::ensure_shape(pc.y, pc.x.rows(), c_);
    detail::gemm_bias<Backend>(pc.x, proj_.weight(), proj_.bias(), pc.y);
    return pc.y;
  }

  Eigen::Index c_, h_;
  Linear<Scalar, Backend> qkv_, proj_;
  bool training_ = false;
};

}  // namespace gmap::nn
