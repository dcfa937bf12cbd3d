/// @file
/// Exact farthest point sampling (FPS), the centre selection of eq. 2 of the GMAP paper:
/// a structure-of-arrays, SIMD (Eigen packet) loop, parallel over points for large clouds.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <limits>
#include <new>
#include <thread>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"
#include "gmap/geometry/detail/check.hpp"

namespace gmap {

/// Options of farthest_point_sampling.
struct FpsOptions {
  /// Threads for the distance updates: 0 chooses automatically (all of the pool's threads when
  /// #P ≥ 32768, one otherwise), 1 runs serially. The result never depends on it.
  unsigned threads = 0;
};

/// Reusable scratch memory of farthest_point_sampling. Grows to the largest cloud seen and is
/// then reused, so steady-state calls allocate nothing. Not shareable between concurrent calls.
template <class Scalar>
struct FpsWorkspace {
  using Array = Eigen::Array<Scalar, Eigen::Dynamic, 1>;
  Array x, y, z, dist;  ///< coordinates as structure of arrays, and distance to the sample set
  /// Makes room for n points (no allocation when n fits the current capacity).
  void reserve(Eigen::Index n) {
    if (x.size() < n) {
      x.resize(n);
      y.resize(n);
      z.resize(n);
      dist.resize(n);
    }
  }
};

namespace detail {

/// Points per SIMD block: the block maxima are kept so the argmax needs one scalar scan of a
/// single block instead of the whole range.
inline constexpr Eigen::Index fps_block = 256;

/// Updates dist[b, e) with the distance to (px, py, pz) and returns the first index of the
/// largest value in [b, e) (the lowest one among ties), -1 if the range is empty.
template <class Scalar>
Eigen::Index fps_update(FpsWorkspace<Scalar>& ws, Eigen::Index b, Eigen::Index e, Scalar px,
                        Scalar py, Scalar pz, Scalar& best) {
  using Map = Eigen::Map<Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  using CMap = Eigen::Map<const Eigen::Array<Scalar, Eigen::Dynamic, 1>>;
  best = -std::numeric_limits<Scalar>::infinity();
  Eigen::Index best_block = -1;
  for (Eigen::Index s = b; s < e; s += fps_block) {
    const Eigen::Index len = std::min(fps_block, e - s);
    Map d(ws.dist.data() + s, len);
    CMap x(ws.x.data() + s, len), y(ws.y.data() + s, len), z(ws.z.data() + s, len);
    // dx·dx + dy·dy + dz·dz in this order, as the classic definition states.
    d = d.min((x - px).square() + (y - py).square() + (z - pz).square());
    const Scalar m = d.maxCoeff();
    if (m > best) {  // strict: the earliest block wins a tie
      best = m;
      best_block = s;
    }
  }
  if (best_block < 0) return -1;
  const Scalar* d = ws.dist.data();
  const Eigen::Index stop = std::min(best_block + fps_block, e);
  for (Eigen::Index i = best_block; i < stop; ++i)
    if (d[i] == best) return i;
  return best_block;  // unreachable: the block holds its maximum
}

inline void cpu_relax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#elif defined(__aarch64__)
  asm volatile("yield");
#endif
}

/// A sense-reversing spin barrier for the few threads of one FPS run. Spinning (with a yield
/// after a while, since the machine may be oversubscribed) costs ~0.1–0.5 µs per round, where
/// a condition variable would cost tens of µs per FPS iteration.
struct SpinBarrier {
  alignas(64) std::atomic<unsigned> count{0};
  alignas(64) std::atomic<unsigned> generation{0};
  unsigned parties = 1;
  void arrive_and_wait() {
    const unsigned gen = generation.load(std::memory_order_acquire);
    if (count.fetch_add(1, std::memory_order_acq_rel) + 1 == parties) {
      count.store(0, std::memory_order_relaxed);
      generation.store(gen + 1, std::memory_order_release);
      return;
    }
    for (unsigned spin = 0; generation.load(std::memory_order_acquire) == gen; ++spin) {
      if (spin < 4096)
        cpu_relax();
      else
        std::this_thread::yield();
    }
  }
};

struct alignas(64) FpsSlot {
  double value;
  Eigen::Index index;
};

}  // namespace detail

/// Exact farthest point sampling: `I(0) = seed`; each next sample is the point whose squared
/// distance (dx·dx + dy·dy + dz·dz) to its nearest already selected sample is largest, the
/// lowest index winning ties. Selected points are excluded from later picks, so the S indices
/// are always distinct: on clouds with at least S distinct points this is exactly the classic
/// definition (a selected point is at distance 0); on clouds with duplicates, once every
/// remaining point is at distance 0 the lowest unselected index is taken (an all-identical
/// cloud gives seed, 0, 1, 2, ... skipping seed). Used for the patch centres of eq. 2.
///
/// Cost O(#P·S) with SIMD over points; for #P ≥ 32768 (or FpsOptions::threads > 1) the points
/// are split over threads that meet at a spin barrier once per sample.
/// @param[in]  P     #P by 3 points, finite, #P ≥ 1
/// @param[in]  S     number of samples, 1 ≤ S ≤ #P
/// @param[in]  seed  the first sample, 0 ≤ seed < #P
/// @param[out] I     S indices into P (resized), I(0) = seed
/// @param[in,out] ws scratch memory, reused between calls
/// @param[in]  options thread count
/// @throws gmap::invalid_argument for an empty cloud, a column count other than 3, NaN/inf
///         coordinates, S outside [1, #P] or seed outside [0, #P)
template <class DerivedP, class DerivedI, class Scalar>
void farthest_point_sampling(const Eigen::MatrixBase<DerivedP>& P, Eigen::Index S,
                             Eigen::Index seed, Eigen::PlainObjectBase<DerivedI>& I,
                             FpsWorkspace<Scalar>& ws, const FpsOptions& options = {}) {
  detail::check_cloud("farthest_point_sampling", "P", P);
  const Eigen::Index n = P.rows();
  if (S < 1 || S > n)
    detail::raise<invalid_argument>("farthest_point_sampling", "S = ", S,
                                    " is outside [1, #P] with #P = ", n,
                                    "; request between 1 and #P samples");
  if (seed < 0 || seed >= n)
    detail::raise<invalid_argument>("farthest_point_sampling", "seed = ", seed,
                                    " is outside [0, #P) with #P = ", n,
                                    "; pass the index of a point of P");
  if (I.size() != S) I.resize(S);
  ws.reserve(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    ws.x[i] = Scalar(P(i, 0));
    ws.y[i] = Scalar(P(i, 1));
    ws.z[i] = Scalar(P(i, 2));
  }
  ws.dist.head(n).setConstant(std::numeric_limits<Scalar>::infinity());
  I(0) = typename DerivedI::Scalar(seed);
  if (S == 1) return;

  unsigned threads = options.threads;
  if (threads == 0) threads = n >= 32768 ? ThreadPool::global().threads() : 1u;
  threads = std::min<unsigned>({threads, ThreadPool::global().threads(), 64u});
  // Each thread needs a few blocks of work for the barrier to pay off.
  threads = unsigned(
      std::max<Eigen::Index>(1, std::min<Eigen::Index>(threads, n / (4 * detail::fps_block))));

  if (threads <= 1) {
    Eigen::Index last = seed;
    for (Eigen::Index s = 1; s < S; ++s) {
      ws.dist[last] = Scalar(-1);  // selected: never picked again
      Scalar best;
      last = detail::fps_update(ws, 0, n, ws.x[last], ws.y[last], ws.z[last], best);
      I(s) = typename DerivedI::Scalar(last);
    }
    return;
  }

  // Parallel: thread t owns a block-aligned range; after each update the threads publish their
  // local argmax in a double-buffered slot, meet at the barrier, and every thread reduces the
  // slots itself (same order, same result), so one barrier per sample suffices.
  detail::SpinBarrier barrier;
  barrier.parties = threads;
  detail::FpsSlot slots[2][64];
  const unsigned T = threads;
  auto range = [&](unsigned t, Eigen::Index& b, Eigen::Index& e) {
    const Eigen::Index blocks = (n + detail::fps_block - 1) / detail::fps_block;
    b = std::min(n, blocks * t / T * detail::fps_block);
    e = std::min(n, blocks * (t + 1) / T * detail::fps_block);
  };
  ThreadPool::global().run(
      std::ptrdiff_t(T),
      [&](std::ptrdiff_t cb, std::ptrdiff_t ce, unsigned) {
        if (ce - cb != std::ptrdiff_t(1)) {
          // The pool ran us serially (nested call): do all ranges in this thread.
          Eigen::Index last = seed;
          for (Eigen::Index s = 1; s < S; ++s) {
            ws.dist[last] = Scalar(-1);
            Scalar best;
            last = detail::fps_update(ws, 0, n, ws.x[last], ws.y[last], ws.z[last], best);
            I(s) = typename DerivedI::Scalar(last);
          }
          return;
        }
        const unsigned t = unsigned(cb);
        Eigen::Index b, e;
        range(t, b, e);
        Eigen::Index last = seed;
        for (Eigen::Index s = 1; s < S; ++s) {
          if (last >= b && last < e) ws.dist[last] = Scalar(-1);
          Scalar best;
          Eigen::Index idx = detail::fps_update(ws, b, e, ws.x[last], ws.y[last], ws.z[last], best);
          detail::FpsSlot& mine = slots[s & 1][t];
          mine.value = idx < 0 ? -1.0 : double(best);
          mine.index = idx;
          barrier.arrive_and_wait();
          double v = -2.0;
          Eigen::Index w = -1;
          for (unsigned u = 0; u < T; ++u) {
            const detail::FpsSlot& o = slots[s & 1][u];
            if (o.index >= 0 && o.value > v) {  // strict: lower range wins ties
              v = o.value;
              w = o.index;
            }
          }
          last = w;
          if (t == 0) I(s) = typename DerivedI::Scalar(last);
        }
      },
      T);
}

/// farthest_point_sampling with a thread-local workspace (allocates only when a cloud larger
/// than any before on this thread arrives).
/// @param[in]  P     #P by 3 points
/// @param[in]  S     number of samples, 1 ≤ S ≤ #P
/// @param[in]  seed  the first sample
/// @param[out] I     S indices into P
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
