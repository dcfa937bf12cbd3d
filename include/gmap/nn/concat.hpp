/// @file
/// gmap::nn::Concat: concatenation of two activations along the channels.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// y = [a | b] (N × (Ca + Cb)), torch.cat([a, b], dim=-1); backward splits dy into da, db.
template <class Scalar, class Backend = backend::Cpu>
class Concat {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The split point and the gradient halves.
  struct Cache {
    Eigen::Index ca = 0;
    Matrix y, da, db;
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}
  /// @param[in] a N × Ca  @param[in] b N × Cb  @return N × (Ca + Cb) (reference to cache.y)
  /// @throws gmap::invalid_argument when the row counts differ
  template <class DerivedA, class DerivedB>
  const Matrix& forward(const Eigen::MatrixBase<DerivedA>& a, const Eigen::MatrixBase<DerivedB>& b,
                        Cache& cache) const {
    if (a.rows() != b.rows())
      detail::raise<invalid_argument>("Concat::forward", "row counts differ: ", a.rows(), " vs ",
                                      b.rows());
    cache.ca = a.cols();
    detail::ensure_shape(cache.y, a.rows(), a.cols() + b.cols());
    cache.y.leftCols(a.cols()) = a;
    cache.y.rightCols(b.cols()) = b;
    return cache.y;
  }
  /// da = dy[:, :Ca], db = dy[:, Ca:] (stored in cache.da / cache.db).
  /// @param[in] dy N × (Ca + Cb)  @return cache.da (cache.db holds the second half)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("Concat::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols());
    cache.da = dy.leftCols(cache.ca);
    cache.db = dy.rightCols(dy.cols() - cache.ca);
    return cache.da;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
