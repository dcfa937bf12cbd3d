/// @file
/// gmap::nn::Gather: selects rows by index (the token merge of the paper's eq. 4), from a list
/// of indices or from an m × k neighbour table.
/// Thread safety: a layer object is used by one thread at a time (forward and backward write its
/// caches' and gradients' storage); distinct objects are independent.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/geometry/detail/check.hpp"
#include "gmap/nn/detail/common.hpp"

namespace gmap::nn {

/// y(i, :) = x(index(i), :) (torch.index_select(x, 0, index)); indices may repeat, and backward
/// scatter-adds: dx(index(i), :) += dy(i, :).
template <class Scalar, class Backend = backend::Cpu>
class Gather {
  GMAP_NN_CHECK_BACKEND(Backend);

 public:
  using Matrix = RowMatrix<Scalar>;
  /// The indices and the input row count.
  struct Cache {
    std::vector<Eigen::Index> index;
    Eigen::Index rows = 0;
    Matrix y, dx;
  };
  /// No tensors to load.
  void load(const io::TensorMap&, const std::string& = "") {}
  /// @param[in] x     N × C
  /// @param[in] index M indices in [0, N) (any integer container with size() and operator[])
  /// @return M × C (reference to cache.y)
  /// @throws gmap::invalid_argument for an index out of range
  template <class Derived, class Indices>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, const Indices& index,
                        Cache& cache) const {
    const Eigen::Index m = Eigen::Index(index.size());
    cache.index.resize(std::size_t(m));
    cache.rows = x.rows();
    detail::ensure_shape(cache.y, m, x.cols());
    for (Eigen::Index i = 0; i < m; ++i) {
      const auto r = Eigen::Index(index[i]);
      if (r < 0 || r >= x.rows())
        detail::raise<invalid_argument>("Gather::forward", "index ", r, " at position ", i,
                                        " is outside [0, ", x.rows(), ")");
      cache.index[std::size_t(i)] = r;
      cache.y.row(i) = x.row(r);
    }
    return cache.y;
  }
  /// Gathers an m × k neighbour table, flattened row-major: y(i·k + t, :) = x(idx(i, t), :),
  /// eq. 4's T_{i−1}^{k_i} (the k_i neighbours of each of the m_i centres, from
  /// gmap::knn's indices) as m·k consecutive rows, ready for a grouped MaxPool.
  /// @param[in] x   N × C
  /// @param[in] idx m × k indices in [0, N)
  /// @return (m·k) × C (reference to cache.y); backward takes (m·k) × C
  /// @throws gmap::invalid_argument for an index out of range
  template <class Derived>
  const Matrix& forward(const Eigen::MatrixBase<Derived>& x, const IndexMatrix& idx,
                        Cache& cache) const {
    // IndexMatrix is row-major, so its storage order is the flattened order i·k + t.
    return forward(x, std::span<const Eigen::Index>(idx.data(), std::size_t(idx.size())), cache);
  }
  /// @param[in] dy M × C  @return N × C scatter-added gradient (reference to cache.dx)
  template <class Derived>
  const Matrix& backward(const Eigen::MatrixBase<Derived>& dy, Cache& cache) const {
    if (dy.rows() != Eigen::Index(cache.index.size()) || dy.cols() != cache.y.cols())
      detail::raise<invalid_argument>("Gather::backward", "dy is ", dy.rows(), "x", dy.cols(),
                                      ", expected ", cache.index.size(), "x", cache.y.cols());
    detail::ensure_shape(cache.dx, cache.rows, dy.cols());
    cache.dx.setZero();
    // forward was: y(i) = x(index(i))
    for (std::size_t i = 0; i < cache.index.size(); ++i)
      cache.dx.row(cache.index[i]) += dy.row(Eigen::Index(i));
    return cache.dx;
  }
  void zero_grad() {}
  /// None.
  std::vector<Parameter<Scalar>> parameters() { return {}; }
};

}  // namespace gmap::nn
