/// @file
/// gmap::nn::MaxPool: channel-wise maximum over all rows or over groups of rows, remembering
/// the argmax for the backward pass.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <string>
#include <type_traits>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::detail {
/// Checks rows % groups == 0 and returns K = rows / groups.
inline Eigen::Index group_size(const char* fn, Eigen::Index rows, Eigen::Index groups) {
  if (groups < 1 || rows < groups || rows % groups != 0)
    raise<invalid_argument>(fn, "cannot split ", rows, " rows into ", groups,
                            " equal groups; pass (G·K) rows with groups = G >= 1");
  return rows / groups;
}
}  // namespace gmap::detail

namespace gmap::nn {

/// y(g, c) = max_{k < K} x(g·K + k, c) for G groups of K consecutive rows (groups = 1: the max
/// over all rows, PointNet's symmetric function). Ties go to the first row, as torch.max.
template <class Scalar, class Backend = backend::Cpu>
class MaxPool {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  using IndexMatrix = Eigen::Matrix<Eigen::Index, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  /// The argmax rows (absolute row indices into x) and the input row count.
  struct Cache {
    IndexMatrix argmax;  ///< G × C
    Eigen::Index rows = 0;
    Matrix y, dx;
    Matrix row_of_max;  ///< G × C scratch: the argmax row within its group, as a Scalar
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}

  /// @param[in] x      (G·K) × C
  /// @param[in] groups G ≥ 1 dividing x.rows()
  /// @return G × C (reference to cache.y)
  /// @throws gmap::invalid_argument when G does not divide the rows
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, Cache& cache,
                        Eigen::Index groups = 1) const {
    const Eigen::Index k = detail::group_size("MaxPool::forward", x.rows(), groups);
    const Eigen::Index c = x.cols();
    detail::ensure_shape(cache.argmax, groups, c);
    detail::ensure_shape(cache.y, groups, c);
    cache.rows = x.rows();
    using D = std::remove_cvref_t<Derived>;
    if constexpr (std::is_floating_point_v<Scalar> && std::is_same_v<typename D::Scalar, Scalar> &&
                  bool(D::Flags & Eigen::DirectAccessBit) && bool(D::Flags & Eigen::RowMajorBit)) {
      // Rows in memory: a branch-free inner loop over the channels that the compiler vectorises,
      // the winning row kept as a Scalar (exact: K < 2^24) and converted once per group.
      detail::ensure_shape(cache.row_of_max, groups, c);
      const Scalar* xd = x.derived().data();
      const Eigen::Index ld = x.derived().outerStride();
      Backend::parallel_for(groups, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
        for (std::ptrdiff_t g = b; g < e; ++g) {
          Scalar* __restrict y = cache.y.row(g).data();
          Scalar* __restrict a = cache.row_of_max.row(g).data();
          const Scalar* x0 = xd + g * k * ld;
          for (Eigen::Index j = 0; j < c; ++j) y[j] = x0[j], a[j] = Scalar(0);
          for (Eigen::Index r = 1; r < k; ++r) {
            const Scalar* __restrict xr = x0 + r * ld;
            const Scalar rr = Scalar(r);
            for (Eigen::Index j = 0; j < c; ++j) {
              const bool gt = xr[j] > y[j];  // strict: ties keep the first row, as torch.max
              y[j] = gt ? xr[j] : y[j];
              a[j] = gt ? rr : a[j];
            }
          }
          for (Eigen::Index j = 0; j < c; ++j) cache.argmax(g, j) = g * k + Eigen::Index(a[j]);
        }
      });
      return cache.y;
    }
    Backend::parallel_for(groups, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      for (std::ptrdiff_t g = b; g < e; ++g) {
        cache.y.row(g) = x.row(g * k);
        cache.argmax.row(g).setConstant(g * k);
        for (Eigen::Index r = g * k + 1; r < (g + 1) * k; ++r)
          for (Eigen::Index j = 0; j < c; ++j)
            if (x(r, j) > cache.y(g, j)) {
              cache.y(g, j) = x(r, j);
              cache.argmax(g, j) = r;
            }
      }
    });
    return cache.y;
  }

  /// dx(argmax(g, c), c) = dy(g, c), zero elsewhere.
  /// @param[in] dy G × C  @return (G·K) × C (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != cache.argmax.rows() || dy.cols() != cache.argmax.cols())
      detail::raise<invalid_argument>("MaxPool::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.argmax.rows(), "x", cache.argmax.cols());
    detail::ensure_shape(cache.dx, cache.rows, dy.cols());
    cache.dx.setZero();
    // forward was: y(g, c) = x(argmax(g, c), c)
    for (Eigen::Index g = 0; g < dy.rows(); ++g)
      for (Eigen::Index j = 0; j < dy.cols(); ++j) cache.dx(cache.argmax(g, j), j) += dy(g, j);
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
