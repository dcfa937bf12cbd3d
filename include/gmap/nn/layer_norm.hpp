/// @file
/// gmap::nn::LayerNorm: per-row normalization with a learned affine (torch.nn.LayerNorm(C)).
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/backend/detail/layer_norm_avx512.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// y = (x − μ)·rstd·γ + β per row, μ and σ² the row's mean and biased variance,
/// rstd = 1/√(σ² + eps) (Ba, Kiros & Hinton 2016).
///
/// Parameters: `weight` γ and `bias` β, both 1 × C (PyTorch shape (C,)).
template <class Scalar, class Backend = backend::Cpu>
class LayerNorm {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// Saved by forward: the normalized input and the per-row 1/σ.
  struct Cache {
    Matrix xhat;     ///< N × C, (x − μ)·rstd
    Matrix rstd;     ///< N × 1
    Matrix y;        ///< N × C
    Matrix dx;       ///< N × C
    Matrix partial;  ///< backward workspace (AVX-512 path: per row block, dγ and dβ partial sums)
  };

  /// @param channels C ≥ 1
  /// @param eps      added to the variance (PyTorch's default 1e-5; timm's ViT uses 1e-6)
  /// @throws gmap::invalid_argument when C < 1 or eps ≤ 0
  explicit LayerNorm(Eigen::Index channels, double eps = 1e-5) : c_(channels), eps_(eps) {
    if (c_ < 1 || !(eps > 0))
      detail::raise<invalid_argument>("LayerNorm", "need channels >= 1 and eps > 0, got ", c_,
                                      " and ", eps);
    weight_ = Matrix::Ones(1, c_);
    bias_ = Matrix::Zero(1, c_);
    dweight_ = Matrix::Zero(1, c_);
    dbias_ = Matrix::Zero(1, c_);
  }

  /// Loads prefix + "weight" and prefix + "bias", both (C,).
  /// @throws gmap::runtime_error naming a missing or mis-shaped tensor
  void load(const io::TensorMap& weights, const std::string& prefix = "") {
    prefix_ = prefix;
    detail::load_tensor(weights, prefix + "weight", weight_, 1, c_, "LayerNorm::load");
    detail::load_tensor(weights, prefix + "bias", bias_, 1, c_, "LayerNorm::load");
  }
  /// Sets the name prefix used by parameters().
  void set_prefix(const std::string& prefix) { prefix_ = prefix; }

  /// @param[in] x N × C  @return N × C (reference to cache.y)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    // x: (N, C) -> y: (N, C); cache.rstd: (N, 1)
    if (x.cols() != c_)
      detail::raise<invalid_argument>("LayerNorm::forward", "input has ", x.cols(),
                                      " columns, expected ", c_);
    const Eigen::Index n = x.rows();
    detail::ensure_shape(cache.xhat, n, c_);
    detail::ensure_shape(cache.rstd, n, 1);
    detail::ensure_shape(cache.y, n, c_);
    Backend::parallel_for(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      using std::sqrt;
      for (std::ptrdiff_t i = b; i < e; ++i) {
        const Scalar mean = x.row(i).sum() / Scalar(c_);
        cache.xhat.row(i) = x.row(i).array() - mean;
        const Scalar var = cache.xhat.row(i).squaredNorm() / Scalar(c_);
        const Scalar rstd = Scalar(1) / sqrt(var + Scalar(eps_));
        cache.rstd(i, 0) = rstd;
        cache.xhat.row(i) *= rstd;
        cache.y.row(i) = cache.xhat.row(i).cwiseProduct(weight_) + bias_;
      }
    });
    return cache.y;
  }

  /// Backward; ACCUMULATES dγ += Σ dy⊙x̂, dβ += Σ dy.
  /// dx = rstd·(dx̂ − mean(dx̂) − x̂·mean(dx̂⊙x̂)) with dx̂ = dy⊙γ.
  /// @param[in] dy N × C  @return dx, N × C (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) {
    backward_impl<false>(dy, cache, dy, cache.dx, "LayerNorm::backward");
    return cache.dx;
  }

  /// out = residual + backward(dy, cache), the sum taken in the same pass (a pre-norm block's
  /// x + f(norm(x)) backward: ∂/∂x = dy_out + LayerNorm's dx); cache.dx is not written.
  /// residual: N × C, another matrix than `out`; out is resized.
  /// @throws gmap::invalid_argument for a shape mismatch or aliasing
  template <class Derived, class DerivedR>
  const Matrix& backward_add(const Eigen::MatrixBase<Derived>& dy, Cache& cache,
                             const Eigen::MatrixBase<DerivedR>& residual, Matrix& out) {
    if (residual.rows() != cache.xhat.rows() || residual.cols() != c_ ||
        static_cast<const void*>(&residual.derived()) == static_cast<const void*>(&out))
      detail::raise<invalid_argument>("LayerNorm::backward_add", "residual is ", residual.rows(),
                                      "x", residual.cols(), ", expected ", cache.xhat.rows(), "x",
                                      c_, " and another matrix than out");
    backward_impl<true>(dy, cache, residual, out, "LayerNorm::backward_add");
    return out;
  }

  /// Resets the accumulated gradients to zero.
  void zero_grad() {
    dweight_.setZero();
    dbias_.setZero();
  }
  /// `weight` and `bias`.
  std::vector<Parameter<Scalar>> parameters() {
    return {detail::make_parameter(prefix_ + "weight", weight_, dweight_, {c_}),
            detail::make_parameter(prefix_ + "bias", bias_, dbias_, {c_})};
  }
  Matrix& weight() { return weight_; }
  Matrix& bias() { return bias_; }
  const Matrix& weight_grad() const { return dweight_; }
  const Matrix& bias_grad() const { return dbias_; }
  Eigen::Index channels() const { return c_; }
  double eps() const { return eps_; }

 private:
  // out = (with_residual ? residual : 0) + dx, accumulating dγ and dβ.
  template <bool with_residual, class Derived, class DerivedR>
  void backward_impl(const Eigen::MatrixBase<Derived>& dy, Cache& cache,
                     const Eigen::MatrixBase<DerivedR>& residual, Matrix& out, const char* who) {
    if (dy.rows() != cache.xhat.rows() || dy.cols() != c_)
      detail::raise<invalid_argument>(who, "dy is ", dy.rows(), "x", dy.cols(), ", expected ",
                                      cache.xhat.rows(), "x", c_,
                                      "; call forward with this cache first");
    const Eigen::Index n = dy.rows();
    detail::ensure_shape(out, n, c_);
#if defined(GMAP_HAS_SGEMM_AVX512)
    if constexpr (std::is_same_v<Scalar, float> && std::is_same_v<Backend, backend::Cpu> &&
                  std::is_same_v<Derived, Matrix> &&
                  (!with_residual || std::is_same_v<DerivedR, Matrix>)) {
      // One pass per row block (dx and the partial sums of dγ, dβ from the same loads), the
      // blocks' partial sums added at the end: a fixed split, so the sums do not depend on the
      // number of threads.
      constexpr Eigen::Index kBlocks = 8;
      const Eigen::Index blocks = std::min(n, kBlocks);
      detail::ensure_shape(cache.partial, blocks, 2 * c_);
      Backend::parallel_for(blocks, [&](std::ptrdiff_t b0, std::ptrdiff_t b1, unsigned) {
        for (std::ptrdiff_t blk = b0; blk < b1; ++blk) {
          float* sums = cache.partial.row(blk).data();
          std::fill_n(sums, 2 * c_, 0.0f);
          detail::avx512::layer_norm_backward_rows(
              n * blk / blocks, n * (blk + 1) / blocks, c_, dy.derived().data(), cache.xhat.data(),
              cache.rstd.data(), weight_.data(),
              with_residual ? residual.derived().data() : nullptr, out.data(), sums, sums + c_);
        }
      });
      dweight_ += cache.partial.leftCols(c_).colwise().sum();
      dbias_ += cache.partial.rightCols(c_).colwise().sum();
      return;
    }
#endif
    // forward was: y = x̂·γ + β
    if constexpr (std::is_same_v<Derived, Matrix>) {
      detail::add_column_sums<Backend>(dy.derived(), &cache.xhat, dweight_, &dbias_);
    } else {
      dweight_ += dy.cwiseProduct(cache.xhat).colwise().sum();
      dbias_ += dy.colwise().sum();
    }
    Backend::parallel_for(n, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t i = b; i < e; ++i) {
        // forward was: x̂ = (x − μ)·rstd
        auto dxi = out.row(i);
        dxi = dy.row(i).cwiseProduct(weight_);  // dx̂
        const Scalar m1 = dxi.sum() / Scalar(c_);
        const Scalar m2 = dxi.dot(cache.xhat.row(i)) / Scalar(c_);
        if constexpr (with_residual)
          dxi = ((dxi.array() - m1 - cache.xhat.row(i).array() * m2) * cache.rstd(i, 0) +
                 residual.row(i).array())
                    .matrix();
        else
          dxi = (dxi.array() - m1 - cache.xhat.row(i).array() * m2) * cache.rstd(i, 0);
      }
    });
  }

  Eigen::Index c_;
  double eps_;
  Matrix weight_, bias_, dweight_, dbias_;
  std::string prefix_;
};

}  // namespace gmap::nn
