/// @file
/// AVX-512 kernels of gmap::knn for float (compiled only where __AVX512F__ and __AVX512VL__ are
/// defined, e.g. with -march=native on a CPU that has it): squared distances without fused
/// multiply-adds (the same rounding as dx·dx + dy·dy + dz·dz evaluated left to right), and an exact
/// top-K selection over a gathered block of candidates using 64-bit (distance bits, index) keys, so
/// ties go to the lower index exactly as in the scalar path.
#pragma once

#if defined(__AVX512F__) && defined(__AVX512VL__)
#include <immintrin.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>

#define GMAP_KNN_HAS_AVX512 1

// GCC 12's intrinsics initialize their "undefined" operands from themselves, which
// -Wmaybe-uninitialized reports at every use; the values are never read.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace gmap::detail {

/// Squared distances of 16 points to q, rounded as ((dx·dx + dy·dy) + dz·dz) with no fusion.
inline __m512 knn_sq16_avx512(__m512 x, __m512 y, __m512 z, __m512 qx, __m512 qy, __m512 qz) {
  constexpr int R = _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC;
  constexpr __mmask16 all = 0xffff;
  const __m512 dx = _mm512_sub_ps(x, qx), dy = _mm512_sub_ps(y, qy), dz = _mm512_sub_ps(z, qz);
  const __m512 s = _mm512_maskz_add_round_ps(all, _mm512_maskz_mul_round_ps(all, dx, dx, R),
                                             _mm512_maskz_mul_round_ps(all, dy, dy, R), R);
  return _mm512_maskz_add_round_ps(all, s, _mm512_maskz_mul_round_ps(all, dz, dz, R), R);
}

/// d[j] = ‖p_j − q‖² for n structure-of-arrays points (the tail is masked).
inline void knn_distances_avx512(const float* x, const float* y, const float* z, Eigen::Index n,
                                 float qx, float qy, float qz, float* d) {
  const __m512 vx = _mm512_set1_ps(qx), vy = _mm512_set1_ps(qy), vz = _mm512_set1_ps(qz);
  Eigen::Index j = 0;
  for (; j + 16 <= n; j += 16)
    _mm512_storeu_ps(d + j, knn_sq16_avx512(_mm512_loadu_ps(x + j), _mm512_loadu_ps(y + j),
                                            _mm512_loadu_ps(z + j), vx, vy, vz));
  if (j < n) {
    const __mmask16 m = __mmask16((1u << unsigned(n - j)) - 1u);
    _mm512_mask_storeu_ps(
        d + j, m,
        knn_sq16_avx512(_mm512_maskz_loadu_ps(m, x + j), _mm512_maskz_loadu_ps(m, y + j),
                        _mm512_maskz_loadu_ps(m, z + j), vx, vy, vz));
  }
}

/// Keys (distance bits << 32 | index) of candidates [j, j + 8); lanes at or beyond n get the
/// largest key, which never enters a result.
inline __m512i knn_keys8_avx512(const float* d, const Eigen::Index* ids, Eigen::Index j,
                                Eigen::Index n) {
  const Eigen::Index left = n - j;
  const __mmask8 m = left >= 8 ? __mmask8(0xff) : __mmask8((1u << unsigned(left)) - 1u);
  const __m256i bits = _mm256_maskz_loadu_epi32(m, d + j);
  const __m512i hi = _mm512_slli_epi64(_mm512_cvtepu32_epi64(bits), 32);
  const __m512i id = _mm512_maskz_loadu_epi64(m, ids + j);
  return _mm512_mask_or_epi64(_mm512_set1_epi64(-1), m, hi, id);
}

/// Inserts the 8 keys `t` into the per-lane ascending lists a[0] ≤ … ≤ a[L−1] (keeps the L
/// smallest of each lane).
template <int L>
inline void knn_lane_insert(__m512i (&a)[L], __m512i t) {
  for (int l = 0; l < L; ++l) {
    const __m512i lo = _mm512_min_epu64(a[l], t);
    t = _mm512_max_epu64(a[l], t);
    a[l] = lo;
  }
}

/// Exact top-K (K ≤ L·8 lanes' lists merged) for small K: per-lane lists of length L = K, then
/// K extractions of the global minimum. out[0, K) ascending.
template <int L>
inline void knn_select_small_avx512(const float* d, const Eigen::Index* ids, Eigen::Index n,
                                    Eigen::Index K, std::uint64_t* out) {
  __m512i a[L];
  for (int l = 0; l < L; ++l) a[l] = _mm512_set1_epi64(-1);
  for (Eigen::Index j = 0; j < n; j += 8) knn_lane_insert<L>(a, knn_keys8_avx512(d, ids, j, n));
  for (Eigen::Index k = 0; k < K; ++k) {
    const std::uint64_t mn = _mm512_reduce_min_epu64(a[0]);
    out[k] = mn;
    // Keys are unique (indices are), so exactly one lane holds the minimum: shift that lane.
    const __mmask8 hit = _mm512_cmpeq_epu64_mask(a[0], _mm512_set1_epi64(std::int64_t(mn)));
    for (int l = 0; l + 1 < L; ++l) a[l] = _mm512_mask_mov_epi64(a[l], hit, a[l + 1]);
    a[L - 1] = _mm512_mask_mov_epi64(a[L - 1], hit, _mm512_set1_epi64(-1));
  }
}

/// Exact top-K for larger K: per-lane lists of length L = ⌈K/8⌉ give a threshold τ (the largest
/// lane's L-th key: at least 8·L ≥ K keys are ≤ τ), the keys ≤ τ are compressed into `scratch`
/// (n + 8 entries) and sorted. out[0, K) ascending.
template <int L>
inline void knn_select_large_avx512(const float* d, const Eigen::Index* ids, Eigen::Index n,
                                    Eigen::Index K, std::uint64_t* scratch, std::uint64_t* out) {
  __m512i a[L];
  for (int l = 0; l < L; ++l) a[l] = _mm512_set1_epi64(-1);
  for (Eigen::Index j = 0; j < n; j += 8) knn_lane_insert<L>(a, knn_keys8_avx512(d, ids, j, n));
  const __m512i tau = _mm512_set1_epi64(std::int64_t(_mm512_reduce_max_epu64(a[L - 1])));
  Eigen::Index c = 0;
  for (Eigen::Index j = 0; j < n; j += 8) {
    const __m512i key = knn_keys8_avx512(d, ids, j, n);
    const __mmask8 keep = _mm512_cmple_epu64_mask(key, tau);
    _mm512_storeu_si512(scratch + c, _mm512_maskz_compress_epi64(keep, key));
    c += __builtin_popcount(unsigned(keep));
  }
  std::sort(scratch, scratch + c);
  std::copy(scratch, scratch + K, out);
}

/// Top-K by extraction from per-lane lists of length L > ⌈K/8⌉: the global minimum is taken K
/// times from the lane heads. Exact unless a lane whose list was full (it may hold more than L
/// candidates) had all L extracted: its next candidate is unknown, and false is returned.
template <int L>
inline bool knn_select_lanes_avx512(const float* d, const Eigen::Index* ids, Eigen::Index n,
                                    Eigen::Index K, std::uint64_t* out) {
  const __m512i none = _mm512_set1_epi64(-1);
  __m512i a[L];
  for (int l = 0; l < L; ++l) a[l] = none;
  for (Eigen::Index j = 0; j < n; j += 8) knn_lane_insert<L>(a, knn_keys8_avx512(d, ids, j, n));
  const __mmask8 full = _mm512_cmpneq_epu64_mask(a[L - 1], none);
  __m512i taken = _mm512_setzero_si512();
  const __m512i one = _mm512_set1_epi64(1);
  for (Eigen::Index k = 0; k < K; ++k) {
    const std::uint64_t mn = _mm512_reduce_min_epu64(a[0]);
    out[k] = mn;
    const __mmask8 hit = _mm512_cmpeq_epu64_mask(a[0], _mm512_set1_epi64(std::int64_t(mn)));
    for (int l = 0; l + 1 < L; ++l) a[l] = _mm512_mask_mov_epi64(a[l], hit, a[l + 1]);
    a[L - 1] = _mm512_mask_mov_epi64(a[L - 1], hit, none);
    taken = _mm512_mask_add_epi64(taken, hit, taken, one);
  }
  return _mm512_mask_cmpeq_epi64_mask(full, taken, _mm512_set1_epi64(L)) == 0;
}

/// Lists of ⌈K/8⌉ + 6 keys per lane for 5 ≤ K ≤ 64 (a lane then rarely holds more of the K best).
inline bool knn_select_lanes_dispatch(const float* d, const Eigen::Index* ids, Eigen::Index n,
                                      Eigen::Index K, std::uint64_t* out) {
  switch ((K + 7) / 8) {
    case 1:
      return knn_select_lanes_avx512<7>(d, ids, n, K, out);
    case 2:
      return knn_select_lanes_avx512<8>(d, ids, n, K, out);
    case 3:
      return knn_select_lanes_avx512<9>(d, ids, n, K, out);
    case 4:
      return knn_select_lanes_avx512<10>(d, ids, n, K, out);
    case 5:
      return knn_select_lanes_avx512<11>(d, ids, n, K, out);
    case 6:
      return knn_select_lanes_avx512<12>(d, ids, n, K, out);
    case 7:
      return knn_select_lanes_avx512<13>(d, ids, n, K, out);
    default:
      return knn_select_lanes_avx512<14>(d, ids, n, K, out);
  }
}

/// The K (≤ 128) smallest (distance, index) keys of n ≥ K candidates, ascending, into out.
/// @param d       n squared distances
/// @param ids     n point indices (< 2^32)
/// @param scratch n + 8 keys of scratch
inline void knn_select_block_avx512(const float* d, const Eigen::Index* ids, Eigen::Index n,
                                    Eigen::Index K, std::uint64_t* scratch, std::uint64_t* out) {
  switch (K) {
    case 1:
      return knn_select_small_avx512<1>(d, ids, n, K, out);
    case 2:
      return knn_select_small_avx512<2>(d, ids, n, K, out);
    case 3:
      return knn_select_small_avx512<3>(d, ids, n, K, out);
    case 4:
      return knn_select_small_avx512<4>(d, ids, n, K, out);
    default:
      break;
  }
  if (K <= 64 && knn_select_lanes_dispatch(d, ids, n, K, out)) return;
  switch ((K + 7) / 8) {
    case 1:
      return knn_select_large_avx512<1>(d, ids, n, K, scratch, out);
    case 2:
      return knn_select_large_avx512<2>(d, ids, n, K, scratch, out);
    case 3:
      return knn_select_large_avx512<3>(d, ids, n, K, scratch, out);
    case 4:
      return knn_select_large_avx512<4>(d, ids, n, K, scratch, out);
    case 5:
      return knn_select_large_avx512<5>(d, ids, n, K, scratch, out);
    case 6:
      return knn_select_large_avx512<6>(d, ids, n, K, scratch, out);
    case 7:
      return knn_select_large_avx512<7>(d, ids, n, K, scratch, out);
    case 8:
      return knn_select_large_avx512<8>(d, ids, n, K, scratch, out);
    default:
      return knn_select_large_avx512<16>(d, ids, n, K, scratch, out);
  }
}

}  // namespace gmap::detail

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // __AVX512F__ && __AVX512VL__
