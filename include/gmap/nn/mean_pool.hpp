/// @file
/// gmap::nn::MeanPool: channel-wise mean over all rows or over groups of rows.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/max_pool.hpp"

namespace gmap::nn {

/// y(g, c) = (1/K)·Σ_{k<K} x(g·K + k, c) for G groups of K consecutive rows.
template <class Scalar, class Backend = backend::Cpu>
class MeanPool {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// Input row count and group count.
  struct Cache {
    Eigen::Index rows = 0, groups = 0;
    Matrix y, dx;
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}
  /// @param[in] x (G·K) × C  @param[in] groups G  @return G × C (reference to cache.y)
  /// @throws gmap::invalid_argument when G does not divide the rows
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache,
                        Eigen::Index groups = 1) const {
    const Eigen::Index k = detail::group_size("MeanPool::forward", x.rows(), groups);
    cache.rows = x.rows();
    cache.groups = groups;
    detail::ensure_shape(cache.y, groups, x.cols());
    for (Eigen::Index g = 0; g < groups; ++g)
      cache.y.row(g) = x.middleRows(g * k, k).colwise().sum() / Scalar(k);
    return cache.y;
  }
  /// dx(g·K + k, c) = dy(g, c)/K.  @param[in] dy G × C  @return (G·K) × C (cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.groups || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("MeanPool::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.groups, "x", cache.y.cols());
    const Eigen::Index k = cache.rows / cache.groups;
    detail::ensure_shape(cache.dx, cache.rows, dy.cols());
    // forward was: y_g = mean of the group's rows
    for (Eigen::Index g = 0; g < cache.groups; ++g)
      cache.dx.middleRows(g * k, k) = (dy.row(g) / Scalar(k)).replicate(k, 1);
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
