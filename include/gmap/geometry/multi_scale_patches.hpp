/// @file
/// Multi-scale patching, eq. 2 of the GMAP paper: C₀ = P, Cᵢ = FPS(Cᵢ₋₁, mᵢ), and each centre's
/// kᵢ nearest points of Cᵢ₋₁ (Fig. 3), with the patch points relative to their centre.
/// Thread safety: no shared state; calls from several threads at once are safe when each passes
/// its own workspace and outputs (their parallel loops share the global pool, which runs one at
/// a time; tests/concurrency/geometry.cpp).
#pragma once

#include <Eigen/Core>
#include <initializer_list>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/geometry/detail/check.hpp"
#include "gmap/geometry/farthest_point_sampling.hpp"
#include "gmap/geometry/knn.hpp"

namespace gmap {

/// One scale of eq. 2: m centres and k neighbours each.
struct PatchScale {
  Eigen::Index centers = 0;    ///< mᵢ, the number of patch centres (FPS samples of Cᵢ₋₁)
  Eigen::Index neighbors = 0;  ///< kᵢ, the points per patch (KNN in Cᵢ₋₁)
};

/// The patches of one scale i.
template <class Scalar>
struct PatchLevel {
  RowMatrix<Scalar> centers;   ///< mᵢ by 3 centres Cᵢ
  IndexVector center_indices;  ///< mᵢ indices of the centres into Cᵢ₋₁
  IndexMatrix neighbors;       ///< mᵢ by kᵢ indices into Cᵢ₋₁, nearest first (the centre)
  RowMatrix<Scalar> squared_distances;  ///< mᵢ by kᵢ squared distances centre → neighbour
  /// (mᵢ·kᵢ) by 3 patch points relative to their centre: row j·kᵢ + t is
  /// Cᵢ₋₁[neighbors(j, t)] − centers.row(j) (the input of the scale's mini-PointNet).
  RowMatrix<Scalar> relative;
};

/// The patches at all scales; scales[0] is taken from P itself.
template <class Scalar>
struct MultiScalePatches {
  std::vector<PatchLevel<Scalar>> scales;  ///< one entry per PatchScale, in order
};

/// Reusable scratch of multi_scale_patches (FPS and KNN workspaces).
template <class Scalar>
struct PatchWorkspace {
  FpsWorkspace<Scalar> fps;
  KnnWorkspace<Scalar> knn;
};

/// Multi-scale patching (eq. 2): C₀ = P; for scale i, Cᵢ = Cᵢ₋₁[FPS(Cᵢ₋₁, mᵢ, seed)] and
/// neighbors = KNN(Cᵢ₋₁, Cᵢ, kᵢ). Each centre is its own nearest neighbour (distance 0, unless a
/// lower-index duplicate of it exists). Steady state (same sizes, reused `out` and `ws`)
/// allocates nothing.
/// @param[in]  P       #P by 3 points, finite, #P ≥ m₁
/// @param[in]  scales  (mᵢ, kᵢ) per scale with 1 ≤ mᵢ ≤ mᵢ₋₁ (m₀ = #P) and 1 ≤ kᵢ ≤ mᵢ₋₁;
///                     the paper uses {{512, 32}, {256, 8}, {64, 8}}
/// @param[out] out     the patches; storage reused
/// @param[in,out] ws   scratch memory
/// @param[in]  seed    FPS seed at every scale (index into Cᵢ₋₁; must be < mᵢ₋₁ for all i)
/// @param[in]  threads threads for the KNN searches (0: automatic; FPS is serial)
/// @throws gmap::invalid_argument for a bad cloud, no scales, or sizes outside those ranges
template <class DerivedP, class Scalar>
void multi_scale_patches(const Eigen::MatrixBase<DerivedP>& P,
                         const std::vector<PatchScale>& scales, MultiScalePatches<Scalar>& out,
                         PatchWorkspace<Scalar>& ws, Eigen::Index seed = 0, unsigned threads = 0) {
  constexpr const char* fn = "multi_scale_patches";
  detail::check_cloud(fn, "P", P);
  if (scales.empty())
    detail::raise<invalid_argument>(fn,
                                    "no scales given; pass e.g. {{512, 32}, {256, 8}, {64, 8}}");
  Eigen::Index prev = P.rows();
  for (std::size_t i = 0; i < scales.size(); ++i) {
    const auto& s = scales[i];
    if (s.centers < 1 || s.centers > prev)
      detail::raise<invalid_argument>(fn, "scale ", i, " asks for ", s.centers, " centres from ",
                                      prev,
                                      " points; each scale needs 1 ≤ m ≤ the previous scale's "
                                      "count (#P for the first)");
    if (s.neighbors < 1 || s.neighbors > prev)
      detail::raise<invalid_argument>(fn, "scale ", i, " asks for ", s.neighbors,
                                      " neighbours among ", prev,
                                      " points; use 1 ≤ k ≤ the previous scale's count");
    if (seed < 0 || seed >= prev)
      detail::raise<invalid_argument>(fn, "seed = ", seed, " is outside [0, ", prev, ") at scale ",
                                      i, "; use a seed below every scale's input count");
    prev = s.centers;
  }
  out.scales.resize(scales.size());
  for (std::size_t i = 0; i < scales.size(); ++i) {
    PatchLevel<Scalar>& L = out.scales[i];
    const Eigen::Index m = scales[i].centers, k = scales[i].neighbors;
    // The previous level's points: P itself, or the previous centres.
    auto run = [&](const auto& C) {
      farthest_point_sampling(C, m, seed, L.center_indices, ws.fps);
      detail::geo_resize(L.centers, m, 3);
      for (Eigen::Index j = 0; j < m; ++j)
        for (int c = 0; c < 3; ++c) L.centers(j, c) = Scalar(C(L.center_indices(j), c));
      KnnOptions ko;
      ko.threads = threads;
      knn(C, L.centers, k, L.neighbors, L.squared_distances, ws.knn, ko);
      detail::geo_resize(L.relative, m * k, 3);
      for (Eigen::Index j = 0; j < m; ++j)
        for (Eigen::Index t = 0; t < k; ++t)
          for (int c = 0; c < 3; ++c)
            L.relative(j * k + t, c) = Scalar(C(L.neighbors(j, t), c)) - L.centers(j, c);
    };
    if (i == 0)
      run(P.derived());
    else
      run(out.scales[i - 1].centers);
  }
}

/// Return-by-value multi_scale_patches with a fresh workspace.
/// @param[in] P       #P by 3 points
/// @param[in] scales  (mᵢ, kᵢ) per scale, e.g. {{512, 32}, {256, 8}, {64, 8}}
/// @param[in] seed    FPS seed at every scale
/// @return ms.scales[i].centers, .center_indices, .neighbors, .relative
/// @throws gmap::invalid_argument as the workspace form
template <class DerivedP>
MultiScalePatches<typename DerivedP::Scalar> multi_scale_patches(
    const Eigen::MatrixBase<DerivedP>& P, const std::vector<PatchScale>& scales,
    Eigen::Index seed = 0) {
  MultiScalePatches<typename DerivedP::Scalar> out;
  PatchWorkspace<typename DerivedP::Scalar> ws;
  multi_scale_patches(P, scales, out, ws, seed);
  return out;
}

}  // namespace gmap
