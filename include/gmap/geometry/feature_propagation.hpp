/// @file
/// PointNet++ feature propagation (Qi et al. 2017, §3.4), the 𝒫(·) of eq. 5 of the GMAP paper:
/// inverse-squared-distance interpolation of source features onto query points.
/// Thread safety: no shared state; calls from several threads at once are safe when each passes
/// its own workspace and outputs (their parallel loops share the global pool, which runs one at
/// a time; tests/concurrency/geometry.cpp).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"
#include "gmap/geometry/detail/check.hpp"
#include "gmap/geometry/knn.hpp"

namespace gmap {

/// Options of feature_propagation.
template <class Scalar>
struct FeaturePropagationOptions {
  /// ε in the weights 1/(d² + ε): PointNet++'s constant 1e-8, kept so that features trained
  /// with the reference implementation propagate identically. Not a tolerance.
  Scalar epsilon = Scalar(1e-8);
  /// Threads for the search and the weighted sums: 0 chooses automatically.
  unsigned threads = 0;
  /// Write outputs larger than 4 MiB with non-temporal (streaming) stores where the CPU has them
  /// (AVX-512 builds, float, 64-byte aligned rows): such an output cannot stay in cache, and
  /// bypassing it halves the memory traffic. Set false when the caller reads F back at once
  /// and it fits the last-level cache.
  bool streaming_stores = true;
};

/// Reusable scratch of feature_propagation (the KNN workspace and its results).
template <class Scalar>
struct FeaturePropagationWorkspace {
  KnnWorkspace<Scalar> knn;
  IndexMatrix indices;
  RowMatrix<Scalar> squared_distances;
};

namespace detail {

/// F(q) for K > 64 neighbours, weights computed on the fly (same formula).
template <class Scalar, class WS, class DerivedF, class DerivedOut>
void weights_slow(const WS& ws, const Eigen::MatrixBase<DerivedF>& Fs,
                  Eigen::PlainObjectBase<DerivedOut>& F, Eigen::Index q, Eigen::Index K,
                  Scalar eps) {
  using Out = typename DerivedOut::Scalar;
  if (ws.squared_distances(q, 0) == Scalar(0)) {
    F.row(q) = Fs.row(ws.indices(q, 0)).template cast<Out>();
    return;
  }
  Scalar wsum = Scalar(0);
  for (Eigen::Index k = 0; k < K; ++k) wsum += Scalar(1) / (ws.squared_distances(q, k) + eps);
  F.row(q).setZero();
  for (Eigen::Index k = 0; k < K; ++k)
    F.row(q) += ((Scalar(1) / (ws.squared_distances(q, k) + eps) / wsum) * Fs.row(ws.indices(q, k)))
                    .template cast<Out>();
}

#ifdef GMAP_KNN_HAS_AVX512
/// out[0, C) = Σₖ w[k]·rows[k][0, C) (k < kk ≤ 16), 16 columns at a time; `stream` uses
/// non-temporal stores (out 64-byte aligned, C a multiple of 16).
inline void weighted_rows_avx512(const float* const* rows, const float* w, Eigen::Index kk,
                                 Eigen::Index C, float* out, bool stream) {
  for (Eigen::Index j = 0; j < C; j += 16) {
    const __mmask16 m = C - j >= 16 ? __mmask16(0xffff) : __mmask16((1u << unsigned(C - j)) - 1u);
    __m512 acc = _mm512_mul_ps(_mm512_set1_ps(w[0]), _mm512_maskz_loadu_ps(m, rows[0] + j));
    for (Eigen::Index k = 1; k < kk; ++k)
      acc = _mm512_fmadd_ps(_mm512_set1_ps(w[k]), _mm512_maskz_loadu_ps(m, rows[k] + j), acc);
    if (stream)
      _mm512_stream_ps(out + j, acc);
    else
      _mm512_mask_storeu_ps(out + j, m, acc);
  }
}
#endif

}  // namespace detail

/// Interpolates #S by C source features onto #Q query points (PointNet++ feature propagation):
/// F(q) = Σⱼ wⱼ Fs(sⱼ) / Σⱼ wⱼ over the K nearest sources sⱼ of q, wⱼ = 1/(‖q − sⱼ‖² + ε).
/// A query exactly on a source (d² = 0) takes that source's feature (the lowest index if several
/// sources coincide with it). Duplicate sources are ordinary sources.
/// @param[in]  Q   #Q by 3 query points, finite
/// @param[in]  S   #S by 3 source points, finite
/// @param[in]  Fs  #S by C source features
/// @param[out] F   #Q by C propagated features (resized)
/// @param[in]  K   neighbours, 1 ≤ K ≤ #S (PointNet++ uses 3)
/// @param[in,out] ws scratch memory
/// @param[in]  options ε and threads
/// @throws gmap::invalid_argument for bad clouds, K outside [1, #S], Fs.rows() ≠ #S, C = 0, or
///         non-finite features
template <class DerivedQ, class DerivedS, class DerivedF, class DerivedOut, class Scalar>
void feature_propagation(const Eigen::MatrixBase<DerivedQ>& Q, const Eigen::MatrixBase<DerivedS>& S,
                         const Eigen::MatrixBase<DerivedF>& Fs,
                         Eigen::PlainObjectBase<DerivedOut>& F, Eigen::Index K,
                         FeaturePropagationWorkspace<Scalar>& ws,
                         const FeaturePropagationOptions<Scalar>& options = {}) {
  constexpr const char* fn = "feature_propagation";
  detail::check_cloud(fn, "Q", Q);
  detail::check_cloud(fn, "S", S);
  if (Fs.rows() != S.rows())
    detail::raise<invalid_argument>(fn, "Fs has ", Fs.rows(), " rows but S has ", S.rows(),
                                    " points; pass one feature row per source point");
  if (Fs.cols() < 1)
    detail::raise<invalid_argument>(fn, "Fs has no columns; pass #S by C features with C ≥ 1");
  if (K < 1 || K > S.rows())
    detail::raise<invalid_argument>(fn, "K = ", K, " is outside [1, #S] with #S = ", S.rows(),
                                    "; use 1 ≤ K ≤ #S (PointNet++ uses 3)");
  if (!Fs.allFinite())
    detail::raise<invalid_argument>(fn, "Fs has NaN or infinite entries; repair the features");
  const Eigen::Index nq = Q.rows(), C = Fs.cols();
  unsigned threads = options.threads;
  if (threads == 0)
    threads = double(nq) * double(C) * double(K) >= 1.0e6 ? ThreadPool::global().threads() : 1u;
  KnnOptions ko;
  ko.threads = options.threads;
  knn(S, Q, K, ws.indices, ws.squared_distances, ws.knn, ko);
  detail::geo_resize(F, nq, C);
  using Out = typename DerivedOut::Scalar;
  const Scalar eps = options.epsilon;
  // The weights of query q: exact hit -> (1, 0, ...), else normalized 1/(d² + ε).
  auto weights = [&](Eigen::Index q, Scalar* w) {
    if (ws.squared_distances(q, 0) == Scalar(0)) {
      w[0] = Scalar(1);
      return Eigen::Index(1);
    }
    Scalar wsum = Scalar(0);
    for (Eigen::Index k = 0; k < K; ++k)
      wsum += (w[k] = Scalar(1) / (ws.squared_distances(q, k) + eps));
    for (Eigen::Index k = 0; k < K; ++k) w[k] /= wsum;
    return K;
  };
#ifdef GMAP_KNN_HAS_AVX512
  if constexpr (std::is_same_v<Scalar, float> && std::is_same_v<Out, float> &&
                std::is_same_v<DerivedF, RowMatrix<float>> &&
                std::is_same_v<DerivedOut, RowMatrix<float>>) {
    if (K <= 16) {
      const bool stream = options.streaming_stores && C % 16 == 0 &&
                          double(nq) * double(C) * 4.0 > 4.0 * 1024 * 1024 &&
                          reinterpret_cast<std::uintptr_t>(F.data()) % 64 == 0;
      ThreadPool::global().run(
          std::ptrdiff_t(nq),
          [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
            float w[16];
            const float* rows[16];
            for (std::ptrdiff_t q = b; q < e; ++q) {
              const Eigen::Index kk = weights(q, w);
              for (Eigen::Index k = 0; k < kk; ++k)
                rows[k] = Fs.derived().row(ws.indices(q, k)).data();
              detail::weighted_rows_avx512(rows, w, kk, C, F.derived().row(q).data(), stream);
            }
            if (stream) _mm_sfence();
          },
          threads);
      return;
    }
  }
#endif
  ThreadPool::global().run(
      std::ptrdiff_t(nq),
      [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
        Scalar w[64];
        for (std::ptrdiff_t q = b; q < e; ++q) {
          if (K > 64) {  // rare: weights one at a time
            detail::weights_slow(ws, Fs, F, q, K, eps);
            continue;
          }
          const Eigen::Index kk = weights(q, w);
          F.row(q) = (w[0] * Fs.row(ws.indices(q, 0))).template cast<Out>();
          for (Eigen::Index k = 1; k < kk; ++k)
            F.row(q) += (w[k] * Fs.row(ws.indices(q, k))).template cast<Out>();
        }
      },
      threads);
}

/// Return-by-value feature_propagation (PointNet++ interpolation, eq. 5's 𝒫).
/// @param[in] Q   #Q by 3 query points
/// @param[in] S   #S by 3 source points
/// @param[in] Fs  #S by C source features
/// @param[in] K   neighbours, 1 ≤ K ≤ #S
/// @return #Q by C features
/// @throws gmap::invalid_argument as the workspace form
template <class DerivedQ, class DerivedS, class DerivedF>
RowMatrix<typename DerivedF::Scalar> feature_propagation(const Eigen::MatrixBase<DerivedQ>& Q,
                                                         const Eigen::MatrixBase<DerivedS>& S,
                                                         const Eigen::MatrixBase<DerivedF>& Fs,
                                                         Eigen::Index K = 3) {
  using Scalar = typename DerivedS::Scalar;
  static_assert(std::is_same_v<typename DerivedQ::Scalar, Scalar> &&
                    std::is_same_v<typename DerivedF::Scalar, Scalar>,
                "gmap::feature_propagation: Q, S and Fs must have the same Scalar");
  thread_local FeaturePropagationWorkspace<Scalar> ws;
  RowMatrix<Scalar> F;
  feature_propagation(Q, S, Fs, F, K, ws);
  return F;
}

}  // namespace gmap
