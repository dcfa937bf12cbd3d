/// @file
/// Exact K-nearest-neighbour search, the patch grouping of eq. 2 of the GMAP paper: a blocked,
/// SIMD brute-force policy and a uniform-grid policy (O(#P) build by counting sort, ring search
/// with an exact stopping bound), chosen automatically by size.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"
#include "gmap/geometry/detail/check.hpp"

namespace gmap {

/// How knn searches.
enum class KnnPolicy {
  automatic,    ///< brute force for small problems, the grid otherwise (the default)
  brute_force,  ///< every query against every point, SIMD blocks with partial selection
  grid,         ///< uniform grid over P (counting sort), rings searched until provably done
};

/// Options of knn.
struct KnnOptions {
  KnnPolicy policy = KnnPolicy::automatic;  ///< search policy; the result never depends on it
  /// Threads over queries: 0 chooses automatically (the pool's threads for large problems).
  unsigned threads = 0;
  /// Grid policy: target points per cell of the bounding box (0: automatic, 4, the best of a
  /// sweep over 2–64 in bench_geometry for K = 3, 16, 32). Only speed depends on it.
  Eigen::Index grid_occupancy = 0;
};

/// The K nearest rows of P for every query row of Q.
template <class Scalar>
struct KnnResult {
  IndexMatrix indices;                  ///< #Q by K indices into P, nearest first
  RowMatrix<Scalar> squared_distances;  ///< #Q by K squared distances, ascending
};

namespace detail {
/// A candidate neighbour; ordered by distance, then index (the contract's tie rule).
template <class Scalar>
struct KnnPair {
  Scalar d;
  Eigen::Index i;
  bool operator<(const KnnPair& o) const { return d < o.d || (d == o.d && i < o.i); }
};

}  // namespace detail

/// Reusable scratch memory of knn (structure-of-arrays copy of P, the grid, per-thread
/// selection buffers). Grows to the largest problem seen, then steady-state calls allocate
/// nothing. Not shareable between concurrent calls.
template <class Scalar>
struct KnnWorkspace {
  std::vector<Scalar> x, y, z;                ///< P's coordinates (grid: sorted by cell)
  std::vector<Eigen::Index> ids;              ///< grid: original index of each sorted point
  std::vector<Eigen::Index> cell_start;       ///< grid: first sorted point of each cell, #cells + 1
  std::vector<Eigen::Index> cell_of;          ///< grid: cell of each input point (build scratch)
  std::vector<Scalar> buffer;                 ///< per-thread block of distances
  std::vector<detail::KnnPair<Scalar>> best;  ///< per-thread K best candidates
  Scalar lo[3] = {0, 0, 0};                   ///< grid origin
  Scalar h = 1, inv_h = 1;                    ///< grid cell size and its inverse
  Eigen::Index dims[3] = {1, 1, 1};           ///< grid cells per axis
};

namespace detail {

inline constexpr Eigen::Index knn_block = 128;

/// The K best (distance, index) pairs so far, kept as a max-heap on (distance, index) so an
/// offer costs O(log K); `finish` sorts them ascending.
template <class Scalar>
struct KnnBest {
  KnnPair<Scalar>* heap;
  Eigen::Index k, count = 0;
  Scalar worst() const { return count < k ? std::numeric_limits<Scalar>::infinity() : heap[0].d; }
  /// Offers a candidate; an equal distance displaces the current worst only with a lower index.
  void offer(Scalar dist, Eigen::Index idx) {
    const KnnPair<Scalar> c{dist, idx};
    if (count < k) {
      heap[count++] = c;
      std::push_heap(heap, heap + count);
    } else if (c < heap[0]) {
      std::pop_heap(heap, heap + k);
      heap[k - 1] = c;
      std::push_heap(heap, heap + k);
    }
  }
  /// Sorts the kept pairs ascending (the heap is consumed).
  void finish() { std::sort_heap(heap, heap + count); }
};

template <class DerivedP, class DerivedQ>
void knn_check(const char* fn, const Eigen::MatrixBase<DerivedP>& P,
               const Eigen::MatrixBase<DerivedQ>& Q, Eigen::Index K) {
  check_cloud(fn, "P", P);
  check_cloud(fn, "Q", Q);
  if (K < 1 || K > P.rows())
    raise<invalid_argument>(fn, "K = ", K, " is outside [1, #P] with #P = ", P.rows(),
                            "; ask for between 1 and #P neighbours");
}

template <class Scalar>
void knn_prepare_buffers(KnnWorkspace<Scalar>& ws, unsigned threads, Eigen::Index K) {
  geo_grow(ws.buffer, std::size_t(threads) * std::size_t(knn_block));
  geo_grow(ws.best, std::size_t(threads) * std::size_t(K));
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

/// Brute force for one query: SIMD distances per block, and the scalar selection only for
/// blocks whose minimum beats the current K-th distance.
template <class Scalar>
void knn_brute_query(const KnnWorkspace<Scalar>& ws, Eigen::Index n, Scalar qx, Scalar qy,
                     Scalar qz, Scalar* buf, KnnBest<Scalar>& best) {
  using Map = Eigen::Map<Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  using CMap = Eigen::Map<const Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  for (Eigen::Index s = 0; s < n; s += knn_block) {
    const Eigen::Index len = std::min(knn_block, n - s);
    Map d(buf, len);
    CMap x(ws.x.data() + s, len), y(ws.y.data() + s, len), z(ws.z.data() + s, len);
    d = (x - qx).square() + (y - qy).square() + (z - qz).square();
    Scalar worst = best.worst();
    // Indices only grow in this scan, so an equal distance never displaces a kept point.
    if (best.count == best.k && !(d.minCoeff() < worst)) continue;
    for (Eigen::Index j = 0; j < len; ++j)
      if (buf[j] < worst) {
        best.offer(buf[j], s + j);
        worst = best.worst();
      }
  }
}

/// Builds the uniform grid: cell size chosen so the box holds about #P / occupancy cells.
template <class Scalar>
void knn_grid_build(KnnWorkspace<Scalar>& ws, const auto& P, Eigen::Index occupancy) {
  using std::ceil;
  const Eigen::Index n = P.rows();
  Scalar lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = Scalar(P(0, a));
  for (Eigen::Index j = 1; j < n; ++j)
    for (int a = 0; a < 3; ++a) {
      const Scalar v = Scalar(P(j, a));
      lo[a] = std::min(lo[a], v);
      hi[a] = std::max(hi[a], v);
    }
  Scalar ext[3], emax = 0;
  for (int a = 0; a < 3; ++a) {
    ext[a] = hi[a] - lo[a];
    emax = std::max(emax, ext[a]);
  }
  const double target =
      std::max<double>(1.0, double(n) / double(std::max<Eigen::Index>(1, occupancy)));
  constexpr double max_per_axis = 4096;
  auto count_for = [&](double h) {
    double c = 1;
    for (int a = 0; a < 3; ++a)
      c *= std::min(max_per_axis, std::max(1.0, std::ceil(double(ext[a]) / h)));
    return c;
  };
  double h = 1;
  if (emax > Scalar(0)) {
    // Bisect log(h) so that the cell count is the largest not above the target.
    double h_hi = double(emax), h_lo = double(emax) / (target + 1);
    for (int it = 0; it < 40; ++it) {
      const double mid = std::sqrt(h_lo * h_hi);
      if (count_for(mid) > target)
        h_lo = mid;
      else
        h_hi = mid;
    }
    h = h_hi;
    // Keep the per-axis cap: a longer axis gets wider cells.
    for (int a = 0; a < 3; ++a) h = std::max(h, double(ext[a]) / max_per_axis * (1 + 1e-6));
  }
  ws.h = Scalar(h);
  ws.inv_h = Scalar(1) / ws.h;
  Eigen::Index cells = 1;
  for (int a = 0; a < 3; ++a) {
    ws.lo[a] = lo[a];
    ws.dims[a] = std::max<Eigen::Index>(1, Eigen::Index(std::ceil(double(ext[a]) / h)));
    ws.dims[a] = std::min<Eigen::Index>(ws.dims[a], Eigen::Index(max_per_axis));
    cells *= ws.dims[a];
  }
  geo_grow(ws.cell_start, std::size_t(cells + 1));
  geo_grow(ws.cell_of, std::size_t(n));
  geo_grow(ws.x, std::size_t(n));
  geo_grow(ws.y, std::size_t(n));
  geo_grow(ws.z, std::size_t(n));
  geo_grow(ws.ids, std::size_t(n));
  std::fill(ws.cell_start.begin(), ws.cell_start.begin() + (cells + 1), Eigen::Index(0));
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::Index c[3];
    for (int a = 0; a < 3; ++a) {
      const Scalar t = (Scalar(P(j, a)) - ws.lo[a]) * ws.inv_h;
      c[a] = std::clamp<Eigen::Index>(Eigen::Index(t), 0, ws.dims[a] - 1);
    }
    const Eigen::Index id = (c[2] * ws.dims[1] + c[1]) * ws.dims[0] + c[0];
    ws.cell_of[j] = id;
    ++ws.cell_start[id + 1];
  }
  for (Eigen::Index c = 0; c < cells; ++c) ws.cell_start[c + 1] += ws.cell_start[c];
  // Stable placement (ascending input index inside a cell) using cell_start as cursors, then
  // shift the cursors back.
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::Index slot = ws.cell_start[ws.cell_of[j]]++;
    ws.x[slot] = Scalar(P(j, 0));
    ws.y[slot] = Scalar(P(j, 1));
    ws.z[slot] = Scalar(P(j, 2));
    ws.ids[slot] = j;
  }
  for (Eigen::Index c = cells; c > 0; --c) ws.cell_start[c] = ws.cell_start[c - 1];
  ws.cell_start[0] = 0;
}

template <class Scalar>
void knn_grid_scan(const KnnWorkspace<Scalar>& ws, Eigen::Index begin, Eigen::Index end, Scalar qx,
                   Scalar qy, Scalar qz, Scalar* buf, KnnBest<Scalar>& best) {
  using Map = Eigen::Map<Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  using CMap = Eigen::Map<const Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  for (Eigen::Index s = begin; s < end; s += knn_block) {
    const Eigen::Index len = std::min(knn_block, end - s);
    Map d(buf, len);
    CMap x(ws.x.data() + s, len), y(ws.y.data() + s, len), z(ws.z.data() + s, len);
    d = (x - qx).square() + (y - qy).square() + (z - qz).square();
    Scalar worst = best.worst();
    for (Eigen::Index j = 0; j < len; ++j)
      if (buf[j] <= worst) {
        best.offer(buf[j], ws.ids[std::size_t(s + j)]);
        worst = best.worst();
      }
  }
}

/// Ring search: after the cells within Chebyshev distance r of the query's cell are scanned,
/// every unscanned point is at least `bound` away (distance from q to the faces of the scanned
/// block, open faces at the grid border excluded); stop when the K-th distance is below it.
template <class Scalar>
void knn_grid_query(const KnnWorkspace<Scalar>& ws, Scalar q[3], Scalar* buf,
                    KnnBest<Scalar>& best) {
  const Eigen::Index* dims = ws.dims;
  Eigen::Index qc[3];
  for (int a = 0; a < 3; ++a) {
    const Scalar t = (q[a] - ws.lo[a]) * ws.inv_h;
    // Clamp in floating point first: a far query would overflow the integer conversion.
    const Scalar tc = std::clamp(t, Scalar(0), Scalar(dims[a] - 1));
    qc[a] = Eigen::Index(tc);
  }
  // Cell assignment rounds; shrink the bound by a sliver of a cell so it stays a lower bound.
  const Scalar slack = ws.h * Scalar(1e-2);
  const Eigen::Index rmax = std::max({dims[0], dims[1], dims[2]});
  for (Eigen::Index r = 0; r <= rmax; ++r) {
    const Eigen::Index z0 = std::max<Eigen::Index>(0, qc[2] - r),
                       z1 = std::min<Eigen::Index>(dims[2] - 1, qc[2] + r);
    const Eigen::Index y0 = std::max<Eigen::Index>(0, qc[1] - r),
                       y1 = std::min<Eigen::Index>(dims[1] - 1, qc[1] + r);
    const Eigen::Index x0 = std::max<Eigen::Index>(0, qc[0] - r),
                       x1 = std::min<Eigen::Index>(dims[0] - 1, qc[0] + r);
    // Lower bound on the distance from q to cells [c0, c1] along axis a (shrunk by the slack,
    // since cell assignment rounds): rows or cells farther than the K-th distance are skipped.
    auto gap = [&](int a, Eigen::Index c0, Eigen::Index c1) {
      const Scalar g = std::max({Scalar(0), ws.lo[a] + Scalar(c0) * ws.h - q[a],
                                 q[a] - (ws.lo[a] + Scalar(c1 + 1) * ws.h)});
      const Scalar gs = std::max(Scalar(0), g - slack);
      return gs * gs;
    };
    const Scalar gx_run = gap(0, x0, x1);
    for (Eigen::Index cz = z0; cz <= z1; ++cz) {
      const bool zface = cz == qc[2] - r || cz == qc[2] + r;
      const Scalar gz = gap(2, cz, cz);
      for (Eigen::Index cy = y0; cy <= y1; ++cy) {
        const Scalar gyz = gz + gap(1, cy, cy);
        const bool full = best.count == best.k;
        if (full && gyz + gx_run > best.worst()) continue;
        const Eigen::Index row = (cz * dims[1] + cy) * dims[0];
        if (zface || cy == qc[1] - r || cy == qc[1] + r) {
          knn_grid_scan(ws, ws.cell_start[row + x0], ws.cell_start[row + x1 + 1], q[0], q[1], q[2],
                        buf, best);
        } else {
          const Eigen::Index xa = qc[0] - r, xb = qc[0] + r;
          if (xa >= 0 && !(best.count == best.k && gyz + gap(0, xa, xa) > best.worst()))
            knn_grid_scan(ws, ws.cell_start[row + xa], ws.cell_start[row + xa + 1], q[0], q[1],
                          q[2], buf, best);
          if (r > 0 && xb < dims[0] &&
              !(best.count == best.k && gyz + gap(0, xb, xb) > best.worst()))
            knn_grid_scan(ws, ws.cell_start[row + xb], ws.cell_start[row + xb + 1], q[0], q[1],
                          q[2], buf, best);
        }
      }
    }
    Scalar bound = std::numeric_limits<Scalar>::infinity();
    for (int a = 0; a < 3; ++a) {
      if (qc[a] - r > 0) bound = std::min(bound, q[a] - (ws.lo[a] + Scalar(qc[a] - r) * ws.h));
      if (qc[a] + r < dims[a] - 1)
        bound = std::min(bound, ws.lo[a] + Scalar(qc[a] + r + 1) * ws.h - q[a]);
    }
    if (bound == std::numeric_limits<Scalar>::infinity()) return;  // the whole grid is scanned
    bound -= slack;
    if (best.count == best.k && bound > Scalar(0) && best.worst() < bound * bound) return;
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
    // Per-query cost: n for brute force, ~ a few K for the grid.
    const double cost = brute ? work : double(nq) * double(K) * 16.0;
    threads = cost >= 2.0e6 ? ThreadPool::global().threads() : 1u;
  }
  threads = std::max(1u, std::min<unsigned>(threads, ThreadPool::global().threads()));

  detail::knn_prepare_buffers(ws, threads, K);
  if (brute)
    detail::knn_load_soa<Scalar>(ws, P);
  else
    detail::knn_grid_build<Scalar>(
        ws, P, options.grid_occupancy > 0 ? options.grid_occupancy : Eigen::Index(4));

  ThreadPool::global().run(
      std::ptrdiff_t(nq),
      [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned chunk) {
        detail::KnnBest<Scalar> best{ws.best.data() + std::size_t(chunk) * std::size_t(K), K};
        Scalar* buf = ws.buffer.data() + std::size_t(chunk) * std::size_t(detail::knn_block);
        for (std::ptrdiff_t qi = b; qi < e; ++qi) {
          best.count = 0;
          Scalar q[3] = {Scalar(Q(qi, 0)), Scalar(Q(qi, 1)), Scalar(Q(qi, 2))};
          if (brute)
            detail::knn_brute_query(ws, n, q[0], q[1], q[2], buf, best);
          else
            detail::knn_grid_query(ws, q, buf, best);
          best.finish();
          for (Eigen::Index k = 0; k < K; ++k) {
            indices(qi, k) = typename DerivedI::Scalar(best.heap[k].i);
            squared_distances(qi, k) = typename DerivedD::Scalar(best.heap[k].d);
          }
        }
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
