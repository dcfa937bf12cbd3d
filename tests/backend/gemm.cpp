#include <gtest/gtest.h>

#include <random>

#include "gmap/backend/cpu.hpp"
#include "gmap/backend/reference.hpp"
#include "gmap/core/tolerance.hpp"

template <class T>
class Gemm : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Gemm, Scalars);

TYPED_TEST(Gemm, CpuMatchesReferenceForAllTransposes) {
  using S = TypeParam;
  using M = gmap::RowMatrix<S>;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  auto rnd = [&](int r, int c) {
    M m(r, c);
    for (int i = 0; i < r; ++i)
      for (int j = 0; j < c; ++j) m(i, j) = S(u(rng));
    return m;
  };
  const int m = 13, k = 17, n = 5;
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      M A = ta ? rnd(k, m) : rnd(m, k);
      M B = tb ? rnd(n, k) : rnd(k, n);
      M C0 = rnd(m, n);
      M Cr = C0, Cc = C0;
      gmap::backend::Reference::gemm(A, bool(ta), B, bool(tb), S(0.5), S(2), Cr);
      gmap::backend::Cpu::gemm(A, bool(ta), B, bool(tb), S(0.5), S(2), Cc);
      // Oracle 3: Eigen expression written out.
      M opA = ta ? M(A.transpose()) : A, opB = tb ? M(B.transpose()) : B;
      M expect = S(0.5) * opA * opB + S(2) * C0;
      const S tol = S(k) * gmap::tol<S>::eps() * 8;  // k accumulations of O(1) terms
      EXPECT_LE((Cr - expect).cwiseAbs().maxCoeff(), tol);
      EXPECT_LE((Cc - expect).cwiseAbs().maxCoeff(), tol);
    }
}

TYPED_TEST(Gemm, BetaZeroIgnoresNaN) {
  using S = TypeParam;
  using M = gmap::RowMatrix<S>;
  M A = M::Ones(2, 3), B = M::Ones(3, 2);
  M C = M::Constant(2, 2, std::numeric_limits<S>::quiet_NaN());
  gmap::backend::Reference::gemm(A, false, B, false, S(1), S(0), C);
  EXPECT_TRUE((C.array() == S(3)).all());
  C.setConstant(std::numeric_limits<S>::quiet_NaN());
  gmap::backend::Cpu::gemm(A, false, B, false, S(1), S(0), C);
  EXPECT_TRUE((C.array() == S(3)).all());
}

TYPED_TEST(Gemm, CpuSplitsLargeProductsOverThreadsWithSameResult) {
  using S = TypeParam;
  using M = gmap::RowMatrix<S>;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  auto rnd = [&](int r, int c) {
    M m(r, c);
    for (int i = 0; i < r * c; ++i) m.data()[i] = S(u(rng));
    return m;
  };
  // m·n·k = 300·80·100 = 2.4e6 ≥ 2^21: the threaded path of backend::Cpu.
  const int m = 300, k = 100, n = 80;
  for (int ta = 0; ta < 2; ++ta)
    for (int tb = 0; tb < 2; ++tb) {
      M A = ta ? rnd(k, m) : rnd(m, k);
      M B = tb ? rnd(n, k) : rnd(k, n);
      M C0 = rnd(m, n);
      M Cr = C0, Cc = C0, Cb = C0;
      gmap::backend::Reference::gemm(A, bool(ta), B, bool(tb), S(0.5), S(2), Cr);
      gmap::backend::Cpu::gemm(A, bool(ta), B, bool(tb), S(0.5), S(2), Cc);
      // Into a block of a larger matrix, as the attention heads do.
      M big = M::Zero(m + 4, n + 6);
      big.block(2, 3, m, n) = C0;
      gmap::backend::Cpu::gemm(A, bool(ta), B, bool(tb), S(0.5), S(2), big.block(2, 3, m, n));
      const S tol = S(k) * gmap::tol<S>::eps() * 8;
      EXPECT_LE((Cc - Cr).cwiseAbs().maxCoeff(), tol);
      EXPECT_LE((big.block(2, 3, m, n) - Cr).cwiseAbs().maxCoeff(), tol);
      EXPECT_EQ(big.leftCols(3).cwiseAbs().maxCoeff(), S(0));
      // Nested inside a parallel loop: runs serially, same result.
      gmap::backend::Cpu::parallel_for(2, [&](std::ptrdiff_t b, std::ptrdiff_t e, unsigned) {
        for (std::ptrdiff_t i = b; i < e; ++i)
          if (i == 0) gmap::backend::Cpu::gemm(A, bool(ta), B, bool(tb), S(0.5), S(2), Cb);
      });
      EXPECT_LE((Cb - Cr).cwiseAbs().maxCoeff(), tol);
    }
}

struct NotABackend {};
static_assert(!gmap::Backend<NotABackend>, "the concept must reject a type without gemm");
static_assert(gmap::Backend<gmap::backend::Cpu> && gmap::Backend<gmap::backend::Reference>);
