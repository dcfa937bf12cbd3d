/// @file
/// Vectorized float math for AVX-512: exp and erf accurate to a few float ulp, and the exact
/// (erf) GELU forward and backward over contiguous arrays. Used by the fused attention and by
/// nn::GELU on backend::Cpu. Compiled only when __AVX512F__ is defined.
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

/// erfc(|x|) for 16 floats, fractional error < 1.2e-7 in exact arithmetic (the Numerical
/// Recipes Chebyshev fit erfc(z) = t·exp(−z² + P(t)), t = 1/(1 + z/2), z = |x|), plus a few
/// float roundings.
inline __m512 erfc_abs_ps(__m512 x) {
  const __m512 ax = _mm512_abs_ps(x);
  const __m512 one = _mm512_set1_ps(1.0f);
  const __m512 t = _mm512_div_ps(one, _mm512_fmadd_ps(_mm512_set1_ps(0.5f), ax, one));
  __m512 p = _mm512_set1_ps(0.17087277f);
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-0.82215223f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(1.48851587f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-1.13520398f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(0.27886807f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-0.18628806f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(0.09678418f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(0.37409196f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(1.00002368f));
  p = _mm512_fmadd_ps(p, t, _mm512_set1_ps(-1.26551223f));
  return _mm512_mul_ps(t, exp_ps(_mm512_fnmadd_ps(ax, ax, p)));
}

/// erf(x) = sign(x)·(1 − erfc(|x|)) for 16 floats; absolute error ≤ 2.5e-7.
inline __m512 erf_ps(__m512 x) {
  const __m512 r = _mm512_sub_ps(_mm512_set1_ps(1.0f), erfc_abs_ps(x));
  return _mm512_castsi512_ps(_mm512_or_si512(
      _mm512_castps_si512(r),
      _mm512_and_si512(_mm512_castps_si512(x), _mm512_set1_epi32(int(0x80000000)))));
}

/// 1 + erf(x) for 16 floats without the cancellation of 1 + (−1 + ε) for negative x:
/// erfc(|x|) when x < 0, 2 − erfc(|x|) otherwise (relative error a few ulp for x < 0).
inline __m512 one_plus_erf_ps(__m512 x) {
  const __m512 e = erfc_abs_ps(x);
  const __mmask16 neg = _mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_LT_OQ);
  return _mm512_mask_blend_ps(neg, _mm512_sub_ps(_mm512_set1_ps(2.0f), e), e);
}

/// y = ½·x·(1 + erf(x/√2)) over n contiguous floats.
inline void gelu_forward(const float* x, float* y, index n) {
  const __m512 half = _mm512_set1_ps(0.5f);
  const __m512 rsqrt2 = _mm512_set1_ps(0.70710678118654752f);
  for (index i = 0; i < n; i += 16) {
    const __mmask16 k = mask_first(n - i);
    const __m512 v = _mm512_maskz_loadu_ps(k, x + i);
    const __m512 e = one_plus_erf_ps(_mm512_mul_ps(v, rsqrt2));
    _mm512_mask_storeu_ps(y + i, k, _mm512_mul_ps(_mm512_mul_ps(half, v), e));
  }
}

/// dx = dy ⊙ (Φ(x) + x·φ(x)), Φ(x) = ½·(1 + erf(x/√2)), φ(x) = exp(−x²/2)/√(2π), n floats.
inline void gelu_backward(const float* x, const float* dy, float* dx, index n) {
  const __m512 half = _mm512_set1_ps(0.5f);
  const __m512 rsqrt2 = _mm512_set1_ps(0.70710678118654752f);
  const __m512 rsqrt2pi = _mm512_set1_ps(0.39894228040143267794f);
  for (index i = 0; i < n; i += 16) {
    const __mmask16 k = mask_first(n - i);
    const __m512 v = _mm512_maskz_loadu_ps(k, x + i);
    const __m512 cdf = _mm512_mul_ps(half, one_plus_erf_ps(_mm512_mul_ps(v, rsqrt2)));
    const __m512 pdf =
        _mm512_mul_ps(rsqrt2pi, exp_ps(_mm512_mul_ps(_mm512_set1_ps(-0.5f), _mm512_mul_ps(v, v))));
    _mm512_mask_storeu_ps(
        dx + i, k, _mm512_mul_ps(_mm512_maskz_loadu_ps(k, dy + i), _mm512_fmadd_ps(v, pdf, cdf)));
  }
}

}  // namespace gmap::detail::avx512

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // GMAP_HAS_SGEMM_AVX512
