/// @file
/// gmap::nn::L2Normalize: each row divided by its Euclidean norm (clamped below at ε).
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// Row-wise L2 normalization y_i = x_i / max(‖x_i‖, ε) (torch.nn.functional.normalize(x, dim=1,
/// eps=ε)): the unit joint-axis direction o of Para-Net (eq. 10 of the GMAP paper).
///
/// ε defaults to tol<Scalar>::eps_12() = √ε_mach (float 3.45e-4, double 1.49e-8), not PyTorch's
/// 1e-12: below √ε_mach the direction of a row is dominated by the rounding of whatever produced
/// it, and the gradient 1/‖x‖ of the unclamped branch would exceed 1/√ε_mach. In the clamped
/// branch (‖x_i‖ < ε) the layer is linear, y_i = x_i/ε, so a zero row gives a zero output and a
/// finite gradient, never NaN.
/// No parameters; load/zero_grad/parameters exist for the common layer interface.
template <class Scalar, class Backend = backend::Cpu>
class L2Normalize {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The output and the row norms.
  struct Cache {
    Matrix y;     ///< N × C, the output
    Matrix dx;    ///< N × C, the input gradient of the last backward
    Matrix norm;  ///< N × 1, ‖x_i‖ before the clamp
  };

  /// @param epsilon clamp ε > 0 on the norm (default √ε_mach of Scalar)
  /// @throws gmap::invalid_argument for ε ≤ 0 or NaN
  explicit L2Normalize(Scalar epsilon = Scalar(tol<Scalar>::eps_12())) : eps_(epsilon) {
    if (!(epsilon > Scalar(0)))
      detail::raise<invalid_argument>("L2Normalize", "epsilon must be > 0, got ", epsilon);
  }
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// y_i = x_i / max(‖x_i‖, ε).
  /// @param[in]  x     N × C, C ≥ 1
  /// @param[out] cache holds y and the norms
  /// @return N × C, unit rows where ‖x_i‖ ≥ ε (reference to cache.y)
  /// @throws gmap::invalid_argument when x has no columns
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    // x: (N, C) -> y: (N, C); norm: (N, 1)
    using std::sqrt;
    if (x.cols() < 1)
      detail::raise<invalid_argument>("L2Normalize::forward",
                                      "x has no columns; pass N × C rows with C ≥ 1");
    detail::ensure_shape(cache.y, x.rows(), x.cols());
    detail::ensure_shape(cache.norm, x.rows(), 1);
    for (Eigen::Index i = 0; i < x.rows(); ++i) {
      Scalar s = Scalar(0);
      for (Eigen::Index j = 0; j < x.cols(); ++j) s += Scalar(x(i, j)) * Scalar(x(i, j));
      const Scalar n = sqrt(s);
      cache.norm(i, 0) = n;
      const Scalar inv = Scalar(1) / (n > eps_ ? n : eps_);
      for (Eigen::Index j = 0; j < x.cols(); ++j) cache.y(i, j) = Scalar(x(i, j)) * inv;
    }
    return cache.y;
  }

  /// dx_i = (dy_i − y_i (y_i·dy_i)) / ‖x_i‖ where ‖x_i‖ > ε, dx_i = dy_i/ε in the clamped branch;
  /// a fresh gradient (nothing accumulates).
  /// @param[in] dy N × C  @return N × C (reference to cache.dx)
  /// @throws gmap::invalid_argument when dy's shape differs from the forward output
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols() ||
        cache.norm.rows() != cache.y.rows())
      detail::raise<invalid_argument>("L2Normalize::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols(),
                                      "; call forward with this cache first");
    detail::ensure_shape(cache.dx, dy.rows(), dy.cols());
    for (Eigen::Index i = 0; i < dy.rows(); ++i) {
      const Scalar n = cache.norm(i, 0);
      if (n > eps_) {
        // forward was: y = x/‖x‖   =>   dx = (I − y yᵀ) dy / ‖x‖
        Scalar ydy = Scalar(0);
        for (Eigen::Index j = 0; j < dy.cols(); ++j) ydy += cache.y(i, j) * Scalar(dy(i, j));
        for (Eigen::Index j = 0; j < dy.cols(); ++j)
          cache.dx(i, j) = (Scalar(dy(i, j)) - cache.y(i, j) * ydy) / n;
      } else {
        // forward was: y = x/ε   =>   dx = dy/ε
        for (Eigen::Index j = 0; j < dy.cols(); ++j) cache.dx(i, j) = Scalar(dy(i, j)) / eps_;
      }
    }
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
  /// The clamp ε on the norm.
  Scalar epsilon() const { return eps_; }

 private:
  Scalar eps_;
};

}  // namespace gmap::nn
