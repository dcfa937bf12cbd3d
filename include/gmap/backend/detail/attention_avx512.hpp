/// @file
/// Fused multi-head attention core for float on AVX-512 (used by nn::MultiHeadAttention with
/// backend::Cpu): per (sequence, head, block of query rows) S = Q_blk·Kᵀ/√D, a row softmax and
/// O_blk = P·V, so that the rb × T probability block never leaves L2. The forward saves only
/// the log-sum-exp of each score row; the backward recomputes P = exp(S − lse) block by block
/// (FlashAttention, Dao et al. 2022), so no (B·H·T) × T buffer exists at all.
///
/// Compiled only when __AVX512F__ is defined (see sgemm_avx512.hpp).
#pragma once

#include "gmap/backend/detail/sgemm_avx512.hpp"
#include "gmap/backend/detail/vector_math_avx512.hpp"

#if defined(GMAP_HAS_SGEMM_AVX512)

#include <cmath>
#include <utility>

#include "gmap/core/parallel.hpp"

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace gmap::detail::avx512 {

/// In place s_j ← exp(s_j − max) over one row of t floats; returns {max, Σ exp(s_j − max)}.
inline std::pair<float, float> exp_row(float* s, index t) {
  __m512 mx = _mm512_set1_ps(-INFINITY);
  index j = 0;
  for (; j + 16 <= t; j += 16) mx = _mm512_max_ps(mx, _mm512_loadu_ps(s + j));
  if (j < t) mx = _mm512_max_ps(mx, _mm512_mask_loadu_ps(mx, mask_first(t - j), s + j));
  const float m = _mm512_reduce_max_ps(mx);
  const __m512 vm = _mm512_set1_ps(m);
  __m512 sum = _mm512_setzero_ps();
  for (j = 0; j + 16 <= t; j += 16) {
    const __m512 e = exp_ps(_mm512_sub_ps(_mm512_loadu_ps(s + j), vm));
    _mm512_storeu_ps(s + j, e);
    sum = _mm512_add_ps(sum, e);
  }
  if (j < t) {
    const __mmask16 k = mask_first(t - j);
    const __m512 e = exp_ps(_mm512_sub_ps(_mm512_maskz_loadu_ps(k, s + j), vm));
    _mm512_mask_storeu_ps(s + j, k, e);
    sum = _mm512_mask_add_ps(sum, k, sum, e);
  }
  return {m, _mm512_reduce_add_ps(sum)};
}

/// In place s ← alpha·s over t floats.
inline void scale_row(float* s, index t, float alpha) {
  const __m512 a = _mm512_set1_ps(alpha);
  for (index j = 0; j < t; j += 16) {
    const __mmask16 k = mask_first(t - j);
    _mm512_mask_storeu_ps(s + j, k, _mm512_mul_ps(_mm512_maskz_loadu_ps(k, s + j), a));
  }
}

/// In-place softmax of one row of t floats; returns its log-sum-exp max + log Σ exp(s − max).
inline float softmax_row(float* s, index t) {
  const auto [m, z] = exp_row(s, t);
  scale_row(s, t, 1.0f / z);
  return m + std::log(z);
}

/// Query rows per block: a multiple of the micro-tile height whose rb × T score block stays in
/// the 1 MiB L2 together with the packed K and V.
inline constexpr index kAttentionRows = 8 * kMR;
inline index attention_row_block(index t) { return t > 1024 ? kAttentionRows / 2 : kAttentionRows; }
/// Row stride of the score block: T rounded up to 16 plus 16, so rows are 64-byte aligned and
/// never a multiple of 4 KiB apart (no L1 set aliasing between the rows a micro-kernel reads).
inline index attention_score_stride(index t) { return (t + 15) / 16 * 16 + 16; }

/// Forward core. qkv: (B·T) × 3C row-major (columns q, k, v, each H heads of D = C/H);
/// o: (B·T) × C, receives [O_1 … O_H]; lse: B·H·T, row b·H·T + h·T + i gets the log-sum-exp of
/// score row i of head h of sequence b. Parallel over (sequence, head, row block).
/// keep_p: null, or (B·H·T) rows of attention_score_stride(T) floats that receive the softmax
/// probabilities P (row b·H·T + h·T + i, columns [0, T)) for attention_backward to reuse.
inline void attention_forward(index batch, index t, index c, index heads, const float* qkv,
                              float* o, float* lse, float* keep_p = nullptr) {
  const index d = c / heads, ldq = 3 * c, rb = attention_row_block(t);
  const index lds = attention_score_stride(t), blocks = (t + rb - 1) / rb;
  const float scale = 1.0f / std::sqrt(float(d));
  gmap::parallel_for(batch * heads * blocks, [&](std::ptrdiff_t i0, std::ptrdiff_t i1, unsigned) {
    thread_local PackedB kt, v;
    float* buffer = keep_p ? nullptr : thread_buffer(2).ensure(std::size_t(rb) * lds);
    index packed = -1;
    for (index item = i0; item < i1; ++item) {
      const index bh = item / blocks, r0 = (item % blocks) * rb, rows = std::min(rb, t - r0);
      const index b = bh / heads, h = bh % heads;
      const float* base = qkv + b * t * ldq + h * d;
      float* s = keep_p ? keep_p + (bh * t + r0) * lds : buffer;
      if (bh != packed) {
        kt.pack(d, t, base + c, 1, ldq);     // Kᵀ: (p, j) = K(j, p)
        v.pack(t, d, base + 2 * c, ldq, 1);  // V
        packed = bh;
      }
      // S = Q_blk·Kᵀ/√D: (rows, T)
      sgemm_packed(rows, scale, base + r0 * ldq, ldq, 1, kt, 0.0f, s, lds);
      // E = exp(S − rowmax), P = E / rowsum(E). Unless P is kept, the division is applied to the
      // D columns of O instead of the T columns of E.
      float inv_sum[kAttentionRows];
      for (index i = 0; i < rows; ++i) {
        const auto [m, z] = exp_row(s + i * lds, t);
        lse[bh * t + r0 + i] = m + std::log(z);
        inv_sum[i] = 1.0f / z;
        if (keep_p) scale_row(s + i * lds, t, inv_sum[i]);
      }
      // O_blk = P·V: (rows, D)
      float* ob = o + (b * t + r0) * c + h * d;
      sgemm_packed(rows, 1.0f, s, lds, 1, v, 0.0f, ob, c);
      if (!keep_p)
        for (index i = 0; i < rows; ++i) scale_row(ob + i * c, d, inv_sum[i]);
    }
  });
}

/// D_i = dO_i · O_i for the rows of one head block (FlashAttention-2's rowsum(dO ⊙ O), equal to
/// Σ_j P_ij·dP_ij since O = P·V and dP = dO·Vᵀ): rows of d floats at row stride c.
inline void attention_row_dots(index rows, index d, const float* dO, const float* o, index c,
                               float* dots) {
  for (index i = 0; i < rows; ++i) {
    __m512 acc = _mm512_setzero_ps();
    for (index j = 0; j < d; j += 16) {
      const __mmask16 k = mask_first(d - j);
      acc = _mm512_fmadd_ps(_mm512_maskz_loadu_ps(k, dO + i * c + j),
                            _mm512_maskz_loadu_ps(k, o + i * c + j), acc);
    }
    dots[i] = _mm512_reduce_add_ps(acc);
  }
}

/// Backward core: given dO = ∂L/∂[O_1 … O_H] ((B·T) × C) and the forward's output o ((B·T) × C),
/// writes dqkv ((B·T) × 3C, every element) from qkv and the forward's lse. Per (sequence, head),
/// per row block: P = exp(S − lse) (or read from kept_p, the forward's keep_p, skipping the
/// Q·Kᵀ product and the exponentials), dP = dO·Vᵀ, dS = P ⊙ (dP − rowsum(dO ⊙ O)) (for a
/// recomputed P the exp and dS are taken by the products' stores, Epilogue::shift),
/// dV += Pᵀ·dO, dQ = dS·K/√D, dK += dSᵀ·Q/√D. Parallel over (sequence, head), since dK and dV
/// accumulate over the row blocks. Only one block of P and of dS exists at a time (rb × T floats
/// each per thread, L2-resident); dV is taken after dS, when the rows of P have just been read
/// and so are in L2 also where they come from kept_p. (Keeping dS and P for the whole head and
/// taking dK and dV as two depth-T products measured 1–2% slower in the whole TransformerBlock,
/// which then holds 2 MiB per thread outside L2.)
inline void attention_backward(index batch, index t, index c, index heads, const float* qkv,
                               const float* o, const float* dout, const float* lse,
                               const float* kept_p, float* dqkv) {
  const index d = c / heads, ldq = 3 * c, rb = attention_row_block(t);
  const index lds = attention_score_stride(t), blocks = (t + rb - 1) / rb;
  const float scale = 1.0f / std::sqrt(float(d));
  gmap::parallel_for(batch * heads, [&](std::ptrdiff_t i0, std::ptrdiff_t i1, unsigned) {
    thread_local PackedB kt, vt, kn;
    float* ds = thread_buffer(2).ensure(std::size_t(kept_p ? 1 : 2) * rb * lds);
    float* p_block = kept_p ? nullptr : ds + rb * lds;  // the recomputed block of P
    for (index bh = i0; bh < i1; ++bh) {
      const index b = bh / heads, h = bh % heads;
      const float* base = qkv + b * t * ldq + h * d;
      float* dbase = dqkv + b * t * ldq + h * d;
      if (!kept_p) kt.pack(d, t, base + c, 1, ldq);  // Kᵀ
      vt.pack(d, t, base + 2 * c, 1, ldq);           // Vᵀ
      kn.pack(t, d, base + c, ldq, 1);               // K
      for (index blk = 0; blk < blocks; ++blk) {
        const index r0 = blk * rb, rows = std::min(rb, t - r0);
        const float* q = base + r0 * ldq;
        const float* dO = dout + (b * t + r0) * c + h * d;
        const float beta = blk == 0 ? 0.0f : 1.0f;  // dK and dV: the first block writes
        const float* p = kept_p ? kept_p + (bh * t + r0) * lds : p_block;
        if (!kept_p) {
          // forward was: P = softmax(Q·Kᵀ/√D) = exp(S − lse), the exp taken in the store
          sgemm_packed(rows, scale, q, ldq, 1, kt, 0.0f, p_block, lds,
                       Epilogue{.shift = lse + bh * t + r0});
        }
        // forward was: O = P·V. dP = dO·Vᵀ, then dS = P ⊙ (dP − D): by the product's store where
        // P is the block just recomputed (in L2); a kept P is read from memory, and streams
        // faster through its own pass, row by row, than tile by tile in the store.
        float dots[kAttentionRows];
        attention_row_dots(rows, d, dO, o + (b * t + r0) * c + h * d, c, dots);
        const Epilogue to_ds{.shift = dots, .factor = p, .ldf = lds};
        if (!kept_p) {
          sgemm_packed(rows, 1.0f, dO, c, 1, vt, 0.0f, ds, lds, to_ds);
        } else {
          sgemm_packed(rows, 1.0f, dO, c, 1, vt, 0.0f, ds, lds);
          row_map_tile(ds, lds, rows, t, to_ds);  // the same map over the whole block
        }
        sgemm(t, d, rows, 1.0f, p, 1, lds, dO, c, 1, beta, dbase + 2 * c, ldq);  // dV += Pᵀ·dO
        // forward was: S = Q·Kᵀ/√D
        sgemm_packed(rows, scale, ds, lds, 1, kn, 0.0f, dbase + r0 * ldq, ldq);  // dQ = dS·K/√D
        sgemm(t, d, rows, scale, ds, 1, lds, q, ldq, 1, beta, dbase + c, ldq);  // dK += dSᵀ·Q/√D
      }
    }
  });
}

}  // namespace gmap::detail::avx512

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // GMAP_HAS_SGEMM_AVX512
