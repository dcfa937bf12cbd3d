/// @file
/// The uniform-grid policy of gmap::knn: an O(#P) counting-sort build (points stored cell by
/// cell, structure of arrays), a per-query ring search with an exact stopping bound, and the
/// batched block search used by default: queries are sorted by cell, the points of each query
/// cell's 3×3×3 block are gathered once, and every query of the cell is answered from that block
/// when the block provably holds its K nearest (otherwise it falls back to the ring search).
/// The functions take the workspace as a template parameter (gmap::KnnWorkspace).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <vector>

#include "gmap/geometry/detail/check.hpp"
#include "gmap/geometry/detail/knn_avx512.hpp"
#include "gmap/geometry/detail/knn_select.hpp"

namespace gmap::detail {

inline constexpr Eigen::Index knn_block = 128;

/// Squared distances from q to n structure-of-arrays points, d = dx·dx + dy·dy + dz·dz.
template <class Scalar>
void knn_distances(const Scalar* x, const Scalar* y, const Scalar* z, Eigen::Index n, Scalar qx,
                   Scalar qy, Scalar qz, Scalar* d) {
#ifdef GMAP_KNN_HAS_AVX512
  if constexpr (std::is_same_v<Scalar, float>) {
    knn_distances_avx512(x, y, z, n, qx, qy, qz, d);
    return;
  }
#endif
  using Map = Eigen::Map<Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  using CMap = Eigen::Map<const Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  Map(d, n) = (CMap(x, n) - qx).square() + (CMap(y, n) - qy).square() + (CMap(z, n) - qz).square();
}

/// Builds the uniform grid: cell size chosen so the box holds about #P / occupancy cells.
template <class Scalar, class Workspace>
void knn_grid_build(Workspace& ws, const auto& P, Eigen::Index occupancy) {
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

/// The cell of a (possibly outside) point, clamped to the grid.
template <class Scalar, class Workspace>
void knn_grid_cell(const Workspace& ws, const Scalar q[3], Eigen::Index qc[3]) {
  for (int a = 0; a < 3; ++a) {
    const Scalar t = (q[a] - ws.lo[a]) * ws.inv_h;
    // Clamp in floating point first: a far query would overflow the integer conversion.
    qc[a] = Eigen::Index(std::clamp(t, Scalar(0), Scalar(ws.dims[a] - 1)));
  }
}

/// Offers the sorted points [begin, end) to the selection.
template <class Scalar, class Workspace>
void knn_grid_scan(const Workspace& ws, Eigen::Index begin, Eigen::Index end, const Scalar q[3],
                   Scalar* buf, KnnSelect<Scalar>& sel) {
  for (Eigen::Index s = begin; s < end; s += knn_block) {
    const Eigen::Index len = std::min(knn_block, end - s);
    knn_distances(ws.x.data() + s, ws.y.data() + s, ws.z.data() + s, len, q[0], q[1], q[2], buf);
    for (Eigen::Index j = 0; j < len; ++j) sel.offer(buf[j], ws.ids[std::size_t(s + j)]);
  }
}

/// Distance from q to the outside of the cell block [c0, c1] (per axis), shrunk by the rounding
/// slack of the cell assignment; infinity when the block reaches the grid border on every side
/// (nothing lies outside it).
template <class Scalar, class Workspace>
Scalar knn_block_bound(const Workspace& ws, const Scalar q[3], const Eigen::Index c0[3],
                       const Eigen::Index c1[3]) {
  Scalar bound = std::numeric_limits<Scalar>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (c0[a] > 0) bound = std::min(bound, q[a] - (ws.lo[a] + Scalar(c0[a]) * ws.h));
    if (c1[a] < ws.dims[a] - 1) bound = std::min(bound, ws.lo[a] + Scalar(c1[a] + 1) * ws.h - q[a]);
  }
  if (bound == std::numeric_limits<Scalar>::infinity()) return bound;
  return bound - ws.h * Scalar(1e-2);
}

/// Ring search: after the cells within Chebyshev distance r of the query's cell are scanned,
/// every unscanned point is at least `bound` away (distance from q to the faces of the scanned
/// block, open faces at the grid border excluded); stop when the K-th distance is below it.
template <class Scalar, class Workspace>
void knn_grid_query(const Workspace& ws, const Scalar q[3], Scalar* buf, KnnSelect<Scalar>& sel) {
  const Eigen::Index* dims = ws.dims;
  Eigen::Index qc[3];
  knn_grid_cell(ws, q, qc);
  // Cell assignment rounds; shrink the gaps by a sliver of a cell so they stay lower bounds.
  const Scalar slack = ws.h * Scalar(1e-2);
  const Eigen::Index rmax = std::max({dims[0], dims[1], dims[2]});
  for (Eigen::Index r = 0; r <= rmax; ++r) {
    Eigen::Index c0[3], c1[3];
    for (int a = 0; a < 3; ++a) {
      c0[a] = std::max<Eigen::Index>(0, qc[a] - r);
      c1[a] = std::min<Eigen::Index>(dims[a] - 1, qc[a] + r);
    }
    // Lower bound on the squared distance from q to cells [a0, a1] along axis a: rows or
    // cells farther than the K-th distance are skipped.
    auto gap = [&](int a, Eigen::Index a0, Eigen::Index a1) {
      const Scalar g = std::max({Scalar(0), ws.lo[a] + Scalar(a0) * ws.h - q[a],
                                 q[a] - (ws.lo[a] + Scalar(a1 + 1) * ws.h)});
      const Scalar gs = std::max(Scalar(0), g - slack);
      return gs * gs;
    };
    const Scalar gx_run = gap(0, c0[0], c1[0]);
    for (Eigen::Index cz = c0[2]; cz <= c1[2]; ++cz) {
      const bool zface = cz == qc[2] - r || cz == qc[2] + r;
      const Scalar gz = gap(2, cz, cz);
      for (Eigen::Index cy = c0[1]; cy <= c1[1]; ++cy) {
        const Scalar gyz = gz + gap(1, cy, cy);
        if (gyz + gx_run > sel.tau) continue;
        const Eigen::Index row = (cz * dims[1] + cy) * dims[0];
        if (zface || cy == qc[1] - r || cy == qc[1] + r) {
          knn_grid_scan(ws, ws.cell_start[row + c0[0]], ws.cell_start[row + c1[0] + 1], q, buf,
                        sel);
        } else {
          const Eigen::Index xa = qc[0] - r, xb = qc[0] + r;
          if (xa >= 0 && !(gyz + gap(0, xa, xa) > sel.tau))
            knn_grid_scan(ws, ws.cell_start[row + xa], ws.cell_start[row + xa + 1], q, buf, sel);
          if (r > 0 && xb < dims[0] && !(gyz + gap(0, xb, xb) > sel.tau))
            knn_grid_scan(ws, ws.cell_start[row + xb], ws.cell_start[row + xb + 1], q, buf, sel);
        }
      }
    }
    const Scalar bound = knn_block_bound(ws, q, c0, c1);
    if (bound == std::numeric_limits<Scalar>::infinity()) return;  // the whole grid is scanned
    const Scalar kth = sel.kth();
    if (bound > Scalar(0) && kth < bound * bound) return;
  }
}

/// Counting sort of the queries by grid cell: ws.qorder lists query rows cell by cell.
template <class Scalar, class Workspace>
void knn_sort_queries(Workspace& ws, const auto& Q) {
  const Eigen::Index nq = Q.rows();
  const Eigen::Index cells = ws.dims[0] * ws.dims[1] * ws.dims[2];
  geo_grow(ws.qcell, std::size_t(nq));
  geo_grow(ws.qorder, std::size_t(nq));
  geo_grow(ws.qstart, std::size_t(cells + 1));
  std::fill(ws.qstart.begin(), ws.qstart.begin() + (cells + 1), Eigen::Index(0));
  for (Eigen::Index i = 0; i < nq; ++i) {
    const Scalar q[3] = {Scalar(Q(i, 0)), Scalar(Q(i, 1)), Scalar(Q(i, 2))};
    Eigen::Index qc[3];
    knn_grid_cell(ws, q, qc);
    const Eigen::Index id = (qc[2] * ws.dims[1] + qc[1]) * ws.dims[0] + qc[0];
    ws.qcell[i] = id;
    ++ws.qstart[id + 1];
  }
  for (Eigen::Index c = 0; c < cells; ++c) ws.qstart[c + 1] += ws.qstart[c];
  for (Eigen::Index i = 0; i < nq; ++i) ws.qorder[ws.qstart[ws.qcell[i]]++] = i;
}

/// The 3×3×3 block of cells around `cell` (clamped to the grid), as [c0, c1] per axis.
template <class Workspace>
void knn_cell_block(const Workspace& ws, Eigen::Index cell, Eigen::Index c0[3],
                    Eigen::Index c1[3]) {
  Eigen::Index c[3];
  c[0] = cell % ws.dims[0];
  c[1] = (cell / ws.dims[0]) % ws.dims[1];
  c[2] = cell / (ws.dims[0] * ws.dims[1]);
  for (int a = 0; a < 3; ++a) {
    c0[a] = std::max<Eigen::Index>(0, c[a] - 1);
    c1[a] = std::min<Eigen::Index>(ws.dims[a] - 1, c[a] + 1);
  }
}

/// Number of points in the block [c0, c1].
template <class Workspace>
Eigen::Index knn_block_count(const Workspace& ws, const Eigen::Index c0[3],
                             const Eigen::Index c1[3]) {
  Eigen::Index count = 0;
  for (Eigen::Index cz = c0[2]; cz <= c1[2]; ++cz)
    for (Eigen::Index cy = c0[1]; cy <= c1[1]; ++cy) {
      const Eigen::Index row = (cz * ws.dims[1] + cy) * ws.dims[0];
      count += ws.cell_start[row + c1[0] + 1] - ws.cell_start[row + c0[0]];
    }
  return count;
}

/// Largest block population over the query cells [qorder positions], to size the gather buffers.
template <class Workspace>
Eigen::Index knn_max_block(const Workspace& ws, Eigen::Index nq) {
  Eigen::Index most = 0;
  for (Eigen::Index p = 0; p < nq;) {
    const Eigen::Index cell = ws.qcell[ws.qorder[p]];
    Eigen::Index c0[3], c1[3];
    knn_cell_block(ws, cell, c0, c1);
    most = std::max(most, knn_block_count(ws, c0, c1));
    while (p < nq && ws.qcell[ws.qorder[p]] == cell) ++p;
  }
  return most;
}

/// Answers the queries at sorted positions [begin, end) (ws.qorder) cell by cell: gathers the
/// cell's 3×3×3 block into bx..bid, selects each query's K best among it and accepts them when
/// the K-th distance is below the block bound; otherwise runs the ring search. `emit(query,
/// sel)` receives each finished selection.
template <class Scalar, class Workspace, class Q, class Emit>
void knn_grid_batched(const Workspace& ws, const Q& queries, Eigen::Index begin, Eigen::Index end,
                      Scalar* bx, Scalar* by, Scalar* bz, Eigen::Index* bid, Scalar* dist,
                      Scalar* buf, [[maybe_unused]] typename KnnSelect<Scalar>::Key* keys,
                      KnnSelect<Scalar>& sel, Emit&& emit) {
  for (Eigen::Index p = begin; p < end;) {
    const Eigen::Index cell = ws.qcell[ws.qorder[p]];
    Eigen::Index c0[3], c1[3];
    knn_cell_block(ws, cell, c0, c1);
    Eigen::Index m = 0;
    for (Eigen::Index cz = c0[2]; cz <= c1[2]; ++cz)
      for (Eigen::Index cy = c0[1]; cy <= c1[1]; ++cy) {
        const Eigen::Index row = (cz * ws.dims[1] + cy) * ws.dims[0];
        const Eigen::Index s = ws.cell_start[row + c0[0]], e = ws.cell_start[row + c1[0] + 1];
        std::copy(ws.x.data() + s, ws.x.data() + e, bx + m);
        std::copy(ws.y.data() + s, ws.y.data() + e, by + m);
        std::copy(ws.z.data() + s, ws.z.data() + e, bz + m);
        std::copy(ws.ids.data() + s, ws.ids.data() + e, bid + m);
        m += e - s;
      }
    for (; p < end && ws.qcell[ws.qorder[p]] == cell; ++p) {
      const Eigen::Index qi = ws.qorder[p];
      const Scalar q[3] = {Scalar(queries(qi, 0)), Scalar(queries(qi, 1)), Scalar(queries(qi, 2))};
      sel.reset();
      bool done = false;
      bool sorted = false;
      if (m >= sel.k) {
        knn_distances(bx, by, bz, m, q[0], q[1], q[2], dist);
        Scalar kth;
#ifdef GMAP_KNN_HAS_AVX512
        if constexpr (std::is_same_v<Scalar, float>) {
          if (sel.k <= 128) {
            knn_select_block_avx512(dist, bid, m, sel.k, keys, sel.buf);
            sel.m = sel.k;
            sorted = true;
          }
        }
#endif
        if (!sorted)
          for (Eigen::Index j = 0; j < m; ++j) sel.offer(dist[j], bid[j]);
        kth = sorted ? sel.dist(sel.k - 1) : sel.kth();
        const Scalar bound = knn_block_bound(ws, q, c0, c1);
        done = bound == std::numeric_limits<Scalar>::infinity() ||
               (bound > Scalar(0) && kth < bound * bound);
      }
      if (!done) {
        sel.reset();
        sorted = false;
        knn_grid_query(ws, q, buf, sel);
      }
      if (!sorted) sel.finish();
      emit(qi, sel);
    }
  }
}

}  // namespace gmap::detail
