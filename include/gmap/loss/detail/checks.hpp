/// @file
/// Shared argument checks of the loss/ functions: shapes, finiteness and the gradient
/// accumulator convention (an empty gradient is sized and zeroed, a sized one must match).
#pragma once

#include <Eigen/Core>
#include <cmath>

#include "gmap/core/error.hpp"

namespace gmap::detail {

/// Throws unless `m` is rows × cols (a negative expected size matches anything).
template <class Derived>
void check_loss_shape(const char* fn, const char* name, const Eigen::MatrixBase<Derived>& m,
                      Eigen::Index rows, Eigen::Index cols) {
  if ((rows >= 0 && m.rows() != rows) || (cols >= 0 && m.cols() != cols))
    raise<invalid_argument>(fn, name, " is ", m.rows(), "x", m.cols(), ", expected ",
                            rows >= 0 ? rows : m.rows(), "x", cols >= 0 ? cols : m.cols(),
                            "; pass one row per sample");
}

/// Throws if any coefficient of `m` is NaN or infinite.
template <class Derived>
void check_loss_finite(const char* fn, const char* name, const Eigen::MatrixBase<Derived>& m) {
  using std::isfinite;
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index j = 0; j < m.cols(); ++j)
      if (!isfinite(double(m(i, j))))
        raise<invalid_argument>(fn, name, "(", i, ", ", j, ") is ", double(m(i, j)),
                                "; losses need finite inputs (check the network's output)");
}

/// The gradient accumulator convention of every *_backward in loss/: an empty `g` is resized to
/// rows × cols and zeroed; otherwise it must already be rows × cols, and the caller's values are
/// kept (the backward adds to them).
template <class Derived>
void prepare_loss_gradient(const char* fn, const char* name, Eigen::PlainObjectBase<Derived>& g,
                           Eigen::Index rows, Eigen::Index cols) {
  if (g.size() == 0) {
    g.setZero(rows, cols);
    return;
  }
  if (g.rows() != rows || g.cols() != cols)
    raise<invalid_argument>(fn, name, " is ", g.rows(), "x", g.cols(), ", expected ", rows, "x",
                            cols, "; pass an empty matrix or one of the input's shape");
}

}  // namespace gmap::detail
