/// @file
/// Finite-value checks that also work for autodiff scalars (no std::isfinite overload needed).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "gmap/core/tolerance.hpp"

namespace gmap::detail {

/// True when x is neither NaN nor ±∞ (NaN fails every comparison).
template <class Scalar>
bool is_finite(const Scalar& x) {
  using std::abs;
  return abs(x) <= Scalar(std::numeric_limits<real_t<Scalar>>::max());
}

/// True when every coefficient of v is finite.
template <class Derived>
bool all_finite(const Eigen::MatrixBase<Derived>& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!is_finite(v(i))) return false;
  return true;
}

}  // namespace gmap::detail
