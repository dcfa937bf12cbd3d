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
  template <class Scalar, class DerivedA, class DerivedB, class DerivedC>
  static void gemm(const Eigen::MatrixBase<DerivedA>& A, bool transpose_a,
                   const Eigen::MatrixBase<DerivedB>& B, bool transpose_b, Scalar alpha,
                   Scalar beta, DerivedC&& C) {
    if (beta == Scalar(0)) C.setZero();
    else if (beta != Scalar(1)) C *= beta;
    if (!transpose_a && !transpose_b) C.noalias() += alpha * A * B;
    else if (transpose_a && !transpose_b) C.noalias() += alpha * A.transpose() * B;
    else if (!transpose_a && transpose_b) C.noalias() += alpha * A * B.transpose();
    else C.noalias() += alpha * A.transpose() * B.transpose();
  }

  /// Runs f(begin, end, chunk) over [0, n) on the global thread pool.
  template <class F>
  static void parallel_for(std::ptrdiff_t n, F&& f) {
    gmap::parallel_for(n, std::forward<F>(f));
  }
};

static_assert(Backend<Cpu>, "gmap: backend::Cpu must satisfy gmap::Backend");

}  // namespace gmap::backend
