/// @file
/// PointNet++ feature propagation (Qi et al. 2017, §3.4), the 𝒫(·) of eq. 5 of the GMAP paper:
/// inverse-squared-distance interpolation of source features onto query points.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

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
  /// Threads for the weighted sums: 0 chooses automatically.
  unsigned threads = 0;
};

/// Reusable scratch of feature_propagation (the KNN workspace and its results).
template <class Scalar>
struct FeaturePropagationWorkspace {
  KnnWorkspace<Scalar> knn;
  IndexMatrix indices;
  RowMatrix<Scalar> squared_distances;
};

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
  knn(S, Q, K, ws.indices, ws.squared_distances, ws.knn);
  detail::geo_resize(F, nq, C);
  unsigned threads = options.threads;
  if (threads == 0)
    threads = double(nq) * double(C) * double(K) >= 1.0e6 ? ThreadPool::global().threads() : 1u;
  const Scalar eps = options.epsilon;
  ThreadPool::global().run(
      std::ptrdiff_t(nq),
      [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
        for (std::ptrdiff_t q = b; q < e; ++q) {
          if (ws.squared_distances(q, 0) == Scalar(0)) {  // exact hit
            F.row(q) = Fs.row(ws.indices(q, 0)).template cast<typename DerivedOut::Scalar>();
            continue;
          }
          Scalar wsum = Scalar(0);
          for (Eigen::Index k = 0; k < K; ++k)
            wsum += Scalar(1) / (ws.squared_distances(q, k) + eps);
          using Out = typename DerivedOut::Scalar;
          if (K == 3) {  // PointNet++'s case: one fused pass over the output row
            const Scalar w0 = Scalar(1) / (ws.squared_distances(q, 0) + eps) / wsum;
            const Scalar w1 = Scalar(1) / (ws.squared_distances(q, 1) + eps) / wsum;
            const Scalar w2 = Scalar(1) / (ws.squared_distances(q, 2) + eps) / wsum;
            F.row(q) = (w0 * Fs.row(ws.indices(q, 0)) + w1 * Fs.row(ws.indices(q, 1)) +
                        w2 * Fs.row(ws.indices(q, 2)))
                           .template cast<Out>();
            continue;
          }
          const Scalar w0 = Scalar(1) / (ws.squared_distances(q, 0) + eps) / wsum;
          F.row(q) = (w0 * Fs.row(ws.indices(q, 0))).template cast<Out>();
          for (Eigen::Index k = 1; k < K; ++k) {
            const Scalar w = Scalar(1) / (ws.squared_distances(q, k) + eps) / wsum;
            F.row(q) += (w * Fs.row(ws.indices(q, k))).template cast<Out>();
          }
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
