// Shared helpers of the loss/ tests: seeded random matrices, the typed-test scalar list, the
// finite-difference check of a *_backward in double and the error-message check (error_check.hpp).
#pragma once

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "error_check.hpp"
#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/testing/num_diff.hpp"

namespace gmap::test_loss {

using Md = RowMatrix<double>;
using Scalars = ::testing::Types<float, double>;

/// rows × cols uniform in [lo, hi], fixed seed.
template <class Scalar = double>
RowMatrix<Scalar> uniform(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed, double lo = -1,
                          double hi = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  RowMatrix<Scalar> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = Scalar(u(rng));
  return m;
}

/// Central differences of `loss()` with respect to `x` (perturbed in place and restored) against
/// the analytic gradient `g`. Tolerance: the difference quotient's truncation error is O(h²)
/// with h = eps^(1/3) ≈ 6e-6, so 1e-7 absolute plus relative keeps a 100× margin for curvature
/// up to O(10) while a wrong factor of even 1.001 fails.
template <class F>
void expect_gradient(F&& loss, Md& x, const Md& g, const std::string& what) {
  const Md num = testing::central_diff_gradient(loss, x);
  const auto r = testing::allclose(g, num, 1e-7, 1e-6);
  EXPECT_TRUE(r.ok) << what << " analytic vs central differences\n" << r.report;
}

using gmap::test::expect_error;

}  // namespace gmap::test_loss
