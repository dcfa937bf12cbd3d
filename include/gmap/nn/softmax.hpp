/// @file
/// gmap::nn::Softmax: row-wise softmax, numerically stable.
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

namespace gmap::detail {
/// In-place row-wise softmax of rows [b, e) of `m`: subtract the row maximum before exp so that
/// no exp overflows (the result is unchanged since softmax is shift-invariant).
template <class M>
void softmax_rows_inplace(M& m, Eigen::Index b, Eigen::Index e) {
  using Scalar = typename M::Scalar;
  using std::exp;
  for (Eigen::Index i = b; i < e; ++i) {
    auto r = m.row(i);
    const Scalar mx = r.maxCoeff();
    if constexpr (std::is_same_v<Scalar, float> || std::is_same_v<Scalar, double>) {
      r = (r.array() - mx).exp();
    } else {
      for (Eigen::Index j = 0; j < r.cols(); ++j) r(j) = exp(r(j) - mx);
    }
    r /= r.sum();
  }
}
}  // namespace gmap::detail

namespace gmap::nn {

/// y_ij = exp(x_ij − max_j x_ij) / Σ_k exp(x_ik − max_j x_ij) over each row (the channels).
template <class Scalar, class Backend = backend::Cpu>
class Softmax {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The output (backward needs only y).
  struct Cache {
    Matrix y, dx;
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}
  /// @param[in] x N × C (C ≥ 1)  @return N × C rows summing to 1 (reference to cache.y)
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache) const {
    if (x.cols() < 1) detail::raise<invalid_argument>("Softmax::forward", "input has no columns");
    cache.y = x;
    Backend::parallel_for(x.rows(), [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      detail::softmax_rows_inplace(cache.y, b, e);
    });
    return cache.y;
  }
  /// dx = y ⊙ (dy − Σ_j dy_j·y_j) per row.  @param[in] dy N × C  @return dx (cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.y.rows() || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("Softmax::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.y.rows(), "x", cache.y.cols());
    // forward was: y = exp(x − max) / Σ exp(x − max)
    cache.dx = dy;
    for (Eigen::Index i = 0; i < dy.rows(); ++i) {
      const Scalar s = cache.dx.row(i).dot(cache.y.row(i));
      cache.dx.row(i) = cache.y.row(i).cwiseProduct((cache.dx.row(i).array() - s).matrix());
    }
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
