/// @file
/// LayerNorm backward rows for float on AVX-512 (used by nn::LayerNorm with backend::Cpu): one
/// pass over dy and x̂ per row that also accumulates the parameter gradients, instead of a
/// column-sum pass and a row pass with several sweeps each. Compiled only when __AVX512F__ is
/// defined (see sgemm_avx512.hpp).
#pragma once

#include "gmap/backend/detail/sgemm_avx512.hpp"

#if defined(GMAP_HAS_SGEMM_AVX512)

namespace gmap::detail::avx512 {

/// For rows [r0, r1) of N × C row-major matrices (row stride c): with ĝ = dy ⊙ γ,
/// out = rstd·(ĝ − mean(ĝ) − x̂·mean(ĝ ⊙ x̂)) (+ residual when it is not null), and
/// dgamma[j] += Σ_rows dy ⊙ x̂, dbeta[j] += Σ_rows dy (c floats each, the caller's partial sums).
/// out may be dy (each row is read before it is written) but not x̂, residual or the sums.
inline void layer_norm_backward_rows(index r0, index r1, index c, const float* dy,
                                     const float* xhat, const float* rstd, const float* gamma,
                                     const float* residual, float* out, float* dgamma,
                                     float* dbeta) {
  const float inv_c = 1.0f / float(c);
  for (index i = r0; i < r1; ++i) {
    const float* dyi = dy + i * c;
    const float* xi = xhat + i * c;
    __m512 s1 = _mm512_setzero_ps(), s2 = _mm512_setzero_ps();
    for (index j = 0; j < c; j += 16) {
      const __mmask16 k = mask_first(c - j);
      const __m512 d = _mm512_maskz_loadu_ps(k, dyi + j), x = _mm512_maskz_loadu_ps(k, xi + j);
      const __m512 g = _mm512_mul_ps(d, _mm512_maskz_loadu_ps(k, gamma + j));
      s1 = _mm512_add_ps(s1, g);
      s2 = _mm512_fmadd_ps(g, x, s2);
      _mm512_mask_storeu_ps(dgamma + j, k,
                            _mm512_fmadd_ps(d, x, _mm512_maskz_loadu_ps(k, dgamma + j)));
      _mm512_mask_storeu_ps(dbeta + j, k, _mm512_add_ps(d, _mm512_maskz_loadu_ps(k, dbeta + j)));
    }
    const __m512 m1 = _mm512_set1_ps(_mm512_reduce_add_ps(s1) * inv_c);
    const __m512 m2 = _mm512_set1_ps(_mm512_reduce_add_ps(s2) * inv_c);
    const __m512 r = _mm512_set1_ps(rstd[i]);
    float* oi = out + i * c;
    for (index j = 0; j < c; j += 16) {
      const __mmask16 k = mask_first(c - j);
      const __m512 g =
          _mm512_mul_ps(_mm512_maskz_loadu_ps(k, dyi + j), _mm512_maskz_loadu_ps(k, gamma + j));
      const __m512 x = _mm512_maskz_loadu_ps(k, xi + j);
      __m512 v = _mm512_mul_ps(_mm512_sub_ps(_mm512_fnmadd_ps(x, m2, g), m1), r);
      if (residual) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(k, residual + i * c + j));
      _mm512_mask_storeu_ps(oi + j, k, v);
    }
  }
}

}  // namespace gmap::detail::avx512

#endif  // GMAP_HAS_SGEMM_AVX512
