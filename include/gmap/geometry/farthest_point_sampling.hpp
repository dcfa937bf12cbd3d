/// @file
/// Exact farthest point sampling (FPS), the centre selection of eq. 2 of the GMAP paper:
/// structure-of-arrays SIMD updates over spatially coherent blocks, with an exact bounding-box
/// test that skips the blocks a new sample cannot change.
/// Thread safety: no shared state; calls from several threads at once are safe when each passes
/// its own workspace and outputs (their parallel loops share the global pool, which runs one at
/// a time; tests/concurrency/geometry.cpp).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/geometry/detail/check.hpp"

namespace gmap {

/// Options of farthest_point_sampling. The result never depends on them.
struct FpsOptions {
  /// Reorder the points along a Morton (Z-order) curve into blocks of 256 and skip, at each
  /// sample, every block whose bounding box is farther from the new sample than the block's
  /// current largest distance (those distances provably cannot change). `false` runs the plain
  /// SIMD loop over all points in input order (kept for benchmarking and as a cross-check).
  bool prune = true;
};

/// Reusable scratch memory of farthest_point_sampling. Grows to the largest cloud seen and is
/// then reused, so steady-state calls allocate nothing. Not shareable between concurrent calls.
template <class Scalar>
struct FpsWorkspace {
  using Array = Eigen::Array<Scalar, Eigen::Dynamic, 1>;
  Array x, y, z, dist;  ///< coordinates (block order) and distance to the sample set
  std::vector<Eigen::Index> ids, slot;     ///< block order → input index, and its inverse
  std::vector<Scalar> box;                 ///< per block: min x, y, z, max x, y, z
  std::vector<Scalar> block_max;           ///< per block: largest dist
  std::vector<std::uint32_t> code, code2;  ///< Morton codes (radix-sort scratch)
  std::vector<Eigen::Index> tmp;           ///< radix-sort scratch
  std::vector<Eigen::Index> counts;        ///< radix-sort digit counts
  /// Makes room for n points (no allocation when n fits the current capacity).
  void reserve(Eigen::Index n) {
    if (x.size() < n) {
      x.resize(n);
      y.resize(n);
      z.resize(n);
      dist.resize(n);
    }
    detail::geo_grow(ids, std::size_t(n));
    detail::geo_grow(slot, std::size_t(n));
  }
};

namespace detail {

/// Points per SIMD block; each block keeps its bounding box and its largest distance.
inline constexpr Eigen::Index fps_block = 256;

/// Spreads the low 10 bits of v to every third bit (Morton interleave).
inline std::uint32_t morton_spread(std::uint32_t v) {
  v &= 0x3ffu;
  v = (v | (v << 16)) & 0x030000ffu;
  v = (v | (v << 8)) & 0x0300f00fu;
  v = (v | (v << 4)) & 0x030c30c3u;
  v = (v | (v << 2)) & 0x09249249u;
  return v;
}

/// Fills ws.ids with the input indices in Morton order (stable LSD radix sort, 3 × 10 bits).
template <class Scalar, class DerivedP>
void fps_morton_order(const Eigen::MatrixBase<DerivedP>& P, FpsWorkspace<Scalar>& ws) {
  const Eigen::Index n = P.rows();
  Scalar lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = Scalar(P(0, a));
  for (Eigen::Index i = 1; i < n; ++i)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], Scalar(P(i, a)));
      hi[a] = std::max(hi[a], Scalar(P(i, a)));
    }
  Scalar ext = 0;
  for (int a = 0; a < 3; ++a) ext = std::max(ext, hi[a] - lo[a]);
  const double inv = ext > Scalar(0) ? 1023.0 / double(ext) : 0.0;
  geo_grow(ws.code, std::size_t(n));
  geo_grow(ws.code2, std::size_t(n));
  geo_grow(ws.tmp, std::size_t(n));
  geo_grow(ws.counts, std::size_t(1025));
  for (Eigen::Index i = 0; i < n; ++i) {
    std::uint32_t c = 0;
    for (int a = 0; a < 3; ++a) {
      const double t = std::clamp((double(P(i, a)) - double(lo[a])) * inv, 0.0, 1023.0);
      c |= morton_spread(std::uint32_t(t)) << a;
    }
    ws.code[std::size_t(i)] = c;
    ws.ids[std::size_t(i)] = i;
  }
  std::uint32_t* src_c = ws.code.data();
  std::uint32_t* dst_c = ws.code2.data();
  Eigen::Index* src_i = ws.ids.data();
  Eigen::Index* dst_i = ws.tmp.data();
  for (int pass = 0; pass < 3; ++pass) {
    const int shift = 10 * pass;
    std::fill(ws.counts.begin(), ws.counts.begin() + 1025, Eigen::Index(0));
    for (Eigen::Index i = 0; i < n; ++i) ++ws.counts[((src_c[i] >> shift) & 1023u) + 1];
    for (int d = 0; d < 1024; ++d) ws.counts[std::size_t(d + 1)] += ws.counts[std::size_t(d)];
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Index at = ws.counts[(src_c[i] >> shift) & 1023u]++;
      dst_c[at] = src_c[i];
      dst_i[at] = src_i[i];
    }
    std::swap(src_c, dst_c);
    std::swap(src_i, dst_i);
  }
  // Three passes: the sorted order ended in the scratch buffers.
  if (src_i != ws.ids.data()) std::copy(src_i, src_i + n, ws.ids.data());
}

}  // namespace detail

/// Exact farthest point sampling: `I(0) = seed`; each next sample is the point whose squared
/// distance (dx·dx + dy·dy + dz·dz) to its nearest already selected sample is largest, the
/// lowest index winning ties. Selected points are excluded from later picks, so the S indices
/// are always distinct: on clouds with at least S distinct points this is exactly the classic
/// definition (a selected point is at distance 0); on clouds with duplicates, once every
/// remaining point is at distance 0 the lowest unselected index is taken (an all-identical
/// cloud gives seed, 0, 1, 2, ... skipping seed). Used for the patch centres of eq. 2.
///
/// Cost O(#P·S) in the worst case with SIMD over points; the block pruning (FpsOptions::prune)
/// typically removes most of the work once the sampling radius is smaller than the cloud. The
/// pruning test keeps a margin of 32ε on the bound, so the skipped distances could not have
/// changed even with rounding: the result is identical with and without it.
/// @param[in]  P     #P by 3 points, finite, #P ≥ 1
/// @param[in]  S     number of samples, 1 ≤ S ≤ #P
/// @param[in]  seed  the first sample, 0 ≤ seed < #P
/// @param[out] I     S indices into P (resized), I(0) = seed
/// @param[in,out] ws scratch memory, reused between calls
/// @param[in]  options pruning on/off
/// @throws gmap::invalid_argument for an empty cloud, a column count other than 3, NaN/inf
///         coordinates, S outside [1, #P] or seed outside [0, #P)
template <class DerivedP, class DerivedI, class Scalar>
void farthest_point_sampling(const Eigen::MatrixBase<DerivedP>& P, Eigen::Index S,
                             Eigen::Index seed, Eigen::PlainObjectBase<DerivedI>& I,
                             FpsWorkspace<Scalar>& ws, const FpsOptions& options = {}) {
  using Index = Eigen::Index;
  detail::check_cloud("farthest_point_sampling", "P", P);
  const Index n = P.rows();
  if (S < 1 || S > n)
    detail::raise<invalid_argument>("farthest_point_sampling", "S = ", S,
                                    " is outside [1, #P] with #P = ", n,
                                    "; request between 1 and #P samples");
  if (seed < 0 || seed >= n)
    detail::raise<invalid_argument>("farthest_point_sampling", "seed = ", seed,
                                    " is outside [0, #P) with #P = ", n,
                                    "; pass the index of a point of P");
  if (I.size() != S) I.resize(S);
  I(0) = typename DerivedI::Scalar(seed);
  if (S == 1) return;
  ws.reserve(n);
  const bool prune = options.prune && n > 2 * detail::fps_block;
  if (prune) {
    detail::fps_morton_order(P, ws);
  } else {
    for (Index i = 0; i < n; ++i) ws.ids[std::size_t(i)] = i;
  }
  for (Index s = 0; s < n; ++s) {
    const Index i = ws.ids[std::size_t(s)];
    ws.slot[std::size_t(i)] = s;
    ws.x[s] = Scalar(P(i, 0));
    ws.y[s] = Scalar(P(i, 1));
    ws.z[s] = Scalar(P(i, 2));
  }
  const Index B = detail::fps_block;
  const Index blocks = (n + B - 1) / B;
  detail::geo_grow(ws.box, std::size_t(6 * blocks));
  detail::geo_grow(ws.block_max, std::size_t(blocks));
  for (Index b = 0; b < blocks; ++b) {
    const Index s0 = b * B, len = std::min(B, n - s0);
    Scalar* box = ws.box.data() + 6 * b;
    box[0] = ws.x.segment(s0, len).minCoeff();
    box[1] = ws.y.segment(s0, len).minCoeff();
    box[2] = ws.z.segment(s0, len).minCoeff();
    box[3] = ws.x.segment(s0, len).maxCoeff();
    box[4] = ws.y.segment(s0, len).maxCoeff();
    box[5] = ws.z.segment(s0, len).maxCoeff();
    ws.block_max[std::size_t(b)] = std::numeric_limits<Scalar>::infinity();
  }
  ws.dist.head(n).setConstant(std::numeric_limits<Scalar>::infinity());
  // Computed squared distances carry at most a few ε of relative error, as does the box bound;
  // shrinking the bound by 32ε keeps "bound ≥ block max" a proof that no distance in the block
  // can decrease.
  const Scalar shrink = Scalar(1) - Scalar(32) * tol<Scalar>::eps();

  using Map = Eigen::Map<Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  using CMap = Eigen::Map<const Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  Index last = ws.slot[std::size_t(seed)];  // in block order
  for (Index s = 1; s < S; ++s) {
    ws.dist[last] = Scalar(-1);  // selected: never picked again
    const Index last_block = last / B;
    const Scalar px = ws.x[last], py = ws.y[last], pz = ws.z[last];
    for (Index b = 0; b < blocks; ++b) {
      const Scalar* box = ws.box.data() + 6 * b;
      if (prune && b != last_block) {
        const Scalar dx = std::max({Scalar(0), box[0] - px, px - box[3]});
        const Scalar dy = std::max({Scalar(0), box[1] - py, py - box[4]});
        const Scalar dz = std::max({Scalar(0), box[2] - pz, pz - box[5]});
        if ((dx * dx + dy * dy + dz * dz) * shrink >= ws.block_max[std::size_t(b)]) continue;
      }
      const Index s0 = b * B, len = std::min(B, n - s0);
      Map d(ws.dist.data() + s0, len);
      CMap x(ws.x.data() + s0, len), y(ws.y.data() + s0, len), z(ws.z.data() + s0, len);
      // dx·dx + dy·dy + dz·dz in this order, as the classic definition states.
      d = d.min((x - px).square() + (y - py).square() + (z - pz).square());
      ws.block_max[std::size_t(b)] = d.maxCoeff();
    }
    // The largest block maximum; among equal values the lowest input index, which needs a scan
    // of the (usually single) blocks that hold it, since blocks are in Morton order.
    Scalar best = -std::numeric_limits<Scalar>::infinity();
    for (Index b = 0; b < blocks; ++b) best = std::max(best, ws.block_max[std::size_t(b)]);
    Index winner = std::numeric_limits<Index>::max(), winner_slot = -1;
    for (Index b = 0; b < blocks; ++b) {
      if (ws.block_max[std::size_t(b)] != best) continue;
      const Index s0 = b * B, s1 = std::min(n, s0 + B);
      for (Index t = s0; t < s1; ++t)
        if (ws.dist[t] == best && ws.ids[std::size_t(t)] < winner) {
          winner = ws.ids[std::size_t(t)];
          winner_slot = t;
        }
    }
    last = winner_slot;
    I(s) = typename DerivedI::Scalar(winner);
  }
}

/// farthest_point_sampling with a thread-local workspace (allocates only when a cloud larger
/// than any before on this thread arrives).
/// @param[in]  P     #P by 3 points
/// @param[in]  S     number of samples, 1 ≤ S ≤ #P
/// @param[in]  seed  the first sample
/// @param[out] I     S indices into P
/// @param[in]  options pruning on/off
/// @throws gmap::invalid_argument as the workspace form
template <class DerivedP, class DerivedI>
void farthest_point_sampling(const Eigen::MatrixBase<DerivedP>& P, Eigen::Index S,
                             Eigen::Index seed, Eigen::PlainObjectBase<DerivedI>& I,
                             const FpsOptions& options = {}) {
  thread_local FpsWorkspace<typename DerivedP::Scalar> ws;
  farthest_point_sampling(P, S, seed, I, ws, options);
}

/// Return-by-value farthest_point_sampling.
/// @param[in] P     #P by 3 points, finite, #P ≥ 1
/// @param[in] S     number of samples, 1 ≤ S ≤ #P
/// @param[in] seed  the first sample, 0 ≤ seed < #P
/// @param[in] options pruning on/off
/// @return S indices into P (an IndexVector of Eigen::Index), first is `seed`
/// @throws gmap::invalid_argument as the workspace form
template <class DerivedP>
IndexVector farthest_point_sampling(const Eigen::MatrixBase<DerivedP>& P, Eigen::Index S,
                                    Eigen::Index seed = 0, const FpsOptions& options = {}) {
  IndexVector I;
  farthest_point_sampling(P, S, seed, I, options);
  return I;
}

}  // namespace gmap
