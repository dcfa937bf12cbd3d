/// @file
/// backend::Reference: naive, readable loops that work for any Scalar (double, autodiff, ...).
/// It is the oracle every faster backend is tested against (STYLE R6).
#pragma once

#include <Eigen/Core>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"

namespace gmap::backend {

/// Plain triple loops, single-threaded. Slow on purpose: obviously correct.
struct Reference {
  static constexpr const char* name = "reference";

  /// C = alpha·op(A)·op(B) + beta·C with op(X) = X or Xᵀ.
  /// @param[in] A  m×k (or k×m when transpose_a)
  /// @param[in] B  k×n (or n×k when transpose_b)
  /// @param[in,out] C  m×n, sized by the caller; beta = 0 ignores its contents (even NaN).
  template <class Scalar, class DerivedA, class DerivedB, class DerivedC>
  static void gemm(const Eigen::MatrixBase<DerivedA>& A, bool transpose_a,
                   const Eigen::MatrixBase<DerivedB>& B, bool transpose_b, Scalar alpha,
                   Scalar beta, DerivedC&& C) {
    const Eigen::Index m = transpose_a ? A.cols() : A.rows();
    const Eigen::Index k = transpose_a ? A.rows() : A.cols();
    const Eigen::Index kb = transpose_b ? B.cols() : B.rows();
    const Eigen::Index n = transpose_b ? B.rows() : B.cols();
    GMAP_ASSERT(k == kb && C.rows() == m && C.cols() == n, "Reference::gemm: shape mismatch");
    (void)kb;
    for (Eigen::Index i = 0; i < m; ++i)
      for (Eigen::Index j = 0; j < n; ++j) {
        Scalar acc(0);
        for (Eigen::Index p = 0; p < k; ++p)
          acc += (transpose_a ? A(p, i) : A(i, p)) * (transpose_b ? B(j, p) : B(p, j));
        C(i, j) = beta == Scalar(0) ? Scalar(alpha * acc) : Scalar(alpha * acc + beta * C(i, j));
      }
  }

  /// Runs f(0, n, 0) on the calling thread.
  template <class F>
  static void parallel_for(std::ptrdiff_t n, F&& f) {
    if (n > 0) f(std::ptrdiff_t(0), n, 0u);
  }
};

static_assert(Backend<Reference>, "gmap: backend::Reference must satisfy gmap::Backend");

}  // namespace gmap::backend
