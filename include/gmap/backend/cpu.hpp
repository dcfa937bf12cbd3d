/// @file
/// backend::Cpu: Eigen's vectorized (and cache-blocked) products plus gmap's persistent thread
/// pool. The default backend.
#pragma once

#include <Eigen/Core>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"

namespace gmap::backend {

/// Fast CPU backend. Products go through Eigen's GEMM (noalias, no temporaries); loops go
/// through gmap::ThreadPool::global() (size: GMAP_NUM_THREADS or the hardware).
struct Cpu {
  static constexpr const char* name = "cpu";

  /// C = alpha·op(A)·op(B) + beta·C; same contract as Reference::gemm.
  /// Large products (m·n·k ≥ 2^21) are split by rows of C over the global thread pool; inside
  /// another parallel loop (e.g. attention heads) they run serially on the calling thread.
  template <class Scalar, class DerivedA, class DerivedB, class DerivedC>
  static void gemm(const Eigen::MatrixBase<DerivedA>& A, bool transpose_a,
                   const Eigen::MatrixBase<DerivedB>& B, bool transpose_b, Scalar alpha,
                   Scalar beta, DerivedC&& C) {
    const std::ptrdiff_t m = C.rows(), n = C.cols();
    const std::ptrdiff_t k = transpose_a ? A.rows() : A.cols();
    if (m < 64 || double(m) * double(n) * double(k) < double(1 << 21) ||
        ThreadPool::global().threads() == 1) {
      gemm_serial(A, transpose_a, B, transpose_b, alpha, beta, C);
      return;
    }
    gmap::parallel_for(m, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
      auto Cb = C.middleRows(b, e - b);
      if (transpose_a)
        gemm_serial(A.middleCols(b, e - b), true, B, transpose_b, alpha, beta, Cb);
      else
        gemm_serial(A.middleRows(b, e - b), false, B, transpose_b, alpha, beta, Cb);
    });
  }

  /// Single-threaded C = alpha·op(A)·op(B) + beta·C through Eigen's GEMM (noalias).
  template <class Scalar, class DerivedA, class DerivedB, class DerivedC>
  static void gemm_serial(const Eigen::MatrixBase<DerivedA>& A, bool transpose_a,
                          const Eigen::MatrixBase<DerivedB>& B, bool transpose_b, Scalar alpha,
                          Scalar beta, DerivedC&& C) {
    if (beta == Scalar(0))
      C.setZero();
    else if (beta != Scalar(1))
      C *= beta;
    if (!transpose_a && !transpose_b)
      C.noalias() += alpha * A * B;
    else if (transpose_a && !transpose_b)
      C.noalias() += alpha * A.transpose() * B;
    else if (!transpose_a && transpose_b)
      C.noalias() += alpha * A * B.transpose();
    else
      C.noalias() += alpha * A.transpose() * B.transpose();
  }

  /// Runs f(begin, end, chunk) over [0, n) on the global thread pool.
  template <class F>
  static void parallel_for(std::ptrdiff_t n, F&& f) {
    gmap::parallel_for(n, std::forward<F>(f));
  }
};

static_assert(Backend<Cpu>, "gmap: backend::Cpu must satisfy gmap::Backend");

}  // namespace gmap::backend
