/// @file
/// gmap::nn::ReLU: y = max(x, 0) elementwise.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// Rectified linear unit y = max(x, 0); the derivative at 0 is taken as 0 (as PyTorch).
/// No parameters; load/zero_grad/parameters exist for the common layer interface.
template <class Scalar, class Backend = backend::Cpu>
class ReLU {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The output (its sign pattern is the mask backward needs).
  struct Cache {
    Matrix y, dx;
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}
  /// @param[in] x N × C  @return N × C (reference to cache.y)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    cache.y = x.cwiseMax(Scalar(0));
    return cache.y;
  }
  /// dx = dy ⊙ [y > 0].  @param[in] dy N × C  @return dx (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("ReLU::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols());
    // forward was: y = max(x, 0)
    cache.dx = (cache.y.array() > Scalar(0)).select(dy.array(), Scalar(0)).matrix();
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
