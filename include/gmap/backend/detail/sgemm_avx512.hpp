/// @file
/// A packed single-precision GEMM with an AVX-512 micro-kernel (the BLIS/GotoBLAS scheme):
/// C = alpha·op(A)·op(B) + beta·C for row-major C, any strides for A and B.
///
/// Loops, outer to inner: k in blocks of kKC (B's kKC × n block packed into kNR-wide panels),
/// m in blocks of kMC (A's kMC × kKC block packed into kMR-tall panels, L2-resident), the B
/// panels (kKC × kNR, streamed from L2 and reused by every A panel), the A panels, then the kMR ×
/// kNR micro-kernel that keeps its 2·kMR zmm accumulators in registers over the whole kKC depth.
/// Panels are zero-padded, so the kernel always runs full tiles and only its store is masked at the
/// edges. A row-major op(B) whose width is a whole number of panels is not packed at all: the
/// micro-kernel steps through its rows in place (the backward's dy·W and dyᵀ·x, where two
/// threads splitting C by rows would each pack all of B).
///
/// Packing transposes 16 × 16 blocks in registers where the source is strided the wrong way
/// (A not transposed, B transposed: the x·Wᵀ of Linear), so that no case is a scalar gather.
/// Workspaces are thread-local and grow-only: no allocation in steady state.
///
/// Only compiled when __AVX512F__ is defined (GMAP_HAS_SGEMM_AVX512 then is 1); backend::Cpu
/// uses it for float and keeps Eigen for other scalars and other targets.
#pragma once

#if defined(__AVX512F__)
#define GMAP_HAS_SGEMM_AVX512 1

#include <immintrin.h>

#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <new>

#include "gmap/backend/detail/vector_math_avx512.hpp"

// GCC 12 warns inside its own avx512fintrin.h that the masked loads use an uninitialized
// pass-through operand (a false positive for maskz loads); keep the warning out of users' builds.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

namespace gmap::detail::avx512 {

using index = std::ptrdiff_t;

inline constexpr int kMR = 12;  ///< micro-tile rows (broadcast from packed A)
inline constexpr int kNR = 32;  ///< micro-tile columns (two zmm of packed B)
/// Depth of a packed block. 512 (rather than an L1-sized 256) makes the ViT layers' k = 384 and
/// the attention's k = T = 512 single passes: C is then written once, never re-read, which
/// measured 3–4% faster in the block (where C is not cache-hot), equal on lone GEMMs.
inline constexpr int kKC = 512;
inline constexpr int kMC = 144;  ///< rows of a packed A block (multiple of kMR)

/// Grow-only, 64-byte aligned float storage.
class AlignedBuffer {
 public:
  AlignedBuffer() = default;
  AlignedBuffer(const AlignedBuffer&) = delete;
  AlignedBuffer& operator=(const AlignedBuffer&) = delete;
  AlignedBuffer(AlignedBuffer&& o) noexcept : p_(o.p_), cap_(o.cap_) { o.p_ = nullptr, o.cap_ = 0; }
  AlignedBuffer& operator=(AlignedBuffer&& o) noexcept {
    std::swap(p_, o.p_);
    std::swap(cap_, o.cap_);
    return *this;
  }
  ~AlignedBuffer() { std::free(p_); }
  /// At least n floats (contents unspecified after a growth).
  float* ensure(std::size_t n) {
    if (n > cap_) {
      std::free(p_);
      p_ = nullptr;
      cap_ = 0;
      const std::size_t bytes = (n * sizeof(float) + 63) / 64 * 64;
      p_ = static_cast<float*>(std::aligned_alloc(64, bytes));
      if (!p_) throw std::bad_alloc();
      cap_ = n;
    }
    return p_;
  }
  float* data() const { return p_; }

 private:
  float* p_ = nullptr;
  std::size_t cap_ = 0;
};

/// Per-thread workspaces: 0 packed A, 1 packed B, 2 and 3 free for callers (attention scores).
inline AlignedBuffer& thread_buffer(int which) {
  thread_local AlignedBuffer buffers[4];
  return buffers[which];
}

inline __mmask16 mask_first(index count) {
  return count >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << unsigned(count)) - 1u);
}

/// In-register transpose of a 16 × 16 float block: r[i] lane j becomes r[j] lane i.
inline void transpose16(__m512 r[16]) {
  __m512 t[16];
  for (int i = 0; i < 16; i += 2) {
    t[i] = _mm512_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm512_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int i = 0; i < 16; i += 4) {
    r[i] = _mm512_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(1, 0, 1, 0));
    r[i + 1] = _mm512_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(3, 2, 3, 2));
    r[i + 2] = _mm512_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(1, 0, 1, 0));
    r[i + 3] = _mm512_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int i = 0; i < 4; ++i) {
    t[i] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0x88);
    t[i + 4] = _mm512_shuffle_f32x4(r[i], r[i + 4], 0xdd);
    t[i + 8] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0x88);
    t[i + 12] = _mm512_shuffle_f32x4(r[i + 8], r[i + 12], 0xdd);
  }
  for (int i = 0; i < 8; ++i) {
    r[i] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0x88);
    r[i + 8] = _mm512_shuffle_f32x4(t[i], t[i + 8], 0xdd);
  }
}

/// sums[i] += Σ_p op(A)(i, p) over op(A)[0:m, 0:k] ((i, p) at a[i·rs + p·cs]).
inline void add_row_sums(index m, index k, const float* a, index rs, index cs, float* sums) {
  if (rs == 1) {  // rows of the source run along i
    for (index i0 = 0; i0 < m; i0 += 16) {
      const __mmask16 mk = mask_first(m - i0);
      __m512 acc = _mm512_setzero_ps();
      for (index p = 0; p < k; ++p)
        acc = _mm512_add_ps(acc, _mm512_maskz_loadu_ps(mk, a + p * cs + i0));
      _mm512_mask_storeu_ps(sums + i0, mk,
                            _mm512_add_ps(_mm512_maskz_loadu_ps(mk, sums + i0), acc));
    }
    return;
  }
  for (index i = 0; i < m; ++i) {
    float acc = 0.0f;
    for (index p = 0; p < k; ++p) acc += a[i * rs + p * cs];
    sums[i] += acc;
  }
}

/// Packs op(A)[0:mc, 0:kc] (element (i, p) at a[i·rs + p·cs]) into kMR-row panels: panel q
/// holds rows q·kMR.. as kc consecutive groups of kMR floats (zero rows past mc). With `sums`
/// (mc floats) it also adds each row's sum over p to sums[i] (Epilogue::a_sums), from the same
/// reads where the source runs along i.
inline void pack_a(index mc, index kc, const float* a, index rs, index cs, float* pa,
                   float* sums = nullptr) {
  const __mmask16 mr_mask = mask_first(kMR);
  if (rs == 1 && cs != 1 && mc <= kMC) {
    // Columns contiguous along i (a transposed A, e.g. dyᵀ of a weight gradient): copy kMR at a
    // time, 16 depth rows at once for every panel, so that the 16 source rows (mc floats each)
    // are read once from L2 and stay in L1 across the panels.
    constexpr index kSums = (kMC + 15) / 16;
    __m512 acc[kSums];
    for (index v = 0; v < kSums; ++v) acc[v] = _mm512_setzero_ps();
    const index panels = (mc + kMR - 1) / kMR;
    for (index p0 = 0; p0 < kc; p0 += 16) {
      const index pe = std::min<index>(kc, p0 + 16);
      for (index p = p0; p < pe; ++p)
        _mm_prefetch(reinterpret_cast<const char*>(a + (p + 16) * cs), _MM_HINT_T0);
      for (index q = 0; q < panels; ++q) {
        const __mmask16 m = mask_first(mc - q * kMR);
        float* pq = pa + q * kMR * kc;
        for (index p = p0; p < pe; ++p)
          _mm512_mask_storeu_ps(pq + p * kMR, mr_mask,
                                _mm512_maskz_loadu_ps(m, a + p * cs + q * kMR));
      }
      if (sums)
        for (index p = p0; p < pe; ++p)
          for (index v = 0; v * 16 < mc; ++v)
            acc[v] = _mm512_add_ps(
                acc[v], _mm512_maskz_loadu_ps(mask_first(mc - v * 16), a + p * cs + v * 16));
    }
    if (sums)
      for (index v = 0; v * 16 < mc; ++v) {
        const __mmask16 m = mask_first(mc - v * 16);
        _mm512_mask_storeu_ps(sums + v * 16, m,
                              _mm512_add_ps(_mm512_maskz_loadu_ps(m, sums + v * 16), acc[v]));
      }
    return;
  }
  if (sums) add_row_sums(mc, kc, a, rs, cs, sums);
  for (index i0 = 0; i0 < mc; i0 += kMR, pa += kMR * kc) {
    const index mr = std::min<index>(kMR, mc - i0);
    const float* ai = a + i0 * rs;
    if (cs == 1) {  // rows contiguous along p: transpose 16 × 16 blocks
      for (index p0 = 0; p0 < kc; p0 += 16) {
        const index kk = std::min<index>(16, kc - p0);
        const __mmask16 km = mask_first(kk);
        __m512 r[16];
        for (int i = 0; i < mr; ++i)
          _mm_prefetch(reinterpret_cast<const char*>(ai + i * rs + p0 + 32), _MM_HINT_T0);
        for (int i = 0; i < 16; ++i)
          r[i] = i < mr ? _mm512_maskz_loadu_ps(km, ai + i * rs + p0) : _mm512_setzero_ps();
        transpose16(r);
        for (index q = 0; q < kk; ++q) _mm512_mask_storeu_ps(pa + (p0 + q) * kMR, mr_mask, r[q]);
      }
    } else if (rs == 1) {  // columns contiguous along i: copy kMR at a time
      const __mmask16 m = mask_first(mr);
      for (index p = 0; p < kc; ++p)
        _mm512_mask_storeu_ps(pa + p * kMR, mr_mask, _mm512_maskz_loadu_ps(m, ai + p * cs));
    } else {
      for (index p = 0; p < kc; ++p)
        for (index i = 0; i < kMR; ++i) pa[p * kMR + i] = i < mr ? ai[i * rs + p * cs] : 0.0f;
    }
  }
}

/// Packs op(B)[0:kc, 0:nc] (element (p, j) at b[p·rs + j·cs]) into kNR-column panels: panel q
/// holds columns q·kNR.. as kc consecutive rows of kNR floats (zero columns past nc).
inline void pack_b(index kc, index nc, const float* b, index rs, index cs, float* pb) {
  for (index j0 = 0; j0 < nc; j0 += kNR, pb += kNR * kc) {
    const index nr = std::min<index>(kNR, nc - j0);
    const float* bj = b + j0 * cs;
    if (cs == 1) {  // rows contiguous along j
      const __mmask16 m0 = mask_first(nr), m1 = mask_first(std::max<index>(0, nr - 16));
      for (index p = 0; p < kc; ++p) {
        _mm512_store_ps(pb + p * kNR, _mm512_maskz_loadu_ps(m0, bj + p * rs));
        _mm512_store_ps(pb + p * kNR + 16, _mm512_maskz_loadu_ps(m1, bj + p * rs + 16));
      }
    } else if (rs == 1) {  // columns contiguous along p (Bᵀ stored row-major): transpose
      for (int h = 0; h < kNR; h += 16) {
        const index cols = std::max<index>(0, std::min<index>(16, nr - h));
        for (index p0 = 0; p0 < kc; p0 += 16) {
          const index kk = std::min<index>(16, kc - p0);
          const __mmask16 km = mask_first(kk);
          __m512 r[16];
          // The 16 source rows are 16 streams: fetch each one two blocks ahead.
          for (int j = 0; j < cols; ++j)
            _mm_prefetch(reinterpret_cast<const char*>(bj + (h + j) * cs + p0 + 32), _MM_HINT_T0);
          for (int j = 0; j < 16; ++j)
            r[j] =
                j < cols ? _mm512_maskz_loadu_ps(km, bj + (h + j) * cs + p0) : _mm512_setzero_ps();
          transpose16(r);
          for (index q = 0; q < kk; ++q) _mm512_store_ps(pb + (p0 + q) * kNR + h, r[q]);
        }
      }
    } else {
      for (index p = 0; p < kc; ++p)
        for (index j = 0; j < kNR; ++j) pb[p * kNR + j] = j < nr ? bj[p * rs + j * cs] : 0.0f;
    }
  }
}

/// What the store of a product adds to C, or derives from it, besides alpha·A·B + beta·C
/// (every member optional). Pointers address the element that goes with C(0, 0).
struct Epilogue {
  const float* bias = nullptr;      ///< n floats added to every row of C
  const float* residual = nullptr;  ///< m × n (row stride ldr) added to C: C = A·B + R
  index ldr = 0;
  float* gelu = nullptr;  ///< m × n (row stride ldg) receives GELU(C); C keeps the pre-activation
  index ldg = 0;
  /// m floats: the last step maps C(i, j) to exp(C(i, j) − shift[i]), or, with `factor`, to
  /// factor(i, j)·(C(i, j) − shift[i]) (the attention backward's P = exp(S − lse) and
  /// dS = P ⊙ (dP − D), taken on the tile while it is in L1).
  const float* shift = nullptr;
  const float* factor = nullptr;  ///< m × n (row stride ldf), see shift
  index ldf = 0;
  /// m floats: a_sums[i] += Σ_p op(A)(i, p) over the product's depth, taken while A is packed
  /// (a bias gradient Σ_rows dy with the weight gradient dyᵀ·x). Not a store: only the part of a
  /// split product that holds column 0 of C adds them.
  float* a_sums = nullptr;

  /// The epilogue of the sub-block of C that starts at (i, j).
  Epilogue at(index i, index j) const {
    return {bias ? bias + j : nullptr,
            residual ? residual + i * ldr + j : nullptr,
            ldr,
            gelu ? gelu + i * ldg + j : nullptr,
            ldg,
            shift ? shift + i : nullptr,
            factor ? factor + i * ldf + j : nullptr,
            ldf,
            a_sums && j == 0 ? a_sums + i : nullptr};
  }
  /// Of a product split over depth: bias and residual are added by the first pass (they then
  /// accumulate like beta·C), GELU and the row map are taken by the last one (of the final C),
  /// and each pass adds its part of a_sums.
  Epilogue pass(bool first, bool last) const {
    return {first ? bias : nullptr,
            first ? residual : nullptr,
            ldr,
            last ? gelu : nullptr,
            ldg,
            last ? shift : nullptr,
            last ? factor : nullptr,
            ldf,
            a_sums};
  }
};

/// G[0:mr, 0:nr] = GELU(C[0:mr, 0:nr]) for a tile just stored (so read from L1).
inline void gelu_tile(const float* c, index ldc, float* g, index ldg, index mr, index nr) {
  for (index i = 0; i < mr; ++i)
    for (index j = 0; j < nr; j += 16) {
      const __mmask16 k = mask_first(nr - j);
      _mm512_mask_storeu_ps(g + i * ldg + j, k, gelu_ps(_mm512_maskz_loadu_ps(k, c + i * ldc + j)));
    }
}

/// The row map of Epilogue::shift on a tile C[0:mr, 0:nr] just stored (so read from L1).
inline void row_map_tile(float* c, index ldc, index mr, index nr, const Epilogue& ep) {
  for (index i = 0; i < mr; ++i) {
    const __m512 sh = _mm512_set1_ps(ep.shift[i]);
    for (index j = 0; j < nr; j += 16) {
      const __mmask16 k = mask_first(nr - j);
      const __m512 v = _mm512_sub_ps(_mm512_maskz_loadu_ps(k, c + i * ldc + j), sh);
      _mm512_mask_storeu_ps(
          c + i * ldc + j, k,
          ep.factor ? _mm512_mul_ps(v, _mm512_maskz_loadu_ps(k, ep.factor + i * ep.ldf + j))
                    : exp_ps(v));
    }
  }
}

/// C[0:mr, 0:nr] = alpha·(Ã·B̃) + beta·C (+ the epilogue's bias row and residual; its GELU
/// output from the result) for a kMR × kc panel Ã and a packed kc × kNR panel B̃; beta = 0 never
/// reads C (NaN is ignored).
/// Where the micro-kernel reads its kMR × kc panel Ã.
enum class PanelA {
  packed,     ///< packed by pack_a: (i, p) at pa[p·kMR + i]
  row_major,  ///< in place, all kMR rows present: (i, p) at pa[i·lda + p]
  col_major,  ///< in place, all kMR rows present: (i, p) at pa[p·lda + i]
};

/// Ã is read as `kPanel` says; B̃ is a packed panel (row stride kNR) or, with kBInPlace, the
/// kNR columns of a row-major op(B) read in place at row stride ldb.
template <PanelA kPanel, bool kBInPlace = false>
inline void micro_kernel(index kc, const float* __restrict pa, index lda,
                         const float* __restrict pb, index ldb, float* c, index ldc, float alpha,
                         float beta, index mr, index nr, const Epilogue& ep) {
  // Every loop over the kMR rows is unrolled, so the 2·kMR accumulators stay in registers
  // (a runtime-indexed loop would make GCC keep a stack copy, zeroed and spilled per call).
  __m512 c0[kMR], c1[kMR];
  // The C tile is written (and for beta != 0 read) after the kc-deep loop: fetch it now.
#pragma GCC unroll 12
  for (int i = 0; i < kMR; ++i) {
    c0[i] = c1[i] = _mm512_setzero_ps();
    if (i < mr) {
      _mm_prefetch(reinterpret_cast<const char*>(c + i * ldc), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(c + i * ldc + 16), _MM_HINT_T0);
    }
  }
  for (index p = 0; p < kc; ++p) {
    const __m512 b0 = _mm512_loadu_ps(pb), b1 = _mm512_loadu_ps(pb + 16);
    if constexpr (kBInPlace) {  // a new row of B per p: its two cache lines, 16 rows ahead
      _mm_prefetch(reinterpret_cast<const char*>(pb + 16 * ldb), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(pb + 16 * ldb + 16), _MM_HINT_T0);
    }
    if constexpr (kPanel == PanelA::packed)
      _mm_prefetch(reinterpret_cast<const char*>(pa + 8 * kMR), _MM_HINT_T0);
    if constexpr (kPanel == PanelA::col_major) {  // a new row of the source per p
      _mm_prefetch(reinterpret_cast<const char*>(pa + 8 * lda), _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(pa + 8 * lda + kMR - 1), _MM_HINT_T0);
    }
#pragma GCC unroll 12
    for (int i = 0; i < kMR; ++i) {
      const __m512 a = _mm512_set1_ps(kPanel == PanelA::row_major ? pa[i * lda] : pa[i]);
      c0[i] = _mm512_fmadd_ps(a, b0, c0[i]);
      c1[i] = _mm512_fmadd_ps(a, b1, c1[i]);
    }
    pa += kPanel == PanelA::packed ? kMR : kPanel == PanelA::row_major ? 1 : lda;
    pb += kBInPlace ? ldb : kNR;
  }
  const __m512 va = _mm512_set1_ps(alpha), vb = _mm512_set1_ps(beta);
  const __mmask16 m0 = mask_first(nr), m1 = mask_first(std::max<index>(0, nr - 16));
  __m512 bias0 = _mm512_setzero_ps(), bias1 = _mm512_setzero_ps();
  if (ep.bias) {
    bias0 = _mm512_maskz_loadu_ps(m0, ep.bias);
    bias1 = _mm512_maskz_loadu_ps(m1, ep.bias + 16);
  }
  const float* res = ep.residual;
  if (mr == kMR && nr == kNR) {
#pragma GCC unroll 12
    for (int i = 0; i < kMR; ++i) {
      float* ci = c + i * ldc;
      __m512 r0 = _mm512_fmadd_ps(va, c0[i], bias0), r1 = _mm512_fmadd_ps(va, c1[i], bias1);
      if (beta == 1.0f) {
        r0 = _mm512_add_ps(r0, _mm512_loadu_ps(ci));
        r1 = _mm512_add_ps(r1, _mm512_loadu_ps(ci + 16));
      } else if (beta != 0.0f) {
        r0 = _mm512_fmadd_ps(vb, _mm512_loadu_ps(ci), r0);
        r1 = _mm512_fmadd_ps(vb, _mm512_loadu_ps(ci + 16), r1);
      }
      if (res) {
        r0 = _mm512_add_ps(r0, _mm512_loadu_ps(res + i * ep.ldr));
        r1 = _mm512_add_ps(r1, _mm512_loadu_ps(res + i * ep.ldr + 16));
      }
      _mm512_storeu_ps(ci, r0);
      _mm512_storeu_ps(ci + 16, r1);
    }
    if (ep.gelu) gelu_tile(c, ldc, ep.gelu, ep.ldg, mr, nr);
    if (ep.shift) row_map_tile(c, ldc, mr, nr, ep);
    return;
  }
#pragma GCC unroll 12
  for (int i = 0; i < kMR; ++i) {
    if (i < mr) {
      float* ci = c + i * ldc;
      __m512 r0 = _mm512_fmadd_ps(va, c0[i], bias0), r1 = _mm512_fmadd_ps(va, c1[i], bias1);
      if (beta != 0.0f) {
        r0 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m0, ci), r0);
        r1 = _mm512_fmadd_ps(vb, _mm512_maskz_loadu_ps(m1, ci + 16), r1);
      }
      if (res) {
        r0 = _mm512_add_ps(r0, _mm512_maskz_loadu_ps(m0, res + i * ep.ldr));
        r1 = _mm512_add_ps(r1, _mm512_maskz_loadu_ps(m1, res + i * ep.ldr + 16));
      }
      _mm512_mask_storeu_ps(ci, m0, r0);
      _mm512_mask_storeu_ps(ci + 16, m1, r1);
    }
  }
  if (ep.gelu) gelu_tile(c, ldc, ep.gelu, ep.ldg, mr, nr);
  if (ep.shift) row_map_tile(c, ldc, mr, nr, ep);
}

/// macro_block for a packed (kBInPlace = false) or in-place B̃.
template <bool kBInPlace>
inline void macro_block_impl(index m, index n, index kc, float alpha, const float* a, index ars,
                             index acs, const float* pb, index ldb, float beta, float* c, index ldc,
                             const Epilogue& ep) {
  // Panel q of B̃: packed at pb + q·kc·kNR, in place at pb + q·kNR.
  const auto panel = [&](index jr) { return kBInPlace ? pb + jr : pb + (jr / kNR) * kc * kNR; };
  float* pa = thread_buffer(0).ensure(std::size_t(kMC) * kKC);
  if ((acs == 1 || ars == 1) && n <= 2 * kNR) {
    if (ep.a_sums) add_row_sums(m, kc, a, ars, acs, ep.a_sums);
    for (index ir = 0; ir < m; ir += kMR) {
      const index mr = std::min<index>(kMR, m - ir);
      if (mr < kMR) pack_a(mr, kc, a + ir * ars, ars, acs, pa);
      for (index jr = 0; jr < n; jr += kNR) {
        const float* pbj = panel(jr);
        const index nr = std::min<index>(kNR, n - jr);
        float* cij = c + ir * ldc + jr;
        const Epilogue eij = ep.at(ir, jr);
        if (mr < kMR)
          micro_kernel<PanelA::packed, kBInPlace>(kc, pa, 0, pbj, ldb, cij, ldc, alpha, beta, mr,
                                                  nr, eij);
        else if (acs == 1)
          micro_kernel<PanelA::row_major, kBInPlace>(kc, a + ir * ars, ars, pbj, ldb, cij, ldc,
                                                     alpha, beta, mr, nr, eij);
        else
          micro_kernel<PanelA::col_major, kBInPlace>(kc, a + ir, acs, pbj, ldb, cij, ldc, alpha,
                                                     beta, mr, nr, eij);
      }
    }
    return;
  }
  for (index ic = 0; ic < m; ic += kMC) {
    const index mc = std::min<index>(kMC, m - ic);
    pack_a(mc, kc, a + ic * ars, ars, acs, pa, ep.a_sums ? ep.a_sums + ic : nullptr);
    for (index jr = 0; jr < n; jr += kNR) {
      const float* pbj = panel(jr);
      const index nr = std::min<index>(kNR, n - jr);
      for (index ir = 0; ir < mc; ir += kMR)
        micro_kernel<PanelA::packed, kBInPlace>(
            kc, pa + (ir / kMR) * kc * kMR, 0, pbj, ldb, c + (ic + ir) * ldc + jr, ldc, alpha, beta,
            std::min<index>(kMR, mc - ir), nr, ep.at(ic + ir, jr));
    }
  }
}

/// C = alpha·op(A)·B̃ + beta·C (+ epilogue) for one kc × n block B̃: packed by pack_b (ldb = 0),
/// or a row-major op(B) read in place at row stride ldb (n a multiple of kNR). The rows of op(A)
/// are given by (a, rs, cs), k-offset already applied. A is packed into thread_buffer(0),
/// except that an A with a unit stride feeding few B panels (n ≤ 2·kNR) is read in place: P·V
/// (row-major A) and Pᵀ·dO, dSᵀ·Q (column-major A) with D = 64 in the attention, where the
/// packing would cost as much as a third of the products.
inline void macro_block(index m, index n, index kc, float alpha, const float* a, index ars,
                        index acs, const float* pb, index ldb, float beta, float* c, index ldc,
                        const Epilogue& ep) {
  if (ldb == 0)
    return macro_block_impl<false>(m, n, kc, alpha, a, ars, acs, pb, 0, beta, c, ldc, ep);
  macro_block_impl<true>(m, n, kc, alpha, a, ars, acs, pb, ldb, beta, c, ldc, ep);
}

/// C = beta·C (+ epilogue) (beta = 0 writes zeros, ignoring NaN) for an m × n row-major C.
inline void scale_c(index m, index n, float beta, float* c, index ldc, const Epilogue& ep) {
  for (index i = 0; i < m; ++i) {
    for (index j = 0; j < n; ++j)
      c[i * ldc + j] = (beta == 0.0f ? 0.0f : beta * c[i * ldc + j]) +
                       (ep.bias ? ep.bias[j] : 0.0f) +
                       (ep.residual ? ep.residual[i * ep.ldr + j] : 0.0f);
  }
  for (index i = 0; i < m && ep.gelu; i += kMR)
    for (index j = 0; j < n; j += kNR)
      gelu_tile(c + i * ldc + j, ldc, ep.gelu + i * ep.ldg + j, ep.ldg, std::min<index>(kMR, m - i),
                std::min<index>(kNR, n - j));
  for (index i = 0; i < m && ep.shift; i += kMR)
    for (index j = 0; j < n; j += kNR)
      row_map_tile(c + i * ldc + j, ldc, std::min<index>(kMR, m - i), std::min<index>(kNR, n - j),
                   ep.at(i, j));
}

/// Single-threaded C = alpha·op(A)·op(B) + beta·C (+ the epilogue: bias row, residual, GELU
/// output). op(A) is m × k with (i, p) at a[i·ars + p·acs]; op(B) is k × n with (p, j) at
/// b[p·brs + j·bcs]; C is m × n row-major with row stride ldc and must not alias A, B or the
/// epilogue's buffers.
inline void sgemm(index m, index n, index k, float alpha, const float* a, index ars, index acs,
                  const float* b, index brs, index bcs, float beta, float* c, index ldc,
                  const Epilogue& ep) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0 || alpha == 0.0f) {
    if (k > 0 && ep.a_sums) add_row_sums(m, k, a, ars, acs, ep.a_sums);
    return scale_c(m, n, beta, c, ldc, ep);
  }
  // A row-major op(B) of whole panels is read in place (the backward's dy·W and dyᵀ·x: no
  // packing, which two threads splitting C by rows would each do for all of B), unless its row
  // stride is a multiple of 4 KiB (the rows of a panel would then share cache sets).
  if (bcs == 1 && n % kNR == 0 && brs % 1024 != 0) {
    for (index pc = 0; pc < k; pc += kKC)
      macro_block(m, n, std::min<index>(kKC, k - pc), alpha, a + pc * acs, ars, acs, b + pc * brs,
                  brs, pc == 0 ? beta : 1.0f, c, ldc, ep.pass(pc == 0, pc + kKC >= k));
    return;
  }
  const index n_pad = (n + kNR - 1) / kNR * kNR;
  float* pb = thread_buffer(1).ensure(std::size_t(std::min<index>(k, kKC)) * n_pad);
  for (index pc = 0; pc < k; pc += kKC) {
    const index kc = std::min<index>(kKC, k - pc);
    pack_b(kc, n, b + pc * brs, brs, bcs, pb);
    macro_block(m, n, kc, alpha, a + pc * acs, ars, acs, pb, 0, pc == 0 ? beta : 1.0f, c, ldc,
                ep.pass(pc == 0, pc + kc >= k));
  }
}
/// sgemm with only a bias row (n floats; none when null).
inline void sgemm(index m, index n, index k, float alpha, const float* a, index ars, index acs,
                  const float* b, index brs, index bcs, float beta, float* c, index ldc,
                  const float* bias = nullptr) {
  sgemm(m, n, k, alpha, a, ars, acs, b, brs, bcs, beta, c, ldc, Epilogue{bias});
}

/// Packs the columns [j0, j1) of op(B) (k × n; j0 a multiple of kNR, (p, j) at b[p·rs + j·cs])
/// into the whole-matrix layout: depth block pc at pb + pc·n_pad, its panel q at + q·kc·kNR.
/// Threads may pack disjoint column ranges of one buffer.
inline void pack_b_columns(index k, index n_pad, index j0, index j1, const float* b, index rs,
                           index cs, float* pb) {
  for (index pc = 0; pc < k; pc += kKC) {
    const index kc = std::min<index>(kKC, k - pc);
    pack_b(kc, j1 - j0, b + pc * rs + j0 * cs, rs, cs, pb + pc * n_pad + (j0 / kNR) * kc * kNR);
  }
}

/// Single-threaded C = alpha·op(A)·B + beta·C (+ epilogue) with op(B) (k × n) already packed by
/// pack_b_columns into pb (row stride of the layout: n_pad).
inline void sgemm_prepacked(index m, index n, index k, float alpha, const float* a, index ars,
                            index acs, const float* pb, index n_pad, float beta, float* c,
                            index ldc, const Epilogue& ep = {}) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0 || alpha == 0.0f) {
    if (k > 0 && ep.a_sums) add_row_sums(m, k, a, ars, acs, ep.a_sums);
    return scale_c(m, n, beta, c, ldc, ep);
  }
  for (index pc = 0; pc < k; pc += kKC)
    macro_block(m, n, std::min<index>(kKC, k - pc), alpha, a + pc * acs, ars, acs, pb + pc * n_pad,
                0, pc == 0 ? beta : 1.0f, c, ldc, ep.pass(pc == 0, pc + kKC >= k));
}

/// op(B) (k × n) packed once for many products with it (e.g. the keys of one attention head
/// against every query block). Reuse one object to avoid allocation.
struct PackedB {
  AlignedBuffer buffer;
  index k = 0, n = 0, n_pad = 0;
  /// Packs op(B), (p, j) at b[p·rs + j·cs].
  void pack(index k_, index n_, const float* b, index rs, index cs) {
    k = k_, n = n_, n_pad = (n + kNR - 1) / kNR * kNR;
    float* pb = buffer.ensure(std::size_t(std::max<index>(k, 1)) * n_pad);
    pack_b_columns(k, n_pad, 0, n, b, rs, cs, pb);
  }
};

/// Single-threaded C = alpha·op(A)·B + beta·C (+ epilogue) with B packed by PackedB::pack
/// (m × B.n result).
inline void sgemm_packed(index m, float alpha, const float* a, index ars, index acs,
                         const PackedB& b, float beta, float* c, index ldc,
                         const Epilogue& ep = {}) {
  sgemm_prepacked(m, b.n, b.k, alpha, a, ars, acs, b.buffer.data(), b.n_pad, beta, c, ldc, ep);
}

}  // namespace gmap::detail::avx512

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // __AVX512F__
