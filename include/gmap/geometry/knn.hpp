/// @file
/// Exact K-nearest-neighbour search, the patch grouping of eq. 2 of the GMAP paper: a blocked,
/// SIMD brute-force policy and a uniform-grid policy (O(#P) build by counting sort, ring search
/// with an exact stopping bound), chosen automatically by size.
/// Thread safety: no shared state; calls from several threads at once are safe when each passes
/// its own workspace and outputs (their parallel loops share the global pool, which runs one at
/// a time; tests/concurrency/geometry.cpp).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"
#include "gmap/geometry/detail/check.hpp"
#include "gmap/geometry/detail/knn_grid.hpp"
#include "gmap/geometry/detail/knn_select.hpp"

namespace gmap {

/// How knn searches.
enum class KnnPolicy {
  automatic,    ///< brute force for small problems, the grid otherwise (the default)
  brute_force,  ///< every query against every point, SIMD blocks with partial selection
  grid,         ///< uniform grid over P (counting sort); each query answered from its cell's
                ///< 3×3×3 block when provably complete, else by a ring search
};

/// Options of knn.
struct KnnOptions {
  KnnPolicy policy = KnnPolicy::automatic;  ///< search policy; the result never depends on it
  /// Threads over queries: 0 chooses automatically (the pool's threads for large problems).
  unsigned threads = 0;
  /// Grid policy: target points per cell of the bounding box (0: automatic, clamp(K/4, 2, 12),
  /// from a sweep in bench_geometry for K = 3, 16, 32). Only speed depends on it.
  Eigen::Index grid_occupancy = 0;
};

/// The K nearest rows of P for every query row of Q.
template <class Scalar>
struct KnnResult {
  IndexMatrix indices;                  ///< #Q by K indices into P, nearest first
  RowMatrix<Scalar> squared_distances;  ///< #Q by K squared distances, ascending
};

/// Reusable scratch memory of knn (structure-of-arrays copy of P, the grid, the queries sorted
/// by cell, per-thread gather and selection buffers). Grows to the largest problem seen, then
/// steady-state calls allocate nothing. Not shareable between concurrent calls.
template <class Scalar>
struct KnnWorkspace {
  std::vector<Scalar> x, y, z;           ///< P's coordinates (grid: sorted by cell)
  std::vector<Eigen::Index> ids;         ///< grid: original index of each sorted point
  std::vector<Eigen::Index> cell_start;  ///< grid: first sorted point of each cell, #cells + 1
  std::vector<Eigen::Index> cell_of;     ///< grid: cell of each input point (build scratch)
  std::vector<Eigen::Index> qcell, qorder, qstart;  ///< grid: queries sorted by cell
  std::vector<Scalar> gather;                       ///< per thread: block x, y, z, distances
  std::vector<Eigen::Index> gather_ids;             ///< per thread: block point indices
  std::vector<typename detail::KnnKey<Scalar>::type> keys;  ///< per thread: block keys
  std::vector<Scalar> buffer;                               ///< per thread: a block of distances
  std::vector<typename detail::KnnKey<Scalar>::type> best;  ///< per thread: selection buffer
  Scalar lo[3] = {0, 0, 0};                                 ///< grid origin
  Scalar h = 1, inv_h = 1;                                  ///< grid cell size and its inverse
  Eigen::Index dims[3] = {1, 1, 1};                         ///< grid cells per axis
};

namespace detail {

template <class DerivedP, class DerivedQ>
void knn_check(const char* fn, const Eigen::MatrixBase<DerivedP>& P,
               const Eigen::MatrixBase<DerivedQ>& Q, Eigen::Index K) {
  check_cloud(fn, "P", P);
  check_cloud(fn, "Q", Q);
  if (K < 1 || K > P.rows())
    raise<invalid_argument>(fn, "K = ", K, " is outside [1, #P] with #P = ", P.rows(),
                            "; ask for between 1 and #P neighbours");
  if (std::uint64_t(P.rows()) > std::uint64_t(0xffffffffu))
    raise<invalid_argument>(fn, "P has ", P.rows(),
                            " points; at most 2^32 - 1 are supported, split the cloud");
}

/// Default grid occupancy: a 3×3×3 block should hold a few times K points so that most queries
/// are answered from their cell's block (a sweep with bench_geometry's clouds: 2 for K = 3,
/// 2–4 for K = 16, 8–12 for K = 32).
inline Eigen::Index knn_default_occupancy(Eigen::Index K) {
  return std::clamp<Eigen::Index>(K / 4, 2, 12);
}

/// Selection buffer size per thread: room for K plus a batch of candidates between cuts.
inline Eigen::Index knn_select_capacity(Eigen::Index K) { return 2 * K + 32; }

template <class Scalar>
void knn_prepare_buffers(KnnWorkspace<Scalar>& ws, unsigned threads, Eigen::Index K) {
  geo_grow(ws.buffer, std::size_t(threads) * std::size_t(knn_block));
  geo_grow(ws.best, std::size_t(threads) * std::size_t(knn_select_capacity(K)));
}

template <class Scalar>
void knn_load_soa(KnnWorkspace<Scalar>& ws, const auto& P) {
  const Eigen::Index n = P.rows();
  geo_grow(ws.x, std::size_t(n));
  geo_grow(ws.y, std::size_t(n));
  geo_grow(ws.z, std::size_t(n));
  for (Eigen::Index j = 0; j < n; ++j) {
    ws.x[j] = Scalar(P(j, 0));
    ws.y[j] = Scalar(P(j, 1));
    ws.z[j] = Scalar(P(j, 2));
  }
}

/// Brute force for one query: SIMD distances per block; a block whose minimum is above the
/// selection's threshold is skipped whole.
template <class Scalar>
void knn_brute_query(const KnnWorkspace<Scalar>& ws, Eigen::Index n, const Scalar q[3], Scalar* buf,
                     KnnSelect<Scalar>& sel) {
  using CMap = Eigen::Map<const Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  for (Eigen::Index s = 0; s < n; s += knn_block) {
    const Eigen::Index len = std::min(knn_block, n - s);
    knn_distances(ws.x.data() + s, ws.y.data() + s, ws.z.data() + s, len, q[0], q[1], q[2], buf);
    if (CMap(buf, len).minCoeff() > sel.tau) continue;
    for (Eigen::Index j = 0; j < len; ++j) sel.offer(buf[j], s + j);
  }
}

}  // namespace detail

/// Exact K nearest neighbours (eq. 2's KNN): for each row q of Q, the K rows of P with the
/// smallest squared distance dx·dx + dy·dy + dz·dz, ascending, ties broken by the lower index
/// of P. Duplicate points are ordinary points (equal distances, lower index first); a query
/// equal to a point of P gets it at distance 0. The policy never changes the result.
/// @param[in]  P        #P by 3 points, finite, #P ≥ 1
/// @param[in]  Q        #Q by 3 queries, finite, #Q ≥ 1 (same Scalar as P)
/// @param[in]  K        neighbours per query, 1 ≤ K ≤ #P
/// @param[out] indices  #Q by K indices into P (resized)
/// @param[out] squared_distances #Q by K squared distances (resized)
/// @param[in,out] ws    scratch memory, reused between calls
/// @param[in]  options  policy and threads
/// @throws gmap::invalid_argument for empty clouds, a column count other than 3, NaN/inf
///         coordinates, or K outside [1, #P]
template <class DerivedP, class DerivedQ, class DerivedI, class DerivedD, class Scalar>
void knn(const Eigen::MatrixBase<DerivedP>& P, const Eigen::MatrixBase<DerivedQ>& Q, Eigen::Index K,
         Eigen::PlainObjectBase<DerivedI>& indices,
         Eigen::PlainObjectBase<DerivedD>& squared_distances, KnnWorkspace<Scalar>& ws,
         const KnnOptions& options = {}) {
  detail::knn_check("knn", P, Q, K);
  const Eigen::Index n = P.rows(), nq = Q.rows();
  detail::geo_resize(indices, nq, K);
  detail::geo_resize(squared_distances, nq, K);

  KnnPolicy policy = options.policy;
  const double work = double(n) * double(nq);
  if (policy == KnnPolicy::automatic)
    policy = (n <= 256 || work <= 65536.0) ? KnnPolicy::brute_force : KnnPolicy::grid;
  const bool brute = policy == KnnPolicy::brute_force;
  unsigned threads = options.threads;
  if (threads == 0) {
    // Estimated serial time in ns (brute force ~0.3 ns a pair, the grid ~30 ns per query and
    // neighbour): a second thread pays once the loop is worth ~100 µs.
    const double ns = brute ? 0.3 * work : 30.0 * double(nq) * double(K + 1);
    threads = ns >= 1.0e5 ? ThreadPool::global().threads() : 1u;
  }
  threads = std::max(1u, std::min<unsigned>(threads, ThreadPool::global().threads()));

  detail::knn_prepare_buffers(ws, threads, K);
  const Eigen::Index cap = detail::knn_select_capacity(K);
  // The selection of thread `chunk`, over its slice of ws.best.
  auto selector = [&](unsigned chunk) {
    return detail::KnnSelect<Scalar>{ws.best.data() + std::size_t(chunk) * std::size_t(cap), K,
                                     cap};
  };
  auto write = [&](Eigen::Index qi, const detail::KnnSelect<Scalar>& sel) {
    for (Eigen::Index k = 0; k < K; ++k) {
      indices(qi, k) = typename DerivedI::Scalar(sel.index(k));
      squared_distances(qi, k) = typename DerivedD::Scalar(sel.dist(k));
    }
  };
  if (brute) {
    detail::knn_load_soa<Scalar>(ws, P);
#ifdef GMAP_KNN_HAS_AVX512
    if constexpr (std::is_same_v<Scalar, float>) {
      if (K <= 128) {  // all n distances at once, then the SIMD selection
        const std::size_t stride = std::size_t(n) + 16;
        detail::geo_grow(ws.gather, std::size_t(threads) * stride);
        detail::geo_grow(ws.keys, std::size_t(threads) * stride);
        detail::geo_grow(ws.gather_ids, stride);
        for (Eigen::Index j = 0; j < n; ++j) ws.gather_ids[std::size_t(j)] = j;
        ThreadPool::global().run(
            std::ptrdiff_t(nq),
            [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned chunk) {
              auto sel = selector(chunk);
              float* dist = ws.gather.data() + std::size_t(chunk) * stride;
              auto* keys = ws.keys.data() + std::size_t(chunk) * stride;
              for (std::ptrdiff_t qi = b; qi < e; ++qi) {
                detail::knn_distances_avx512(ws.x.data(), ws.y.data(), ws.z.data(), n,
                                             float(Q(qi, 0)), float(Q(qi, 1)), float(Q(qi, 2)),
                                             dist);
                detail::knn_select_block_avx512(dist, ws.gather_ids.data(), n, K, keys, sel.buf);
                write(Eigen::Index(qi), sel);
              }
            },
            threads);
        return;
      }
    }
#endif
    ThreadPool::global().run(
        std::ptrdiff_t(nq),
        [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned chunk) {
          auto sel = selector(chunk);
          Scalar* buf = ws.buffer.data() + std::size_t(chunk) * std::size_t(detail::knn_block);
          for (std::ptrdiff_t qi = b; qi < e; ++qi) {
            const Scalar q[3] = {Scalar(Q(qi, 0)), Scalar(Q(qi, 1)), Scalar(Q(qi, 2))};
            sel.reset();
            detail::knn_brute_query(ws, n, q, buf, sel);
            sel.finish();
            write(Eigen::Index(qi), sel);
          }
        },
        threads);
    return;
  }
  detail::knn_grid_build<Scalar>(
      ws, P,
      options.grid_occupancy > 0 ? options.grid_occupancy : detail::knn_default_occupancy(K));
  detail::knn_sort_queries<Scalar>(ws, Q);
  // Per thread: the gathered block (x, y, z, distances) and its point indices.
  const Eigen::Index most = detail::knn_max_block(ws, nq);
  const std::size_t stride = std::size_t(most) + 16;
  detail::geo_grow(ws.gather, std::size_t(threads) * 4 * stride);
  detail::geo_grow(ws.gather_ids, std::size_t(threads) * stride);
  detail::geo_grow(ws.keys, std::size_t(threads) * stride);
  ThreadPool::global().run(
      std::ptrdiff_t(nq),
      [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned chunk) {
        auto sel = selector(chunk);
        Scalar* buf = ws.buffer.data() + std::size_t(chunk) * std::size_t(detail::knn_block);
        Scalar* g = ws.gather.data() + std::size_t(chunk) * 4 * stride;
        detail::knn_grid_batched(ws, Q, Eigen::Index(b), Eigen::Index(e), g, g + stride,
                                 g + 2 * stride, ws.gather_ids.data() + std::size_t(chunk) * stride,
                                 g + 3 * stride, buf, ws.keys.data() + std::size_t(chunk) * stride,
                                 sel, write);
      },
      threads);
}

/// knn with a thread-local workspace (allocates only when a problem larger than any before on
/// this thread arrives).
/// @throws gmap::invalid_argument as the workspace form
template <class DerivedP, class DerivedQ, class DerivedI, class DerivedD>
void knn(const Eigen::MatrixBase<DerivedP>& P, const Eigen::MatrixBase<DerivedQ>& Q, Eigen::Index K,
         Eigen::PlainObjectBase<DerivedI>& indices,
         Eigen::PlainObjectBase<DerivedD>& squared_distances, const KnnOptions& options = {}) {
  thread_local KnnWorkspace<typename DerivedP::Scalar> ws;
  knn(P, Q, K, indices, squared_distances, ws, options);
}

/// Return-by-value knn.
/// @param[in] P  #P by 3 points
/// @param[in] Q  #Q by 3 queries
/// @param[in] K  neighbours per query, 1 ≤ K ≤ #P
/// @return nn.indices and nn.squared_distances, #Q by K, ascending, ties by lower index
/// @throws gmap::invalid_argument as the workspace form
template <class DerivedP, class DerivedQ>
KnnResult<typename DerivedP::Scalar> knn(const Eigen::MatrixBase<DerivedP>& P,
                                         const Eigen::MatrixBase<DerivedQ>& Q, Eigen::Index K,
                                         const KnnOptions& options = {}) {
  static_assert(std::is_same_v<typename DerivedP::Scalar, typename DerivedQ::Scalar>,
                "gmap::knn: P and Q must have the same Scalar; cast one of them");
  KnnResult<typename DerivedP::Scalar> r;
  knn(P, Q, K, r.indices, r.squared_distances, options);
  return r;
}

}  // namespace gmap
