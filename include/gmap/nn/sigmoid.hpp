/// @file
/// gmap::nn::Sigmoid: the logistic function y = 1/(1 + e^{−x}), elementwise.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// Elementwise logistic sigmoid y = σ(x) = 1/(1 + e^{−x}) (torch.sigmoid), e.g. the joint-state
/// and type probabilities of Para-Net (eq. 10). Evaluated overflow-safe: e^{−|x|} is the only
/// exponential taken, so it lies in (0, 1] for every x, σ(x) = 1/(1 + e^{−x}) for x ≥ 0 and
/// σ(x) = e^{x}/(1 + e^{x}) for x < 0; no inf/inf or 1/inf for large |x| (σ(±1000) = 1, 0).
/// No parameters; load/zero_grad/parameters exist for the common layer interface.
template <class Scalar, class Backend = backend::Cpu>
class Sigmoid {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The output (σ' = y(1 − y) needs nothing else).
  struct Cache {
    Matrix y;   ///< N × C, the output
    Matrix dx;  ///< N × C, the input gradient of the last backward
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// y = σ(x).
  /// @param[in]  x     N × C, any finite or infinite values
  /// @param[out] cache holds the output
  /// @return N × C in [0, 1] (reference to cache.y, valid until the next forward with this cache)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    // x: (N, C) -> y: (N, C)
    using std::exp;
    detail::ensure_shape(cache.y, x.rows(), x.cols());
    for (Eigen::Index i = 0; i < x.rows(); ++i)
      for (Eigen::Index j = 0; j < x.cols(); ++j) {
        const Scalar v = Scalar(x(i, j));
        const Scalar e = exp(v >= Scalar(0) ? Scalar(-v) : v);  // e^{−|x|} ∈ (0, 1]
        cache.y(i, j) = v >= Scalar(0) ? Scalar(1) / (Scalar(1) + e) : e / (Scalar(1) + e);
      }
    return cache.y;
  }

  /// dx = dy ⊙ y ⊙ (1 − y); a fresh gradient (no parameters, nothing accumulates).
  /// @param[in] dy N × C, gradient of the loss w.r.t. y
  /// @param[in,out] cache from the matching forward
  /// @return N × C (reference to cache.dx)
  /// @throws gmap::invalid_argument when dy's shape differs from the forward output (or forward
  ///         was not called with this cache)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("Sigmoid::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols(),
                                      "; call forward with this cache first");
    detail::ensure_shape(cache.dx, dy.rows(), dy.cols());
    // forward was: y = 1/(1 + e^{−x})   =>   dy/dx = y(1 − y)
    cache.dx.array() =
        dy.array().template cast<Scalar>() * cache.y.array() * (Scalar(1) - cache.y.array());
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
