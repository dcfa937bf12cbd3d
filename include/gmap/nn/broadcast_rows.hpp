/// @file
/// gmap::nn::BroadcastRows: repeats each row of a matrix over a group of rows.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// y(b·N + n, :) = x(b, :) for n < N: a per-sample vector broadcast to each of the sample's N
/// points (the `expand` in eq. 6 of the GMAP paper, where the global feature M(f) + A(f) is
/// concatenated to every point feature f). backward sums each group of N rows.
/// No parameters; load/zero_grad/parameters exist for the common layer interface.
template <class Scalar, class Backend = backend::Cpu>
class BroadcastRows {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The group count and size.
  struct Cache {
    Eigen::Index groups = 0;          ///< B
    Eigen::Index rows_per_group = 0;  ///< N (0 before the first forward)
    Matrix y;                         ///< (B·N) × C, the output
    Matrix dx;                        ///< B × C, the input gradient of the last backward
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// @param[in]  x              B × C
  /// @param[in]  rows_per_group N ≥ 1
  /// @param[out] cache          holds the output
  /// @return (B·N) × C, row b·N + n = x.row(b) (reference to cache.y)
  /// @throws gmap::invalid_argument for N < 1
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Eigen::Index rows_per_group,
                        Cache& cache) const {
    // x: (B, C) -> y: (B·N, C)
    if (rows_per_group < 1)
      detail::raise<invalid_argument>("BroadcastRows::forward", "rows_per_group is ",
                                      rows_per_group, "; pass N >= 1 rows per group");
    const Eigen::Index n = rows_per_group;
    cache.groups = x.rows();
    cache.rows_per_group = n;
    detail::ensure_shape(cache.y, x.rows() * n, x.cols());
    for (Eigen::Index b = 0; b < x.rows(); ++b)
      for (Eigen::Index r = b * n; r < (b + 1) * n; ++r)
        cache.y.row(r) = x.row(b).template cast<Scalar>();
    return cache.y;
  }

  /// dx(b) = Σ_{n<N} dy(b·N + n); a fresh gradient (nothing accumulates).
  /// @param[in] dy (B·N) × C  @return B × C (reference to cache.dx)
  /// @throws gmap::invalid_argument when dy's shape differs from the forward output
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (cache.rows_per_group < 1 || dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("BroadcastRows::backward", "dy is ", dy.rows(), "x",
                                      dy.cols(), ", expected ", cache.y.rows(), "x", cache.y.cols(),
                                      "; call forward with this cache first");
    const Eigen::Index n = cache.rows_per_group;
    detail::ensure_shape(cache.dx, cache.groups, dy.cols());
    cache.dx.setZero();
    // forward was: y(b·N + n) = x(b)
    for (Eigen::Index b = 0; b < cache.groups; ++b)
      for (Eigen::Index r = b * n; r < (b + 1) * n; ++r)
        cache.dx.row(b) += dy.row(r).template cast<Scalar>();
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
