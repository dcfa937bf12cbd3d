// The AVX-512 GEMM (backend/detail/sgemm_avx512.hpp), compiled with -march=native: checked
// against a naive double-accumulating oracle over many shapes (edges of every blocking size),
// all four transpose combinations, alpha/beta, and strided sub-blocks; then through
// backend::Cpu::gemm with Eigen blocks, column-major operands and the threaded split. The AVX2 +
// FMA GEMM (backend/detail/sgemm_avx2.hpp, the path of targets without AVX-512) gets the same
// checks on its own blocking edges, plus backend::Reference on odd shapes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <iterator>
#include <limits>
#include <random>
#include <string>
#include <tuple>

#include "gmap/backend/cpu.hpp"
#include "gmap/backend/reference.hpp"
#include "gmap/core/tolerance.hpp"

namespace {

using Mf = gmap::RowMatrix<float>;
using Idx = std::ptrdiff_t;  // not `index`: POSIX declares ::index

bool cpu_has_avx512() { return __builtin_cpu_supports("avx512f"); }

// Fills with uniform values in [-1, 1).
template <class M>
void fill(M& m, std::mt19937& rng) {
  std::uniform_real_distribution<float> u(-1, 1);
  for (Idx i = 0; i < m.rows(); ++i)
    for (Idx j = 0; j < m.cols(); ++j) m(i, j) = u(rng);
}

// Oracle: C = alpha·op(A)·op(B) + beta·C in double, with the per-element error bound of a float
// dot product of length k: |error| ≤ γ·(|alpha|·Σ_p |a_ip·b_pj| + |beta·c_ij|), γ = (k + 2)·eps.
struct Oracle {
  Eigen::MatrixXd value, bound;
};
template <class MA, class MB, class MC>
Oracle oracle(const MA& A, bool ta, const MB& B, bool tb, float alpha, float beta, const MC& C) {
  const Idx m = C.rows(), n = C.cols(), k = ta ? A.rows() : A.cols();
  Oracle o{Eigen::MatrixXd(m, n), Eigen::MatrixXd(m, n)};
  for (Idx i = 0; i < m; ++i)
    for (Idx j = 0; j < n; ++j) {
      double s = 0, a = 0;
      for (Idx p = 0; p < k; ++p) {
        const double x = double(ta ? A(p, i) : A(i, p)) * double(tb ? B(j, p) : B(p, j));
        s += x;
        a += std::abs(x);
      }
      const double c = beta == 0 ? 0.0 : double(beta) * double(C(i, j));
      o.value(i, j) = double(alpha) * s + c;
      o.bound(i, j) = double(k + 2) * gmap::tol<float>::eps() * (std::abs(alpha) * a + std::abs(c));
    }
  return o;
}
template <class MC>
::testing::AssertionResult close(const MC& C, const Oracle& o) {
  for (Idx i = 0; i < C.rows(); ++i)
    for (Idx j = 0; j < C.cols(); ++j) {
      const double e = std::abs(double(C(i, j)) - o.value(i, j));
      if (!(e <= o.bound(i, j) + 1e-30))
        return ::testing::AssertionFailure()
               << "C(" << i << ", " << j << ") = " << C(i, j) << ", expected " << o.value(i, j)
               << " (error " << e << " > bound " << o.bound(i, j) << ")";
    }
  return ::testing::AssertionSuccess();
}

}  // namespace

// Oracle of the fused store (both SIMD GEMMs): C = oracle + bias + R, G = GELU(C) by std::erf.
double gelu_d(double x) { return 0.5 * x * (1 + std::erf(x / std::sqrt(2.0))); }
void expect_epilogue(const Mf& C, const Mf& G, const Oracle& o, const Mf& bias, const Mf& R,
                     const std::string& what) {
  const double eps = gmap::tol<float>::eps();
  for (Idx i = 0; i < C.rows(); ++i)
    for (Idx j = 0; j < C.cols(); ++j) {
      const double c = o.value(i, j) + double(bias(0, j)) + double(R(i, j));
      const double bc = o.bound(i, j) + 2 * eps * (std::abs(c) + 1);
      ASSERT_LE(std::abs(double(C(i, j)) - c), bc) << what << " C(" << i << "," << j << ")";
      // GELU' ≤ 1.13; the float erf is good to a few ulp of 1 + erf.
      const double g = gelu_d(c), bg = 1.2 * bc + 8 * eps * (std::abs(c) + 1);
      ASSERT_LE(std::abs(double(G(i, j)) - g), bg) << what << " G(" << i << "," << j << ")";
    }
}

#if defined(GMAP_HAS_SGEMM_AVX512)
namespace sg = gmap::detail::avx512;

TEST(SgemmAvx512, Transpose16) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  alignas(64) float in[16][16], out[16][16];
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j) in[i][j] = float(i * 16 + j);
  __m512 r[16];
  for (int i = 0; i < 16; ++i) r[i] = _mm512_load_ps(in[i]);
  sg::transpose16(r);
  for (int i = 0; i < 16; ++i) _mm512_store_ps(out[i], r[i]);
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j) EXPECT_EQ(out[i][j], in[j][i]) << i << "," << j;
}

// Raw pointer API on strided sub-blocks of larger matrices: every shape on both sides of the
// micro-tile (12 × 32), the packing blocks (16, kMC = 144, kKC = 512) and tiny sizes.
TEST(SgemmAvx512, MatchesOracleOverShapesTransposesAndStrides) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(42);
  const int edges[] = {1,  2,  5,  11, 12, 13,  15,  16,  17,  31, 32,
                       33, 47, 63, 64, 65, 143, 145, 257, 511, 513};
  std::uniform_int_distribution<int> pick(0, int(std::size(edges)) - 1);
  const float alphas[] = {1.0f, -0.75f, 2.0f};
  const float betas[] = {0.0f, 1.0f, -0.5f};
  int cases = 0;
  for (int trial = 0; trial < 240; ++trial) {
    const Idx m = edges[pick(rng)], n = edges[pick(rng)], k = edges[pick(rng)];
    if (double(m) * n * k > 4e6) continue;  // keep the double oracle quick
    const bool ta = trial & 1, tb = trial & 2;
    const float alpha = alphas[trial % 3], beta = betas[(trial / 3) % 3];
    // Operands are sub-blocks at an offset inside larger matrices (outer strides ≠ widths).
    Mf Abig((ta ? k : m) + 3, (ta ? m : k) + 5), Bbig((tb ? n : k) + 2, (tb ? k : n) + 7);
    Mf Cbig(m + 4, n + 9);
    fill(Abig, rng);
    fill(Bbig, rng);
    fill(Cbig, rng);
    if (beta == 0.0f) Cbig.setConstant(std::numeric_limits<float>::quiet_NaN());
    const Mf Cbefore = Cbig;
    auto A = Abig.block(1, 2, ta ? k : m, ta ? m : k);
    auto B = Bbig.block(2, 3, tb ? n : k, tb ? k : n);
    auto C = Cbig.block(3, 4, m, n);
    const Oracle o = oracle(A, ta, B, tb, alpha, beta, C);
    const Idx lda = Abig.cols(), ldb = Bbig.cols();
    sg::sgemm(m, n, k, alpha, A.data(), ta ? 1 : lda, ta ? lda : 1, B.data(), tb ? 1 : ldb,
              tb ? ldb : 1, beta, C.data(), Cbig.cols());
    ASSERT_TRUE(close(C, o)) << "m=" << m << " n=" << n << " k=" << k << " ta=" << ta
                             << " tb=" << tb << " alpha=" << alpha << " beta=" << beta;
    // Nothing outside C was written (NaN compares unequal, so compare bit patterns).
    for (Idx i = 0; i < Cbig.rows(); ++i)
      for (Idx j = 0; j < Cbig.cols(); ++j)
        if (i < 3 || i >= 3 + m || j < 4 || j >= 4 + n) {
          ASSERT_EQ(std::memcmp(&Cbig(i, j), &Cbefore(i, j), sizeof(float)), 0)
              << "wrote outside C at " << i << "," << j;
        }
    ++cases;
  }
  EXPECT_GT(cases, 150);
}

// A general stride on both sides (neither unit): the scalar packing branch.
TEST(SgemmAvx512, GeneralStridesUseTheScalarPacking) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(5);
  const Idx m = 29, n = 37, k = 41;
  Mf Abig(2 * m, 3 * k), Bbig(2 * k, 2 * n), C(m, n);
  fill(Abig, rng);
  fill(Bbig, rng);
  fill(C, rng);
  // op(A)(i, p) = Abig(2i, 3p), op(B)(p, j) = Bbig(2p, 2j)
  Eigen::Map<const Mf, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>> A(
      Abig.data(), m, k, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(2 * Abig.cols(), 3));
  Eigen::Map<const Mf, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>> B(
      Bbig.data(), k, n, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(2 * Bbig.cols(), 2));
  const Oracle o = oracle(A, false, B, false, 1.5f, 0.25f, C);
  sg::sgemm(m, n, k, 1.5f, Abig.data(), 2 * Abig.cols(), 3, Bbig.data(), 2 * Bbig.cols(), 2, 0.25f,
            C.data(), n);
  EXPECT_TRUE(close(C, o));
}

TEST(SgemmAvx512, PackedBMatchesOracleAndIsReusable) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(9);
  sg::PackedB packed;
  for (Idx k : {1, 64, 300})
    for (bool tb : {false, true}) {
      const Idx n = 77, m = 50;
      Mf A(m, k), B = tb ? Mf(n, k) : Mf(k, n), C(m, n);
      fill(A, rng);
      fill(B, rng);
      fill(C, rng);
      packed.pack(k, n, B.data(), tb ? 1 : n, tb ? k : 1);
      const Oracle o = oracle(A, false, B, tb, 0.5f, 1.0f, C);
      sg::sgemm_packed(m, 0.5f, A.data(), k, 1, packed, 1.0f, C.data(), n);
      EXPECT_TRUE(close(C, o)) << "k=" << k << " tb=" << tb;
    }
}

TEST(SgemmAvx512, ZeroDepthScalesC) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  Mf C = Mf::Constant(3, 4, 2.0f);
  sg::sgemm(3, 4, 0, 1.0f, nullptr, 0, 1, nullptr, 4, 1, 0.5f, C.data(), 4);
  EXPECT_TRUE((C.array() == 1.0f).all());
  C.setConstant(std::numeric_limits<float>::quiet_NaN());
  sg::sgemm(3, 4, 0, 1.0f, nullptr, 0, 1, nullptr, 4, 1, 0.0f, C.data(), 4);
  EXPECT_TRUE((C.array() == 0.0f).all());
}

// The fused store: C = A·Bᵀ + bias + R and G = GELU(C), against the double oracle (GELU by
// std::erf), for one depth pass, several (k > kKC) and edge tiles; R and G with their own row
// strides; then k = 0 (only bias + R) and the threaded backend::Cpu::linear_epilogue split both
// ways (by columns: n > m; by rows: m > n).

TEST(SgemmAvx512, EpilogueBiasResidualGeluMatchOracle) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(21);
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{12, 32, 256},
                         {13, 33, 257},
                         {50, 77, 300},
                         {1, 1, 1},
                         {100, 40, 600},
                         {7, 100, 5}}) {
    Mf A(m, k), W(n, k), bias(1, n), R(m, n + 3), C(m, n), G(m, n + 5);
    fill(A, rng);
    fill(W, rng);
    fill(bias, rng);
    fill(R, rng);
    C.setConstant(std::numeric_limits<float>::quiet_NaN());  // beta = 0 must not read C
    const Oracle o = oracle(A, false, W, true, 1.0f, 0.0f, C);
    const sg::Epilogue ep{bias.data(), R.data(), R.cols(), G.data(), G.cols()};
    sg::sgemm(m, n, k, 1.0f, A.data(), k, 1, W.data(), 1, k, 0.0f, C.data(), n, ep);
    expect_epilogue(
        C, G.leftCols(n), o, bias, R.leftCols(n),
        "m=" + std::to_string(m) + " n=" + std::to_string(n) + " k=" + std::to_string(k));
  }
  // k = 0: C = bias + R, G = GELU(C).
  Mf bias(1, 5), R(3, 5), C(3, 5), G(3, 5);
  fill(bias, rng);
  fill(R, rng);
  sg::sgemm(3, 5, 0, 1.0f, nullptr, 0, 1, nullptr, 1, 0, 0.0f, C.data(), 5,
            sg::Epilogue{bias.data(), R.data(), 5, G.data(), 5});
  const Mf A0(3, 0), W0(5, 0);
  expect_epilogue(C, G, oracle(A0, false, W0, true, 1.0f, 0.0f, C), bias, R, "k=0");
}

// Epilogue::shift: C = exp(A·Bᵀ − s_i), and with factor F: C = F ⊙ (A·Bᵀ − s_i) (the attention
// backward's P and dS), over ragged tiles and a depth of two passes (k > kKC: the map must be
// taken once, on the final sum).
TEST(SgemmAvx512, EpilogueRowShiftExpAndFactorMatchOracle) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(23);
  const double eps = gmap::tol<float>::eps();
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{12, 32, 64},
                         {13, 33, 70},
                         {50, 77, 600},
                         {1, 1, 1},
                         {7, 100, 5}}) {
    Mf A(m, k), W(n, k), shift(m, 1), F(m, n + 2), E(m, n), D(m, n);
    fill(A, rng);
    fill(W, rng);
    fill(shift, rng);
    fill(F, rng);
    A *= 1.0f / std::sqrt(float(k));  // keep exp's argument O(1)
    E.setConstant(std::numeric_limits<float>::quiet_NaN());
    D.setConstant(std::numeric_limits<float>::quiet_NaN());
    const Oracle o = oracle(A, false, W, true, 1.0f, 0.0f, E);
    sg::sgemm(m, n, k, 1.0f, A.data(), k, 1, W.data(), 1, k, 0.0f, E.data(), n,
              sg::Epilogue{.shift = shift.data()});
    sg::sgemm(m, n, k, 1.0f, A.data(), k, 1, W.data(), 1, k, 0.0f, D.data(), n,
              sg::Epilogue{.shift = shift.data(), .factor = F.data(), .ldf = F.cols()});
    const std::string what =
        "m=" + std::to_string(m) + " n=" + std::to_string(n) + " k=" + std::to_string(k);
    for (Idx i = 0; i < m; ++i)
      for (Idx j = 0; j < n; ++j) {
        const double v = o.value(i, j) - double(shift(i, 0));
        const double bv = o.bound(i, j) + 2 * eps * (std::abs(v) + 1);
        // exp: its relative error is the argument's absolute error plus a few ulp.
        ASSERT_LE(std::abs(double(E(i, j)) - std::exp(v)), std::exp(v) * (bv + 4 * eps))
            << what << " exp at (" << i << "," << j << ")";
        const double f = double(F(i, j));
        ASSERT_LE(std::abs(double(D(i, j)) - f * v), std::abs(f) * bv + eps * std::abs(f * v))
            << what << " factor at (" << i << "," << j << ")";
      }
  }
}

// Epilogue::a_sums (the bias gradient taken while A is packed): dW += dyᵀ·x and db += Σ_rows dy
// against double, for a transposed A (the weight-gradient case: the blocked copy, ragged panels
// and mc blocks, two depth passes), a row-major A (the transposing pack), general strides, the
// in-place path (n ≤ 64), alpha = 0, and backend::Cpu::linear_weight_grad split both ways.
TEST(SgemmAvx512, RowSumsOfAMatchDoubleOnEveryPath) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(24);
  const auto check = [](const Mf& A, Idx rs, Idx cs, Idx m, Idx k, const Mf& sums, const Mf& start,
                        const std::string& what) {
    for (Idx i = 0; i < m; ++i) {
      double e = double(start(0, i)), mag = std::abs(e);
      for (Idx p = 0; p < k; ++p) {
        e += double(A.data()[i * rs + p * cs]);
        mag += std::abs(double(A.data()[i * rs + p * cs]));
      }
      ASSERT_LE(std::abs(double(sums(0, i)) - e), double(k + 2) * gmap::tol<float>::eps() * mag)
          << what << " row " << i;
    }
  };
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{384, 200, 517},
                         {13, 40, 70},
                         {150, 100, 33},
                         {1, 1, 1},
                         {7, 64, 5}}) {
    const std::string what =
        "m=" + std::to_string(m) + " n=" + std::to_string(n) + " k=" + std::to_string(k);
    Mf dy(k, m), x(k, n), sums(1, m), start(1, m);  // op(A) = dyᵀ: rs = 1, cs = m
    fill(dy, rng);
    fill(x, rng);
    fill(start, rng);
    for (int layout = 0; layout < 3; ++layout) {
      // 0: A = dyᵀ in place of a row-major dy; 1: A row-major (m × k); 2: general strides.
      Mf storage = layout == 0 ? dy : layout == 1 ? Mf(dy.transpose()) : Mf(k, 2 * m);
      if (layout == 2)
        for (Idx p = 0; p < k; ++p)
          for (Idx i = 0; i < m; ++i) storage(p, 2 * i) = dy(p, i);
      const Idx rs = layout == 0   ? 1
                     : layout == 1 ? k
                                   : 2,
                cs = layout == 0   ? m
                     : layout == 1 ? 1
                                   : 2 * m;
      Mf C = Mf::Zero(m, n);
      sums = start;
      sg::Epilogue ep;
      ep.a_sums = sums.data();
      sg::sgemm(m, n, k, 1.0f, storage.data(), rs, cs, x.data(), n, 1, 0.0f, C.data(), n, ep);
      check(storage, rs, cs, m, k, sums, start, what + " layout " + std::to_string(layout));
      EXPECT_TRUE(close(C, oracle(dy, true, x, false, 1.0f, 0.0f, C))) << what;
      sums = start;  // alpha = 0: C only scaled, the sums still taken
      sg::sgemm(m, n, k, 0.0f, storage.data(), rs, cs, x.data(), n, 1, 1.0f, C.data(), n, ep);
      check(storage, rs, cs, m, k, sums, start, what + " alpha=0 layout " + std::to_string(layout));
    }
  }
  // The backend's whole Linear backward (dx and dW side by side on half the threads each):
  // against double for both split directions of each product, with and without db.
  for (auto [o, in, n] :
       {std::tuple<Idx, Idx, Idx>{100, 300, 128}, {300, 100, 128}, {64, 96, 500}}) {
    Mf dy(n, o), x(n, in), W(o, in), dW(o, in), db(1, o), dx(3, 3);
    fill(dy, rng);
    fill(x, rng);
    fill(W, rng);
    fill(dW, rng);
    fill(db, rng);
    const Mf dW0 = dW, db0 = db;
    const Oracle want_dw = oracle(dy, true, x, false, 1.0f, 1.0f, dW);
    gmap::backend::Cpu::linear_backward(dy, x, W, dx, dW, &db);
    ASSERT_EQ(dx.rows(), n);
    ASSERT_EQ(dx.cols(), in);
    const std::string what = "linear_backward o=" + std::to_string(o) + " n=" + std::to_string(n);
    EXPECT_TRUE(close(dx, oracle(dy, false, W, false, 1.0f, 0.0f, dx))) << what;
    EXPECT_TRUE(close(dW, want_dw)) << what;
    check(dy, 1, o, o, n, db, db0, what);
    dW = dW0;
    gmap::backend::Cpu::linear_backward(dy, x, W, dx, dW, nullptr);  // no bias
    EXPECT_TRUE(close(dW, want_dw)) << what << " without db";
  }
  // The backend's threaded weight gradient: split by columns (in ≥ out) and by rows.
  for (auto [o, in, n] : {std::tuple<Idx, Idx, Idx>{100, 300, 64}, {300, 100, 64}}) {
    Mf dy(n, o), x(n, in), dW(o, in), db(1, o);
    fill(dy, rng);
    fill(x, rng);
    fill(dW, rng);
    fill(db, rng);
    const Mf db0 = db;
    const Oracle want = oracle(dy, true, x, false, 1.0f, 1.0f, dW);
    gmap::backend::Cpu::linear_weight_grad(dy, x, dW, &db);
    EXPECT_TRUE(close(dW, want)) << "o=" << o;
    check(dy, 1, o, o, n, db, db0, "linear_weight_grad o=" + std::to_string(o));
  }
}

TEST(CpuLinearEpilogue, ThreadedSplitsMatchOracle) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
  std::mt19937 rng(22);
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{200, 300, 40}, {300, 100, 80}}) {
    Mf X(m, k), W(n, k), b(1, n), R(m, n), Y, G;
    fill(X, rng);
    fill(W, rng);
    fill(b, rng);
    fill(R, rng);
    gmap::backend::Cpu::linear_epilogue(X, W, &b, &R, Y, &G);
    ASSERT_EQ(Y.rows(), m);
    ASSERT_EQ(G.cols(), n);
    expect_epilogue(Y, G, oracle(X, false, W, true, 1.0f, 0.0f, Y), b, R,
                    "threaded m=" + std::to_string(m));
    // Without bias, residual and GELU it is the plain product.
    Mf Y2;
    gmap::backend::Cpu::linear_epilogue(X, W, nullptr, nullptr, Y2, nullptr);
    EXPECT_TRUE(close(Y2, oracle(X, false, W, true, 1.0f, 0.0f, Y2)));
  }
}
#endif  // GMAP_HAS_SGEMM_AVX512

// ---- The AVX2 + FMA GEMM (backend/detail/sgemm_avx2.hpp), compiled where the target has AVX2
// and FMA but not AVX-512: the same oracle checks, on the edges of its own blocking (micro-tile
// 6 × 16, kMC = 144, kKC = 256), plus backend::Reference on prime shapes through backend::Cpu.
#if defined(GMAP_HAS_SGEMM_AVX2)
namespace sg2 = gmap::detail::avx2;

// Raw pointer API on strided sub-blocks of larger matrices: every shape on both sides of the
// micro-tile, the packing blocks and tiny sizes, all four transposes, alpha and beta.
TEST(SgemmAvx2, MatchesOracleOverShapesTransposesAndStrides) {
  std::mt19937 rng(42);
  const int edges[] = {1,  2,  3,  5,  6,  7,   11,  13,  15,  16,  17,  31, 32,
                       33, 47, 63, 64, 65, 143, 144, 145, 255, 256, 257, 300};
  std::uniform_int_distribution<int> pick(0, int(std::size(edges)) - 1);
  const float alphas[] = {1.0f, -0.75f, 2.0f};
  const float betas[] = {0.0f, 1.0f, -0.5f};
  int cases = 0;
  for (int trial = 0; trial < 320; ++trial) {
    const Idx m = edges[pick(rng)], n = edges[pick(rng)], k = edges[pick(rng)];
    if (double(m) * n * k > 4e6) continue;  // keep the double oracle quick
    const bool ta = trial & 1, tb = trial & 2;
    const float alpha = alphas[trial % 3], beta = betas[(trial / 3) % 3];
    Mf Abig((ta ? k : m) + 3, (ta ? m : k) + 5), Bbig((tb ? n : k) + 2, (tb ? k : n) + 7);
    Mf Cbig(m + 4, n + 9);
    fill(Abig, rng);
    fill(Bbig, rng);
    fill(Cbig, rng);
    if (beta == 0.0f) Cbig.setConstant(std::numeric_limits<float>::quiet_NaN());
    const Mf Cbefore = Cbig;
    auto A = Abig.block(1, 2, ta ? k : m, ta ? m : k);
    auto B = Bbig.block(2, 3, tb ? n : k, tb ? k : n);
    auto C = Cbig.block(3, 4, m, n);
    const Oracle o = oracle(A, ta, B, tb, alpha, beta, C);
    const Idx lda = Abig.cols(), ldb = Bbig.cols();
    sg2::sgemm(m, n, k, alpha, A.data(), ta ? 1 : lda, ta ? lda : 1, B.data(), tb ? 1 : ldb,
               tb ? ldb : 1, beta, C.data(), Cbig.cols());
    ASSERT_TRUE(close(C, o)) << "m=" << m << " n=" << n << " k=" << k << " ta=" << ta
                             << " tb=" << tb << " alpha=" << alpha << " beta=" << beta;
    for (Idx i = 0; i < Cbig.rows(); ++i)
      for (Idx j = 0; j < Cbig.cols(); ++j)
        if (i < 3 || i >= 3 + m || j < 4 || j >= 4 + n) {
          ASSERT_EQ(std::memcmp(&Cbig(i, j), &Cbefore(i, j), sizeof(float)), 0)
              << "wrote outside C at " << i << "," << j;
        }
    ++cases;
  }
  EXPECT_GT(cases, 200);
}

TEST(SgemmAvx2, GeneralStridesAndZeroDepth) {
  std::mt19937 rng(5);
  const Idx m = 29, n = 37, k = 41;
  Mf Abig(2 * m, 3 * k), Bbig(2 * k, 2 * n), C(m, n);
  fill(Abig, rng);
  fill(Bbig, rng);
  fill(C, rng);
  Eigen::Map<const Mf, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>> A(
      Abig.data(), m, k, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(2 * Abig.cols(), 3));
  Eigen::Map<const Mf, 0, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>> B(
      Bbig.data(), k, n, Eigen::Stride<Eigen::Dynamic, Eigen::Dynamic>(2 * Bbig.cols(), 2));
  const Oracle o = oracle(A, false, B, false, 1.5f, 0.25f, C);
  sg2::sgemm(m, n, k, 1.5f, Abig.data(), 2 * Abig.cols(), 3, Bbig.data(), 2 * Bbig.cols(), 2, 0.25f,
             C.data(), n);
  EXPECT_TRUE(close(C, o));
  Mf Z = Mf::Constant(3, 4, 2.0f);
  sg2::sgemm(3, 4, 0, 1.0f, nullptr, 0, 1, nullptr, 4, 1, 0.5f, Z.data(), 4);
  EXPECT_TRUE((Z.array() == 1.0f).all());
  Z.setConstant(std::numeric_limits<float>::quiet_NaN());
  sg2::sgemm(3, 4, 0, 1.0f, nullptr, 0, 1, nullptr, 4, 1, 0.0f, Z.data(), 4);
  EXPECT_TRUE((Z.array() == 0.0f).all());
}

// The fused store: C = A·Bᵀ + bias + R and G = GELU(C), one and several depth passes, edges.
TEST(SgemmAvx2, EpilogueBiasResidualGeluMatchOracle) {
  std::mt19937 rng(21);
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{6, 16, 256},
                         {7, 17, 257},
                         {50, 77, 300},
                         {1, 1, 1},
                         {100, 40, 600},
                         {151, 64, 33},
                         {7, 100, 5}}) {
    Mf A(m, k), W(n, k), bias(1, n), R(m, n + 3), C(m, n), G(m, n + 5);
    fill(A, rng);
    fill(W, rng);
    fill(bias, rng);
    fill(R, rng);
    C.setConstant(std::numeric_limits<float>::quiet_NaN());  // beta = 0 must not read C
    const Oracle o = oracle(A, false, W, true, 1.0f, 0.0f, C);
    const sg2::Epilogue ep{bias.data(), R.data(), R.cols(), G.data(), G.cols()};
    sg2::sgemm(m, n, k, 1.0f, A.data(), k, 1, W.data(), 1, k, 0.0f, C.data(), n, ep);
    expect_epilogue(
        C, G.leftCols(n), o, bias, R.leftCols(n),
        "m=" + std::to_string(m) + " n=" + std::to_string(n) + " k=" + std::to_string(k));
  }
  Mf bias(1, 5), R(3, 5), C(3, 5), G(3, 5);
  fill(bias, rng);
  fill(R, rng);
  sg2::sgemm(3, 5, 0, 1.0f, nullptr, 0, 1, nullptr, 1, 0, 0.0f, C.data(), 5,
             sg2::Epilogue{bias.data(), R.data(), 5, G.data(), 5});
  const Mf A0(3, 0), W0(5, 0);
  expect_epilogue(C, G, oracle(A0, false, W0, true, 1.0f, 0.0f, C), bias, R, "k=0");
}

// Epilogue::a_sums on a transposed A (the weight gradient), a row-major A, general strides, the
// in-place path (n ≤ 64) and alpha = 0.
TEST(SgemmAvx2, RowSumsOfAMatchDouble) {
  std::mt19937 rng(24);
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{384, 200, 517},
                         {13, 40, 70},
                         {150, 100, 33},
                         {1, 1, 1},
                         {7, 64, 5}}) {
    Mf dy(k, m), x(k, n), start(1, m);
    fill(dy, rng);
    fill(x, rng);
    fill(start, rng);
    for (int layout = 0; layout < 3; ++layout) {
      Mf storage = layout == 0 ? dy : layout == 1 ? Mf(dy.transpose()) : Mf(k, 2 * m);
      if (layout == 2)
        for (Idx p = 0; p < k; ++p)
          for (Idx i = 0; i < m; ++i) storage(p, 2 * i) = dy(p, i);
      const Idx rs = layout == 0 ? 1 : layout == 1 ? k : 2;
      const Idx cs = layout == 0 ? m : layout == 1 ? 1 : 2 * m;
      for (float alpha : {1.0f, 0.0f}) {
        Mf C = Mf::Zero(m, n), sums = start;
        sg2::Epilogue ep;
        ep.a_sums = sums.data();
        sg2::sgemm(m, n, k, alpha, storage.data(), rs, cs, x.data(), n, 1, 0.0f, C.data(), n, ep);
        if (alpha != 0.0f) {
          EXPECT_TRUE(close(C, oracle(dy, true, x, false, 1.0f, 0.0f, C)));
        }
        for (Idx i = 0; i < m; ++i) {
          double e = double(start(0, i)), mag = std::abs(e);
          for (Idx p = 0; p < k; ++p) {
            e += double(dy(p, i));
            mag += std::abs(double(dy(p, i)));
          }
          ASSERT_LE(std::abs(double(sums(0, i)) - e), double(k + 2) * gmap::tol<float>::eps() * mag)
              << "m=" << m << " layout " << layout << " alpha " << alpha << " row " << i;
        }
      }
    }
  }
}

// What the layers call: backend::Cpu's threaded Linear backward, weight gradient and fused
// epilogue, each split both ways (by columns: the wider side; by rows).
TEST(SgemmAvx2, CpuLinearPathsMatchOracle) {
  using Cpu = gmap::backend::Cpu;
  std::mt19937 rng(22);
  for (auto [o, in, n] :
       {std::tuple<Idx, Idx, Idx>{100, 300, 128}, {300, 100, 128}, {64, 96, 500}, {7, 5, 3}}) {
    Mf dy(n, o), x(n, in), W(o, in), dW(o, in), db(1, o), dx(3, 3);
    fill(dy, rng);
    fill(x, rng);
    fill(W, rng);
    fill(dW, rng);
    fill(db, rng);
    const Mf db0 = db;
    const Oracle want_dw = oracle(dy, true, x, false, 1.0f, 1.0f, dW);
    Cpu::linear_backward(dy, x, W, dx, dW, &db);
    ASSERT_EQ(dx.rows(), n);
    ASSERT_EQ(dx.cols(), in);
    EXPECT_TRUE(close(dx, oracle(dy, false, W, false, 1.0f, 0.0f, dx))) << "o=" << o;
    EXPECT_TRUE(close(dW, want_dw)) << "o=" << o;
    const Mf db_want = db0 + dy.colwise().sum();
    EXPECT_LE((db - db_want).cwiseAbs().maxCoeff(), float(n + 2) * gmap::tol<float>::eps() * 4);
  }
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{200, 300, 40}, {300, 100, 80}, {5, 3, 2}}) {
    Mf X(m, k), W(n, k), b(1, n), R(m, n), Y, G;
    fill(X, rng);
    fill(W, rng);
    fill(b, rng);
    fill(R, rng);
    Cpu::linear_epilogue(X, W, &b, &R, Y, &G);
    expect_epilogue(Y, G, oracle(X, false, W, true, 1.0f, 0.0f, Y), b, R,
                    "linear_epilogue m=" + std::to_string(m));
  }
}

// backend::Cpu::gemm (AVX2 path for float) against backend::Reference on odd shapes: 1 × 1,
// primes, sizes that are no multiple of any block, every transpose, alpha and beta, threaded.
TEST(SgemmAvx2, CpuGemmMatchesReferenceOnOddShapes) {
  std::mt19937 rng(31);
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{1, 1, 1},
                         {1, 7, 3},
                         {7, 1, 11},
                         {13, 17, 19},
                         {97, 89, 83},
                         {211, 199, 263},
                         {601, 37, 257},
                         {23, 509, 131}})
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb)
        for (auto [alpha, beta] :
             {std::pair<float, float>{1.0f, 0.0f}, {-0.5f, 1.0f}, {2.0f, 0.3f}}) {
          Mf A = ta ? Mf(k, m) : Mf(m, k), B = tb ? Mf(n, k) : Mf(k, n), C0(m, n);
          fill(A, rng);
          fill(B, rng);
          fill(C0, rng);
          Mf Cr = C0, Cc = C0;
          gmap::backend::Reference::gemm(A, bool(ta), B, bool(tb), alpha, beta, Cr);
          gmap::backend::Cpu::gemm(A, bool(ta), B, bool(tb), alpha, beta, Cc);
          const Oracle o = oracle(A, ta, B, tb, alpha, beta, C0);
          EXPECT_TRUE(close(Cc, o)) << m << "x" << n << "x" << k << " ta=" << ta << " tb=" << tb;
          // Reference accumulates in float too: both within twice the oracle's bound of it.
          EXPECT_LE((Cc - Cr).cwiseAbs().maxCoeff(), 2 * o.bound.maxCoeff() + 1e-30)
              << m << "x" << n << "x" << k << " ta=" << ta << " tb=" << tb;
        }
}
#endif  // GMAP_HAS_SGEMM_AVX2

// This binary is built with -march=native: on an AVX2 + FMA machine without AVX-512,
// backend::Cpu must take the AVX2 path.
TEST(SgemmAvx2, CompiledInWhenTheCpuHasIt) {
  if (__builtin_cpu_supports("avx512f") || !__builtin_cpu_supports("avx2") ||
      !__builtin_cpu_supports("fma"))
    GTEST_SKIP() << "hardware: not an AVX2 + FMA CPU without AVX-512";
#if !defined(GMAP_HAS_SGEMM_AVX2)
  ADD_FAILURE() << "-march=native on an AVX2 + FMA CPU but GMAP_HAS_SGEMM_AVX2 is not defined";
#endif
}

// This binary is built with -march=native: on an AVX-512 machine backend::Cpu must take the
// AVX-512 path (otherwise the tests above would be vacuous).
TEST(SgemmAvx512, CompiledInWhenTheCpuHasIt) {
  if (!cpu_has_avx512()) GTEST_SKIP() << "hardware: no AVX-512 on this CPU";
#if !defined(GMAP_HAS_SGEMM_AVX512)
  ADD_FAILURE() << "-march=native on an AVX-512 CPU but GMAP_HAS_SGEMM_AVX512 is not defined";
#endif
}

// Through backend::Cpu::gemm (what the layers call): Eigen blocks, column-major operands and
// results, and sizes above the threading threshold.
TEST(CpuGemmNative, EigenOperandsOfEveryLayout) {
  std::mt19937 rng(3);
  using Mc = Eigen::MatrixXf;  // column-major
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{7, 9, 5},
                         {150, 70, 260},
                         {300, 200, 100},
                         {65, 1, 33},
                         {1, 90, 40}})
    for (int ta = 0; ta < 2; ++ta)
      for (int tb = 0; tb < 2; ++tb) {
        Mf A = ta ? Mf(k, m) : Mf(m, k), B = tb ? Mf(n, k) : Mf(k, n);
        fill(A, rng);
        fill(B, rng);
        // Row-major C block of a larger matrix.
        Mf Cbig(m + 2, n + 3);
        fill(Cbig, rng);
        auto C = Cbig.block(1, 2, m, n);
        Oracle o = oracle(A, ta, B, tb, 0.5f, 2.0f, C);
        gmap::backend::Cpu::gemm(A, bool(ta), B, bool(tb), 0.5f, 2.0f, C);
        EXPECT_TRUE(close(C, o)) << m << "x" << n << "x" << k << " ta=" << ta << " tb=" << tb;
        // Column-major A, B and C.
        Mc Ac = A, Bc = B, Cc(m, n);
        fill(Cc, rng);
        o = oracle(Ac, ta, Bc, tb, -1.0f, 0.5f, Cc);
        gmap::backend::Cpu::gemm(Ac, bool(ta), Bc, bool(tb), -1.0f, 0.5f, Cc);
        EXPECT_TRUE(close(Cc, o)) << "column-major " << m << "x" << n << "x" << k;
        // beta = 0 ignores NaN.
        Mf Cn = Mf::Constant(m, n, std::numeric_limits<float>::quiet_NaN());
        o = oracle(A, ta, B, tb, 1.0f, 0.0f, Cn);
        gmap::backend::Cpu::gemm(A, bool(ta), B, bool(tb), 1.0f, 0.0f, Cn);
        EXPECT_TRUE(close(Cn, o)) << "beta=0 " << m << "x" << n << "x" << k;
      }
}

// Typed: float (AVX-512 path) and double (Eigen) agree with Reference on the threaded shapes
// that the attention and MLP use, scaled down.
template <class T>
class CpuGemmNativeTyped : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(CpuGemmNativeTyped, Scalars);
TYPED_TEST(CpuGemmNativeTyped, MatchesReferenceOnLayerShapes) {
  using S = TypeParam;
  using M = gmap::RowMatrix<S>;
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1, 1);
  auto rnd = [&](Idx r, Idx c) {
    M x(r, c);
    for (Idx i = 0; i < x.size(); ++i) x.data()[i] = S(u(rng));
    return x;
  };
  for (auto [m, n, k] : {std::tuple<Idx, Idx, Idx>{128, 288, 96}, {128, 96, 384}, {64, 128, 16}})
    for (int tb = 0; tb < 2; ++tb) {
      M A = rnd(m, k), B = tb ? rnd(n, k) : rnd(k, n), C0 = rnd(m, n);
      M Cr = C0, Cc = C0;
      gmap::backend::Reference::gemm(A, false, B, bool(tb), S(1), S(1), Cr);
      gmap::backend::Cpu::gemm(A, false, B, bool(tb), S(1), S(1), Cc);
      const S tol = S(k) * gmap::tol<S>::eps() * 8;  // k accumulations of O(1) terms
      EXPECT_LE((Cc - Cr).cwiseAbs().maxCoeff(), tol);
    }
}
