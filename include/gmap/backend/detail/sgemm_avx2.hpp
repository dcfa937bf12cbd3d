/// @file
/// A packed single-precision GEMM with an AVX2 + FMA micro-kernel (the BLIS/GotoBLAS scheme) for
/// targets without AVX-512: C = alpha·op(A)·op(B) + beta·C for row-major C, any strides for A
/// and B, with the same interface and Epilogue (bias row, residual, GELU output, row sums of A)
/// as detail::avx512, so that backend::Cpu drives either through one code path.
///
/// Loops, outer to inner: k in blocks of kKC (B's kKC × n block packed into kNR-wide panels),
/// m in blocks of kMC (A's kMC × kKC block packed into kMR-tall panels, 144 KiB: L2-resident),
/// the B panels (kKC × kNR = 16 KiB, L1-resident and reused by every A panel of the block), the
/// A panels, then the kMR × kNR = 6 × 16 micro-kernel, whose 12 ymm accumulators stay in
/// registers over the whole kKC depth (12 accumulators + 2 B vectors + 1 broadcast fit the 16
/// ymm registers). Panels are zero-padded, so the kernel always runs full tiles; edge tiles are
/// stored through a small buffer. An A with a unit stride that feeds few B panels (n ≤ 4·kNR:
/// the attention's P·V with D = 64) is read in place instead of packed.
///
/// Workspaces are thread-local and grow-only: no allocation in steady state.
///
/// Only compiled when __AVX2__ and __FMA__ are defined and __AVX512F__ is not
/// (GMAP_HAS_SGEMM_AVX2 then is 1); an AVX-512 target uses detail::avx512 instead.
#pragma once

#if defined(__AVX2__) && defined(__FMA__) && !defined(__AVX512F__)
#define GMAP_HAS_SGEMM_AVX2 1

#include <immintrin.h>

#include <algorithm>
#include <cstddef>
#include <cstdlib>
#include <new>
#include <utility>

namespace gmap::detail::avx2 {

using index = std::ptrdiff_t;

inline constexpr int kMR = 6;    ///< micro-tile rows (broadcast from packed A)
inline constexpr int kNR = 16;   ///< micro-tile columns (two ymm of packed B)
inline constexpr int kKC = 256;  ///< depth of a packed block: a B panel is 16 KiB (half of L1)
inline constexpr int kMC = 144;  ///< rows of a packed A block (multiple of kMR): 144 KiB of L2
/// Largest op(B) (floats, padded) packed whole so that C stays in L2 over the depth passes (4 MiB:
/// the 1536- and 2304-deep Linear layers of GMAP-B; a weight gradient's 8192-deep x is not).
inline constexpr double kWholeB = 1 << 20;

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

/// Per-thread workspaces: 0 packed A, 1 packed B.
inline AlignedBuffer& thread_buffer(int which) {
  thread_local AlignedBuffer buffers[2];
  return buffers[which];
}

/// erf(x) for 8 floats: the odd/even 13/8-degree rational interpolant on [-4, 4] (outside it erf
/// is ±1 in float) that Eigen's vectorized float erf evaluates, in the same operation order, so
/// that the fused GELU and nn::GELU's Eigen path agree to the last bit or two (as
/// detail::avx512::erf_ps).
inline __m256 erf_ps(__m256 x) {
  x = _mm256_max_ps(_mm256_min_ps(x, _mm256_set1_ps(4.0f)), _mm256_set1_ps(-4.0f));
  const __m256 x2 = _mm256_mul_ps(x, x);
  __m256 p = _mm256_fmadd_ps(x2, _mm256_set1_ps(-2.72614225801306e-10f),
                             _mm256_set1_ps(2.77068142495902e-08f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-2.10102402082508e-06f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-5.69250639462346e-05f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-7.34990630326855e-04f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-2.95459980854025e-03f));
  p = _mm256_fmadd_ps(x2, p, _mm256_set1_ps(-1.60960333262415e-02f));
  p = _mm256_mul_ps(x, p);
  __m256 q = _mm256_fmadd_ps(x2, _mm256_set1_ps(-1.45660718464996e-05f),
                             _mm256_set1_ps(-2.13374055278905e-04f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-1.68282697438203e-03f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-7.37332916720468e-03f));
  q = _mm256_fmadd_ps(x2, q, _mm256_set1_ps(-1.42647390514189e-02f));
  return _mm256_div_ps(p, q);
}

/// GELU, exact erf form: ½·x·(1 + erf(x/√2)) for 8 floats.
inline __m256 gelu_ps(__m256 x) {
  const __m256 e = erf_ps(_mm256_mul_ps(x, _mm256_set1_ps(0.70710678118654752440f)));
  return _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5f), x),
                       _mm256_add_ps(_mm256_set1_ps(1.0f), e));
}

/// What the store of a product adds to C, or derives from it, besides alpha·A·B + beta·C
/// (every member optional; the subset of detail::avx512::Epilogue that backend::Cpu uses, with
/// the same order of the leading members). Pointers address the element that goes with C(0, 0).
struct Epilogue {
  const float* bias = nullptr;      ///< n floats added to every row of C
  const float* residual = nullptr;  ///< m × n (row stride ldr) added to C: C = A·B + R
  index ldr = 0;
  float* gelu = nullptr;  ///< m × n (row stride ldg) receives GELU(C); C keeps the pre-activation
  index ldg = 0;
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
            a_sums && j == 0 ? a_sums + i : nullptr};
  }
  /// Of a product split over depth: bias and residual are added by the first pass (they then
  /// accumulate like beta·C), GELU is taken by the last one (of the final C), and each pass adds
  /// its part of a_sums.
  Epilogue pass(bool first, bool last) const {
    return {first ? bias : nullptr,
            first ? residual : nullptr,
            ldr,
            last ? gelu : nullptr,
            ldg,
            a_sums};
  }
};

/// sums[i] += Σ_p op(A)(i, p) over op(A)[0:m, 0:k] ((i, p) at a[i·rs + p·cs]).
inline void add_row_sums(index m, index k, const float* a, index rs, index cs, float* sums) {
  if (rs == 1) {  // rows of the source run along i: vectorizable over i
    for (index p = 0; p < k; ++p) {
      const float* ap = a + p * cs;
      for (index i = 0; i < m; ++i) sums[i] += ap[i];
    }
    return;
  }
  for (index i = 0; i < m; ++i) {
    float acc = 0.0f;
    for (index p = 0; p < k; ++p) acc += a[i * rs + p * cs];
    sums[i] += acc;
  }
}

/// Transposes the 8 × 8 block r[0..7] (8 floats each) in registers.
inline void transpose8(__m256 r[8]) {
  const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
  const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
  const __m256 t4 = _mm256_unpacklo_ps(r[4], r[5]), t5 = _mm256_unpackhi_ps(r[4], r[5]);
  const __m256 t6 = _mm256_unpacklo_ps(r[6], r[7]), t7 = _mm256_unpackhi_ps(r[6], r[7]);
  const __m256 u0 = _mm256_shuffle_ps(t0, t2, 0x44), u1 = _mm256_shuffle_ps(t0, t2, 0xEE);
  const __m256 u2 = _mm256_shuffle_ps(t1, t3, 0x44), u3 = _mm256_shuffle_ps(t1, t3, 0xEE);
  const __m256 u4 = _mm256_shuffle_ps(t4, t6, 0x44), u5 = _mm256_shuffle_ps(t4, t6, 0xEE);
  const __m256 u6 = _mm256_shuffle_ps(t5, t7, 0x44), u7 = _mm256_shuffle_ps(t5, t7, 0xEE);
  r[0] = _mm256_permute2f128_ps(u0, u4, 0x20);
  r[1] = _mm256_permute2f128_ps(u1, u5, 0x20);
  r[2] = _mm256_permute2f128_ps(u2, u6, 0x20);
  r[3] = _mm256_permute2f128_ps(u3, u7, 0x20);
  r[4] = _mm256_permute2f128_ps(u0, u4, 0x31);
  r[5] = _mm256_permute2f128_ps(u1, u5, 0x31);
  r[6] = _mm256_permute2f128_ps(u2, u6, 0x31);
  r[7] = _mm256_permute2f128_ps(u3, u7, 0x31);
}

/// Packs op(A)[0:mc, 0:kc] (element (i, p) at a[i·rs + p·cs]) into kMR-row panels: panel q
/// holds rows q·kMR.. as kc consecutive groups of kMR floats (zero rows past mc). With `sums`
/// (mc floats) it also adds each row's sum over p to sums[i] (Epilogue::a_sums).
inline void pack_a(index mc, index kc, const float* a, index rs, index cs, float* pa,
                   float* sums = nullptr) {
  if (sums) add_row_sums(mc, kc, a, rs, cs, sums);
  for (index i0 = 0; i0 < mc; i0 += kMR, pa += kMR * kc) {
    const index mr = std::min<index>(kMR, mc - i0);
    const float* ai = a + i0 * rs;
    if (mr < kMR)
      for (index p = 0; p < kc; ++p)
        for (index i = mr; i < kMR; ++i) pa[p * kMR + i] = 0.0f;
    if (cs == 1 && mr == kMR) {  // rows contiguous along p: 8 × 8 transposes, 6 rows used
      index p = 0;
      for (; p + 8 <= kc; p += 8) {
        __m256 r[8];
        for (int i = 0; i < kMR; ++i) r[i] = _mm256_loadu_ps(ai + i * rs + p);
        r[6] = r[7] = _mm256_setzero_ps();
        transpose8(r);
        // Column q of the block is r[q][0..5]: kMR floats at pa[(p + q)·kMR]. The 8-wide store
        // writes 2 floats past them, which the next store (or the next p block) overwrites; the
        // buffer has kMR·8 floats of slack for the last one.
        for (int q = 0; q < 8; ++q) _mm256_storeu_ps(pa + (p + q) * kMR, r[q]);
      }
      for (; p < kc; ++p)
        for (index i = 0; i < kMR; ++i) pa[p * kMR + i] = ai[i * rs + p];
      continue;
    }
    if (cs == 1) {  // rows contiguous along p: read each row once, write with stride kMR
      for (index i = 0; i < mr; ++i) {
        const float* row = ai + i * rs;
        for (index p = 0; p < kc; ++p) pa[p * kMR + i] = row[p];
      }
    } else {  // columns contiguous along i (rs == 1), or general strides
      for (index p = 0; p < kc; ++p)
        for (index i = 0; i < mr; ++i) pa[p * kMR + i] = ai[i * rs + p * cs];
    }
  }
}

/// Packs op(B)[0:kc, 0:nc] (element (p, j) at b[p·rs + j·cs]) into kNR-column panels: panel q
/// holds columns q·kNR.. as kc consecutive rows of kNR floats (zero columns past nc).
inline void pack_b(index kc, index nc, const float* b, index rs, index cs, float* pb) {
  for (index j0 = 0; j0 < nc; j0 += kNR, pb += kNR * kc) {
    const index nr = std::min<index>(kNR, nc - j0);
    const float* bj = b + j0 * cs;
    if (cs == 1 && nr == kNR) {  // rows contiguous along j: two vector copies per row
      for (index p = 0; p < kc; ++p) {
        _mm256_store_ps(pb + p * kNR, _mm256_loadu_ps(bj + p * rs));
        _mm256_store_ps(pb + p * kNR + 8, _mm256_loadu_ps(bj + p * rs + 8));
      }
      continue;
    }
    if (nr < kNR)
      for (index p = 0; p < kc; ++p)
        for (index j = nr; j < kNR; ++j) pb[p * kNR + j] = 0.0f;
    if (rs == 1 && nr == kNR) {  // x·Wᵀ with W row-major: 8 × 8 register transposes
      index p = 0;
      for (; p + 8 <= kc; p += 8)
        for (int h = 0; h < 2; ++h) {
          __m256 r[8];
          for (int q = 0; q < 8; ++q) r[q] = _mm256_loadu_ps(bj + (h * 8 + q) * cs + p);
          transpose8(r);
          for (int q = 0; q < 8; ++q) _mm256_store_ps(pb + (p + q) * kNR + h * 8, r[q]);
        }
      for (; p < kc; ++p)
        for (index j = 0; j < kNR; ++j) pb[p * kNR + j] = bj[j * cs + p];
      continue;
    }
    if (rs == 1) {  // columns contiguous along p (Bᵀ stored row-major, x·Wᵀ): read each once
      for (index j = 0; j < nr; ++j) {
        const float* col = bj + j * cs;
        for (index p = 0; p < kc; ++p) pb[p * kNR + j] = col[p];
      }
    } else {
      for (index p = 0; p < kc; ++p)
        for (index j = 0; j < nr; ++j) pb[p * kNR + j] = bj[p * rs + j * cs];
    }
  }
}

/// G[0:mr, 0:nr] = GELU(C[0:mr, 0:nr]) for a tile just stored (so read from L1).
inline void gelu_tile(const float* c, index ldc, float* g, index ldg, index mr, index nr) {
  for (index i = 0; i < mr; ++i) {
    index j = 0;
    for (; j + 8 <= nr; j += 8)
      _mm256_storeu_ps(g + i * ldg + j, gelu_ps(_mm256_loadu_ps(c + i * ldc + j)));
    if (j < nr) {  // ragged end through a zero-padded buffer, so that it uses the same formula
      alignas(32) float t[8] = {};
      for (index q = j; q < nr; ++q) t[q - j] = c[i * ldc + q];
      _mm256_store_ps(t, gelu_ps(_mm256_load_ps(t)));
      for (index q = j; q < nr; ++q) g[i * ldg + q] = t[q - j];
    }
  }
}

/// Where the micro-kernel reads its kMR × kc panel Ã.
enum class PanelA {
  packed,     ///< packed by pack_a: (i, p) at pa[p·kMR + i]
  row_major,  ///< in place, all kMR rows present: (i, p) at pa[i·lda + p]
  col_major,  ///< in place, all kMR rows present: (i, p) at pa[p·lda + i]
};

/// C[0:mr, 0:nr] = alpha·(Ã·B̃) + beta·C (+ the epilogue's bias row and residual; its GELU
/// output from the result) for a kMR × kc panel Ã read as `kPanel` says and a packed kc × kNR
/// panel B̃; beta = 0 never reads C (NaN is ignored).
template <PanelA kPanel>
inline void micro_kernel(index kc, const float* __restrict pa, index lda,
                         const float* __restrict pb, float* c, index ldc, float alpha, float beta,
                         index mr, index nr, const Epilogue& ep) {
  // Every loop over the kMR rows is unrolled, so the 2·kMR accumulators stay in registers.
  __m256 c0[kMR], c1[kMR];
#pragma GCC unroll 6
  for (int i = 0; i < kMR; ++i) {
    c0[i] = c1[i] = _mm256_setzero_ps();
    if (i < mr) _mm_prefetch(reinterpret_cast<const char*>(c + i * ldc), _MM_HINT_T0);
  }
  for (index p = 0; p < kc; ++p) {
    const __m256 b0 = _mm256_load_ps(pb), b1 = _mm256_load_ps(pb + 8);
    if constexpr (kPanel == PanelA::packed)
      _mm_prefetch(reinterpret_cast<const char*>(pa + 16 * kMR), _MM_HINT_T0);
#pragma GCC unroll 6
    for (int i = 0; i < kMR; ++i) {
      const __m256 a = _mm256_broadcast_ss(kPanel == PanelA::row_major ? pa + i * lda : pa + i);
      c0[i] = _mm256_fmadd_ps(a, b0, c0[i]);
      c1[i] = _mm256_fmadd_ps(a, b1, c1[i]);
    }
    pa += kPanel == PanelA::packed ? kMR : kPanel == PanelA::row_major ? 1 : lda;
    pb += kNR;
  }
  const __m256 va = _mm256_set1_ps(alpha), vb = _mm256_set1_ps(beta);
  if (mr == kMR && nr == kNR) {
    __m256 bias0 = _mm256_setzero_ps(), bias1 = _mm256_setzero_ps();
    if (ep.bias) {
      bias0 = _mm256_loadu_ps(ep.bias);
      bias1 = _mm256_loadu_ps(ep.bias + 8);
    }
    const float* res = ep.residual;
#pragma GCC unroll 6
    for (int i = 0; i < kMR; ++i) {
      float* ci = c + i * ldc;
      __m256 r0 = _mm256_fmadd_ps(va, c0[i], bias0), r1 = _mm256_fmadd_ps(va, c1[i], bias1);
      if (beta == 1.0f) {
        r0 = _mm256_add_ps(r0, _mm256_loadu_ps(ci));
        r1 = _mm256_add_ps(r1, _mm256_loadu_ps(ci + 8));
      } else if (beta != 0.0f) {
        r0 = _mm256_fmadd_ps(vb, _mm256_loadu_ps(ci), r0);
        r1 = _mm256_fmadd_ps(vb, _mm256_loadu_ps(ci + 8), r1);
      }
      if (res) {
        r0 = _mm256_add_ps(r0, _mm256_loadu_ps(res + i * ep.ldr));
        r1 = _mm256_add_ps(r1, _mm256_loadu_ps(res + i * ep.ldr + 8));
      }
      _mm256_storeu_ps(ci, r0);
      _mm256_storeu_ps(ci + 8, r1);
    }
  } else {  // edge tile: through a buffer, only C[0:mr, 0:nr] read and written
    alignas(32) float t[kMR][kNR];
#pragma GCC unroll 6
    for (int i = 0; i < kMR; ++i) {
      _mm256_store_ps(t[i], _mm256_mul_ps(va, c0[i]));
      _mm256_store_ps(t[i] + 8, _mm256_mul_ps(va, c1[i]));
    }
    for (index i = 0; i < mr; ++i)
      for (index j = 0; j < nr; ++j) {
        float v = t[i][j] + (ep.bias ? ep.bias[j] : 0.0f);
        if (beta != 0.0f) v += beta * c[i * ldc + j];
        if (ep.residual) v += ep.residual[i * ep.ldr + j];
        c[i * ldc + j] = v;
      }
  }
  if (ep.gelu) gelu_tile(c, ldc, ep.gelu, ep.ldg, mr, nr);
}

/// C = alpha·op(A)·B̃ + beta·C (+ epilogue) for one kc × n block B̃ packed by pack_b. The rows
/// of op(A) are given by (a, rs, cs), k-offset already applied. A is packed into
/// thread_buffer(0) in kMC-row blocks, except that an A with a unit stride feeding few B
/// panels (n ≤ 4·kNR) is read in place: the attention's P·V with D = 64, where packing P would
/// cost a quarter of the product.
inline void macro_block(index m, index n, index kc, float alpha, const float* a, index ars,
                        index acs, const float* pb, float beta, float* c, index ldc,
                        const Epilogue& ep) {
  const auto panel = [&](index jr) { return pb + (jr / kNR) * kc * kNR; };
  float* pa = thread_buffer(0).ensure(std::size_t(kMC) * kKC + 8);  // + pack_a's slack
  if ((acs == 1 || ars == 1) && n <= 4 * kNR) {
    if (ep.a_sums) add_row_sums(m, kc, a, ars, acs, ep.a_sums);
    for (index ir = 0; ir < m; ir += kMR) {
      const index mr = std::min<index>(kMR, m - ir);
      if (mr < kMR) pack_a(mr, kc, a + ir * ars, ars, acs, pa);
      for (index jr = 0; jr < n; jr += kNR) {
        const index nr = std::min<index>(kNR, n - jr);
        float* cij = c + ir * ldc + jr;
        const Epilogue eij = ep.at(ir, jr);
        if (mr < kMR)
          micro_kernel<PanelA::packed>(kc, pa, 0, panel(jr), cij, ldc, alpha, beta, mr, nr, eij);
        else if (acs == 1)
          micro_kernel<PanelA::row_major>(kc, a + ir * ars, ars, panel(jr), cij, ldc, alpha, beta,
                                          mr, nr, eij);
        else
          micro_kernel<PanelA::col_major>(kc, a + ir, acs, panel(jr), cij, ldc, alpha, beta, mr, nr,
                                          eij);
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
        micro_kernel<PanelA::packed>(kc, pa + (ir / kMR) * kc * kMR, 0, pbj,
                                     c + (ic + ir) * ldc + jr, ldc, alpha, beta,
                                     std::min<index>(kMR, mc - ir), nr, ep.at(ic + ir, jr));
    }
  }
}

/// C = beta·C (+ epilogue) (beta = 0 writes zeros, ignoring NaN) for an m × n row-major C.
inline void scale_c(index m, index n, float beta, float* c, index ldc, const Epilogue& ep) {
  for (index i = 0; i < m; ++i)
    for (index j = 0; j < n; ++j)
      c[i * ldc + j] = (beta == 0.0f ? 0.0f : beta * c[i * ldc + j]) +
                       (ep.bias ? ep.bias[j] : 0.0f) +
                       (ep.residual ? ep.residual[i * ep.ldr + j] : 0.0f);
  if (ep.gelu) gelu_tile(c, ldc, ep.gelu, ep.ldg, m, n);
}

/// Single-threaded C = alpha·op(A)·op(B) + beta·C (+ the epilogue: bias row, residual, GELU
/// output, row sums of A). op(A) is m × k with (i, p) at a[i·ars + p·acs]; op(B) is k × n with
/// (p, j) at b[p·brs + j·bcs]; C is m × n row-major with row stride ldc and must not alias A, B
/// or the epilogue's buffers.
inline void sgemm(index m, index n, index k, float alpha, const float* a, index ars, index acs,
                  const float* b, index brs, index bcs, float beta, float* c, index ldc,
                  const Epilogue& ep) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0 || alpha == 0.0f) {
    if (k > 0 && ep.a_sums) add_row_sums(m, k, a, ars, acs, ep.a_sums);
    return scale_c(m, n, beta, c, ldc, ep);
  }
  const index n_pad = (n + kNR - 1) / kNR * kNR;
  if (k > kKC && double(k) * double(n_pad) <= double(kWholeB)) {
    // Several depth passes and a B that fits L3 packed: pack all of B once (depth block pc at
    // pb + pc·n_pad), then run every depth pass of one kMC-row block of C before the next, so
    // that the block (kMC × n) stays in L2 between passes instead of being re-read from memory.
    float* pb = thread_buffer(1).ensure(std::size_t(k) * n_pad);
    for (index pc = 0; pc < k; pc += kKC)
      pack_b(std::min<index>(kKC, k - pc), n, b + pc * brs, brs, bcs, pb + pc * n_pad);
    for (index ic = 0; ic < m; ic += kMC) {
      const index mc = std::min<index>(kMC, m - ic);
      const Epilogue eic = ep.at(ic, 0);
      for (index pc = 0; pc < k; pc += kKC) {
        const index kc = std::min<index>(kKC, k - pc);
        macro_block(mc, n, kc, alpha, a + ic * ars + pc * acs, ars, acs, pb + pc * n_pad,
                    pc == 0 ? beta : 1.0f, c + ic * ldc, ldc, eic.pass(pc == 0, pc + kc >= k));
      }
    }
    return;
  }
  float* pb = thread_buffer(1).ensure(std::size_t(std::min<index>(k, kKC)) * n_pad);
  for (index pc = 0; pc < k; pc += kKC) {
    const index kc = std::min<index>(kKC, k - pc);
    pack_b(kc, n, b + pc * brs, brs, bcs, pb);
    macro_block(m, n, kc, alpha, a + pc * acs, ars, acs, pb, pc == 0 ? beta : 1.0f, c, ldc,
                ep.pass(pc == 0, pc + kc >= k));
  }
}
/// sgemm with only a bias row (n floats; none when null).
inline void sgemm(index m, index n, index k, float alpha, const float* a, index ars, index acs,
                  const float* b, index brs, index bcs, float beta, float* c, index ldc,
                  const float* bias = nullptr) {
  sgemm(m, n, k, alpha, a, ars, acs, b, brs, bcs, beta, c, ldc, Epilogue{bias});
}

}  // namespace gmap::detail::avx2

#endif  // __AVX2__ && __FMA__ && !__AVX512F__
