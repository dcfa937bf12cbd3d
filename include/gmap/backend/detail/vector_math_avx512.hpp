/// @file
/// Vectorized float math for AVX-512: exp accurate to a few float ulp, used by the fused
/// attention's softmax. (GELU keeps Eigen's vectorized erf: a Chebyshev erfc with a division
/// measured 3× slower than Eigen's rational erf here.) Compiled only when __AVX512F__ is defined.
#pragma once

#include "gmap/backend/detail/sgemm_avx512.hpp"

#if defined(GMAP_HAS_SGEMM_AVX512)

#include <immintrin.h>

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace gmap::detail::avx512 {

/// e^x for 16 floats, relative error ≤ 2 ulp on [-87, 88] (Cephes expf: x = n·ln2 + r with
/// ln2 split in two, e^r by its degree-7 Taylor-like minimax polynomial, 2ⁿ by vscalefps, which
/// also flushes to 0 below the range and saturates to +inf above it).
inline __m512 exp_ps(__m512 x) {
  x = _mm512_max_ps(_mm512_min_ps(x, _mm512_set1_ps(89.0f)), _mm512_set1_ps(-104.0f));
  const __m512 n = _mm512_roundscale_ps(_mm512_mul_ps(x, _mm512_set1_ps(1.44269504088896341f)),
                                        _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512 r = _mm512_fnmadd_ps(n, _mm512_set1_ps(0.693359375f), x);
  r = _mm512_fnmadd_ps(n, _mm512_set1_ps(-2.12194440e-4f), r);
  __m512 p = _mm512_set1_ps(1.9875691500e-4f);
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.3981999507e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(8.3334519073e-3f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(4.1665795894e-2f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.6666665459e-1f));
  p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(5.0000001201e-1f));
  p = _mm512_fmadd_ps(p, _mm512_mul_ps(r, r), _mm512_add_ps(r, _mm512_set1_ps(1.0f)));
  return _mm512_scalef_ps(p, n);
}

}  // namespace gmap::detail::avx512

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // GMAP_HAS_SGEMM_AVX512
