/// @file
/// backend::Cpu: vectorized, cache-blocked products plus gmap's persistent thread pool. The
/// default backend. float products go through gmap's packed AVX-512 GEMM when the target has
/// AVX-512 (backend/detail/sgemm_avx512.hpp), else through its AVX2 + FMA GEMM when the target
/// has those (backend/detail/sgemm_avx2.hpp); everything else through Eigen's GEMM.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <type_traits>

#include "gmap/backend/backend.hpp"
#include "gmap/backend/detail/sgemm_avx2.hpp"
#include "gmap/backend/detail/sgemm_avx512.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"

// The packed float GEMM backend::Cpu drives: AVX-512 where the target has it, else AVX2 + FMA.
// Both namespaces offer the same sgemm, kMR, kNR and Epilogue (bias, residual, ldr, gelu, ldg,
// a_sums, at()), so the threaded split below is written once.
#if defined(GMAP_HAS_SGEMM_AVX512)
#define GMAP_HAS_SGEMM_SIMD 1
namespace gmap::detail {
namespace sgemm_simd = avx512;
}  // namespace gmap::detail
#elif defined(GMAP_HAS_SGEMM_AVX2)
#define GMAP_HAS_SGEMM_SIMD 1
namespace gmap::detail {
namespace sgemm_simd = avx2;
}  // namespace gmap::detail
#endif

namespace gmap::backend {

/// Fast CPU backend. float products with direct-access operands (matrices, blocks, Refs) go
/// through the packed AVX-512 or AVX2 + FMA GEMM where available; other products through Eigen's
/// GEMM (noalias, no temporaries). Loops go through gmap::ThreadPool::global() (size:
/// GMAP_NUM_THREADS or the hardware).
struct Cpu {
  static constexpr const char* name = "cpu";

  /// Products with m·n·k below this run on the calling thread.
  static constexpr double parallel_min_mnk = double(1 << 21);

  /// C = alpha·op(A)·op(B) + beta·C; same contract as Reference::gemm.
  /// Large products (m·n·k ≥ 2^21) are split over the global thread pool (by columns of C when
  /// it is at least as wide as tall, else by rows); inside another parallel loop (e.g.
  /// attention heads) they run serially on the calling thread.
  template <class Scalar, class DerivedA, class DerivedB, class DerivedC>
  static void gemm(const Eigen::MatrixBase<DerivedA>& A, bool transpose_a,
                   const Eigen::MatrixBase<DerivedB>& B, bool transpose_b, Scalar alpha,
                   Scalar beta, DerivedC&& C) {
    const std::ptrdiff_t m = C.rows(), n = C.cols();
    const std::ptrdiff_t k = transpose_a ? A.rows() : A.cols();
    GMAP_ASSERT((transpose_a ? A.cols() : A.rows()) == m &&
                    (transpose_b ? B.cols() : B.rows()) == k &&
                    (transpose_b ? B.rows() : B.cols()) == n,
                "Cpu::gemm: shape mismatch");
#if defined(GMAP_HAS_SGEMM_SIMD)
    using DA = std::remove_cvref_t<DerivedA>;
    using DB = std::remove_cvref_t<DerivedB>;
    using DC = std::remove_cvref_t<DerivedC>;
    if constexpr (std::is_same_v<Scalar, float> && std::is_same_v<typename DA::Scalar, float> &&
                  std::is_same_v<typename DB::Scalar, float> &&
                  std::is_same_v<typename DC::Scalar, float> &&
                  bool(DA::Flags & Eigen::DirectAccessBit) &&
                  bool(DB::Flags & Eigen::DirectAccessBit) &&
                  bool(DC::Flags & Eigen::DirectAccessBit) && bool(DC::Flags & Eigen::LvalueBit)) {
      // op(A)(i, p) = a[i·ars + p·acs], op(B)(p, j) = b[p·brs + j·bcs].
      const std::ptrdiff_t ars = transpose_a ? A.colStride() : A.rowStride();
      const std::ptrdiff_t acs = transpose_a ? A.rowStride() : A.colStride();
      const std::ptrdiff_t brs = transpose_b ? B.colStride() : B.rowStride();
      const std::ptrdiff_t bcs = transpose_b ? B.rowStride() : B.colStride();
      if (C.colStride() == 1 || n == 1) {
        sgemm_threaded(m, n, k, alpha, A.derived().data(), ars, acs, B.derived().data(), brs, bcs,
                       beta, C.data(), C.rowStride());
        return;
      }
      if (C.rowStride() == 1 || m == 1) {  // column-major C: Cᵀ = op(B)ᵀ·op(A)ᵀ is row-major
        sgemm_threaded(n, m, k, alpha, B.derived().data(), bcs, brs, A.derived().data(), acs, ars,
                       beta, C.data(), C.colStride());
        return;
      }
    }
#endif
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

  /// C = op(A)·op(B) + 1·bias (bias: 1 × n, added to every row; Linear's x·Wᵀ + b). With the
  /// packed SIMD GEMM the bias is added in the micro-kernel's store, so C is written once.
  template <class Scalar, class DerivedA, class DerivedB, class DerivedBias, class DerivedC>
  static void gemm_bias(const Eigen::MatrixBase<DerivedA>& A, bool transpose_a,
                        const Eigen::MatrixBase<DerivedB>& B, bool transpose_b,
                        const Eigen::MatrixBase<DerivedBias>& bias, DerivedC&& C) {
    GMAP_ASSERT(bias.rows() == 1 && bias.cols() == C.cols(), "Cpu::gemm_bias: bias shape");
#if defined(GMAP_HAS_SGEMM_SIMD)
    using DA = std::remove_cvref_t<DerivedA>;
    using DB = std::remove_cvref_t<DerivedB>;
    using DV = std::remove_cvref_t<DerivedBias>;
    using DC = std::remove_cvref_t<DerivedC>;
    if constexpr (std::is_same_v<Scalar, float> && std::is_same_v<typename DA::Scalar, float> &&
                  std::is_same_v<typename DB::Scalar, float> &&
                  std::is_same_v<typename DV::Scalar, float> &&
                  std::is_same_v<typename DC::Scalar, float> &&
                  bool(DA::Flags & Eigen::DirectAccessBit) &&
                  bool(DB::Flags & Eigen::DirectAccessBit) &&
                  bool(DV::Flags & Eigen::DirectAccessBit) &&
                  bool(DC::Flags & Eigen::DirectAccessBit) && bool(DC::Flags & Eigen::LvalueBit)) {
      const std::ptrdiff_t m = C.rows(), n = C.cols(), k = transpose_a ? A.rows() : A.cols();
      GMAP_ASSERT((transpose_a ? A.cols() : A.rows()) == m &&
                      (transpose_b ? B.cols() : B.rows()) == k &&
                      (transpose_b ? B.rows() : B.cols()) == n,
                  "Cpu::gemm_bias: shape mismatch");
      if ((C.colStride() == 1 || n == 1) && (bias.colStride() == 1 || n == 1)) {
        sgemm_threaded(m, n, k, 1.0f, A.derived().data(),
                       transpose_a ? A.colStride() : A.rowStride(),
                       transpose_a ? A.rowStride() : A.colStride(), B.derived().data(),
                       transpose_b ? B.colStride() : B.rowStride(),
                       transpose_b ? B.rowStride() : B.colStride(), 0.0f, C.data(), C.rowStride(),
                       detail::sgemm_simd::Epilogue{bias.derived().data()});
        return;
      }
    }
#endif
    for (Eigen::Index i = 0; i < C.rows(); ++i) C.row(i) = bias;
    gemm(A, transpose_a, B, transpose_b, Scalar(1), Scalar(1), C);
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
    // Without a factor when alpha = 1: for a one-row product Eigen would evaluate the scaled
    // operand of its matrix-vector kernel into a temporary (a heap allocation per call).
    if (alpha == Scalar(1)) {
      if (!transpose_a && !transpose_b)
        C.noalias() += A * B;
      else if (transpose_a && !transpose_b)
        C.noalias() += A.transpose() * B;
      else if (!transpose_a && transpose_b)
        C.noalias() += A * B.transpose();
      else
        C.noalias() += A.transpose() * B.transpose();
      return;
    }
    if (!transpose_a && !transpose_b)
      C.noalias() += alpha * A * B;
    else if (transpose_a && !transpose_b)
      C.noalias() += alpha * A.transpose() * B;
    else if (!transpose_a && transpose_b)
      C.noalias() += alpha * A * B.transpose();
    else
      C.noalias() += alpha * A.transpose() * B.transpose();
  }

#if defined(GMAP_HAS_SGEMM_SIMD)
  /// Y = X·Wᵀ + 1·b (+ R) for row-major float matrices (X: N × I, W: O × I, b: 1 × O or null,
  /// R: N × O or null) and, when G is not null, G = GELU(Y) from the same store (Y keeps the
  /// pre-activation): the fused epilogues of nn::Mlp (fc1 + GELU) and nn::TransformerBlock
  /// (the residual sums). Y and G are resized; R must be neither Y nor G.
  static void linear_epilogue(const RowMatrix<float>& X, const RowMatrix<float>& W,
                              const RowMatrix<float>* b, const RowMatrix<float>* R,
                              RowMatrix<float>& Y, RowMatrix<float>* G) {
    const std::ptrdiff_t m = X.rows(), n = W.rows(), k = X.cols();
    GMAP_ASSERT(W.cols() == k && (!b || b->size() == n) &&
                    (!R || (R->rows() == m && R->cols() == n && R != &Y && R != G)),
                "Cpu::linear_epilogue: shape mismatch or aliasing");
    if (Y.rows() != m || Y.cols() != n) Y.resize(m, n);
    if (G && (G->rows() != m || G->cols() != n)) G->resize(m, n);
    const detail::sgemm_simd::Epilogue ep{b ? b->data() : nullptr, R ? R->data() : nullptr, n,
                                          G ? G->data() : nullptr, n};
    sgemm_threaded(m, n, k, 1.0f, X.data(), k, 1, W.data(), 1, k, 0.0f, Y.data(), n, ep);
  }

  /// dW += dyᵀ·x and, when db is not null, db += Σ_rows dy, for row-major float matrices
  /// (dy: N × O, x: N × I, dW: O × I, db: 1 × O): a Linear's parameter gradients. The bias sums
  /// are taken while dyᵀ is packed for the product (Epilogue::a_sums), so dy is read once.
  static void linear_weight_grad(const RowMatrix<float>& dy, const RowMatrix<float>& x,
                                 RowMatrix<float>& dW, RowMatrix<float>* db) {
    const std::ptrdiff_t o = dy.cols(), in = x.cols(), n = dy.rows();
    GMAP_ASSERT(x.rows() == n && dW.rows() == o && dW.cols() == in &&
                    (!db || (db->rows() == 1 && db->cols() == o)),
                "Cpu::linear_weight_grad: shape mismatch");
    detail::sgemm_simd::Epilogue ep;
    ep.a_sums = db ? db->data() : nullptr;
    sgemm_threaded(o, in, n, 1.0f, dy.data(), 1, o, x.data(), in, 1, 1.0f, dW.data(), in, ep);
  }

  /// Micro-tiles along the side of C that sgemm_threaded splits (the larger one).
  static std::ptrdiff_t split_tiles(std::ptrdiff_t m, std::ptrdiff_t n) {
    namespace sg = detail::sgemm_simd;
    return n >= m ? (n + sg::kNR - 1) / sg::kNR : (m + sg::kMR - 1) / sg::kMR;
  }

  /// The packed SIMD GEMM split over the pool; see detail::avx512::sgemm for the arguments.
  static void sgemm_threaded(std::ptrdiff_t m, std::ptrdiff_t n, std::ptrdiff_t k, float alpha,
                             const float* a, std::ptrdiff_t ars, std::ptrdiff_t acs, const float* b,
                             std::ptrdiff_t brs, std::ptrdiff_t bcs, float beta, float* c,
                             std::ptrdiff_t ldc, const detail::sgemm_simd::Epilogue& ep = {}) {
    namespace sg = detail::sgemm_simd;
    const unsigned threads = ThreadPool::global().threads();
    if (threads == 1 || double(m) * double(n) * double(k) < parallel_min_mnk) {
      sg::sgemm(m, n, k, alpha, a, ars, acs, b, brs, bcs, beta, c, ldc, ep);
      return;
    }
    const std::ptrdiff_t parts = std::min<std::ptrdiff_t>(threads, split_tiles(m, n));
    gmap::parallel_for(parts, [&](std::ptrdiff_t p0, std::ptrdiff_t p1, unsigned) {
      for (std::ptrdiff_t p = p0; p < p1; ++p)
        sgemm_part(p, parts, m, n, k, alpha, a, ars, acs, b, brs, bcs, beta, c, ldc, ep);
    });
  }

  /// Part `part` of `parts` of the split sgemm_threaded makes, run on the calling thread: C is
  /// cut along its larger side into whole micro-tiles and each part packs its own panels (a
  /// part past the last tile does nothing).
  static void sgemm_part(std::ptrdiff_t part, std::ptrdiff_t parts, std::ptrdiff_t m,
                         std::ptrdiff_t n, std::ptrdiff_t k, float alpha, const float* a,
                         std::ptrdiff_t ars, std::ptrdiff_t acs, const float* b, std::ptrdiff_t brs,
                         std::ptrdiff_t bcs, float beta, float* c, std::ptrdiff_t ldc,
                         const detail::sgemm_simd::Epilogue& ep) {
    namespace sg = detail::sgemm_simd;
    const bool by_cols = n >= m;
    const std::ptrdiff_t unit = by_cols ? sg::kNR : sg::kMR, tiles = split_tiles(m, n);
    const std::ptrdiff_t full = by_cols ? n : m;
    const std::ptrdiff_t lo = std::min(full, tiles * part / parts * unit);
    const std::ptrdiff_t hi = std::min(full, tiles * (part + 1) / parts * unit);
    if (hi <= lo) return;
    if (by_cols)
      sg::sgemm(m, hi - lo, k, alpha, a, ars, acs, b + lo * bcs, brs, bcs, beta, c + lo, ldc,
                ep.at(0, lo));
    else
      sg::sgemm(hi - lo, n, k, alpha, a + lo * ars, ars, acs, b, brs, bcs, beta, c + lo * ldc, ldc,
                ep.at(lo, 0));
  }

  /// A Linear's whole backward for row-major float matrices (dy: N × O, x: N × I, W: O × I):
  /// dx = dy·W (dx resized to N × I), dW += dyᵀ·x and, when db is not null, db += Σ_rows dy.
  /// The two products have the same FLOPs, so on two or more threads they run side by side,
  /// each on half the threads (one thread each on two), instead of one after the other on all:
  /// no thread packs an operand another thread packs too, and each product is cut in fewer,
  /// larger parts (1–6% faster for the ViT-S layers on 2 threads, isolated). dx must be neither dy,
  /// x, W nor dW.
  static void linear_backward(const RowMatrix<float>& dy, const RowMatrix<float>& x,
                              const RowMatrix<float>& W, RowMatrix<float>& dx, RowMatrix<float>& dW,
                              RowMatrix<float>* db) {
    const std::ptrdiff_t n = dy.rows(), o = dy.cols(), in = x.cols();
    GMAP_ASSERT(x.rows() == n && W.rows() == o && W.cols() == in && dW.rows() == o &&
                    dW.cols() == in && (!db || (db->rows() == 1 && db->cols() == o)) &&
                    &dx != &dy && &dx != &x && &dx != &W && &dx != &dW,
                "Cpu::linear_backward: shape mismatch or aliasing");
    if (dx.rows() != n || dx.cols() != in) dx.resize(n, in);
    detail::sgemm_simd::Epilogue sums;
    sums.a_sums = db ? db->data() : nullptr;
    // forward was: y = x·Wᵀ + b. dx = dy·W: (N × O)·(O × I); dW += dyᵀ·x: (O × N)·(N × I).
    const auto dx_part = [&](std::ptrdiff_t p, std::ptrdiff_t parts) {
      sgemm_part(p, parts, n, in, o, 1.0f, dy.data(), o, 1, W.data(), in, 1, 0.0f, dx.data(), in,
                 {});
    };
    const auto dw_part = [&](std::ptrdiff_t p, std::ptrdiff_t parts) {
      sgemm_part(p, parts, o, in, n, 1.0f, dy.data(), 1, o, x.data(), in, 1, 1.0f, dW.data(), in,
                 sums);
    };
    const unsigned threads = ThreadPool::global().threads();
    if (threads < 2 || double(n) * double(in) * double(o) < parallel_min_mnk) {
      dx_part(0, 1);
      dw_part(0, 1);
      return;
    }
    const std::ptrdiff_t tx = threads / 2, tw = threads - tx;
    gmap::parallel_for(threads, [&](std::ptrdiff_t p0, std::ptrdiff_t p1, unsigned) {
      for (std::ptrdiff_t p = p0; p < p1; ++p) p < tx ? dx_part(p, tx) : dw_part(p - tx, tw);
    });
  }
#endif

  /// Runs f(begin, end, chunk) over [0, n) on the global thread pool.
  template <class F>
  static void parallel_for(std::ptrdiff_t n, F&& f) {
    gmap::parallel_for(n, std::forward<F>(f));
  }
};

static_assert(Backend<Cpu>, "gmap: backend::Cpu must satisfy gmap::Backend");

}  // namespace gmap::backend
