/// @file
/// Input validation shared by the geometry kernels (STYLE R8 tier 3) and the index types.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstddef>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"

namespace gmap {

/// A column of indices into a cloud (e.g. the S samples of farthest_point_sampling).
using IndexVector = Eigen::Matrix<Eigen::Index, Eigen::Dynamic, 1>;
/// Row-major rows × K indices (e.g. the K neighbours of each query row of knn).
using IndexMatrix = Eigen::Matrix<Eigen::Index, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

namespace detail {

/// Throws gmap::invalid_argument unless M is a non-empty #M by 3 cloud of finite coordinates.
template <class Derived>
void check_cloud(const char* function, const char* name, const Eigen::MatrixBase<Derived>& M) {
  if (M.cols() != 3)
    raise<invalid_argument>(function, name, " has ", M.cols(), " columns; pass #", name,
                            " by 3 points (x, y, z per row)");
  if (M.rows() < 1) raise<invalid_argument>(function, name, " is empty; pass at least one point");
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    using std::isfinite;
    if (!(isfinite(M(i, 0)) && isfinite(M(i, 1)) && isfinite(M(i, 2))))
      raise<invalid_argument>(function, name, " row ", i,
                              " has a NaN or infinite coordinate; remove or repair it first");
  }
}

/// A std::vector that only grows: reallocates only when n exceeds the current size, so a
/// workspace reused at the same or smaller sizes never allocates.
template <class T>
T* geo_grow(std::vector<T>& v, std::size_t n) {
  if (v.size() < n) v.resize(n);
  return v.data();
}

/// Resizes a dense output only when its shape differs (Eigen's resize is a no-op then too, but
/// this keeps the intent explicit at the call sites).
template <class Derived>
void geo_resize(Eigen::PlainObjectBase<Derived>& M, Eigen::Index rows, Eigen::Index cols) {
  if (M.rows() != rows || M.cols() != cols) M.resize(rows, cols);
}

}  // namespace detail
}  // namespace gmap
