#include "gmap/nn/multi_head_attention.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "error_check.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::MultiHeadAttention<float, Cpu>;
template class gmap::nn::MultiHeadAttention<double, Reference>;

namespace {
// Self-attention written plainly from the definition, one sequence at a time.
Md naive_attention(const Md& x, const Md& wqkv, const Md& bqkv, const Md& wp, const Md& bp,
                   int heads, int batch) {
  const int n = int(x.rows()), c = int(x.cols()), t = n / batch, d = c / heads;
  Md qkv(n, 3 * c);
  for (int i = 0; i < n; ++i)
    for (int o = 0; o < 3 * c; ++o) {
      double s = bqkv.size() ? bqkv(0, o) : 0.0;
      for (int k = 0; k < c; ++k) s += x(i, k) * wqkv(o, k);
      qkv(i, o) = s;
    }
  Md out = Md::Zero(n, c);
  for (int b = 0; b < batch; ++b)
    for (int h = 0; h < heads; ++h)
      for (int i = 0; i < t; ++i) {
        std::vector<double> s(t);
        double mx = -1e300, z = 0;
        for (int j = 0; j < t; ++j) {
          double dot = 0;
          for (int k = 0; k < d; ++k)
            dot += qkv(b * t + i, h * d + k) * qkv(b * t + j, c + h * d + k);
          s[j] = dot / std::sqrt(double(d));
          mx = std::max(mx, s[j]);
        }
        for (int j = 0; j < t; ++j) z += (s[j] = std::exp(s[j] - mx));
        for (int j = 0; j < t; ++j)
          for (int k = 0; k < d; ++k)
            out(b * t + i, h * d + k) += s[j] / z * qkv(b * t + j, 2 * c + h * d + k);
      }
  Md y(n, c);
  for (int i = 0; i < n; ++i)
    for (int o = 0; o < c; ++o) {
      double s = bp(0, o);
      for (int k = 0; k < c; ++k) s += out(i, k) * wp(o, k);
      y(i, o) = s;
    }
  return y;
}
}  // namespace

TEST(MultiHeadAttention, ForwardMatchesNaiveAttentionBatched) {
  for (bool qkv_bias : {true, false}) {
    nn::MultiHeadAttention<double> mha(8, 2, qkv_bias);
    gmap::test_nn::randomize(mha, 1);
    const Md x = random_matrix(10, 8, 2);
    nn::MultiHeadAttention<double>::Cache c;
    for (int batch : {1, 2}) {
      const Md y = mha.forward(x, c, batch);
      const Md expect = naive_attention(x, mha.qkv().weight(), mha.qkv().bias(),
                                        mha.proj().weight(), mha.proj().bias(), 2, batch);
      auto r = gmap::testing::allclose(y, expect, 256 * gmap::tol<double>::eps(), 0);
      EXPECT_TRUE(r.ok) << r.report;
    }
  }
}

TEST(MultiHeadAttention, GradientCheckReferenceAndCpu) {
  nn::MultiHeadAttention<double, Reference> ref(6, 3);
  nn::MultiHeadAttention<double, Cpu> cpu(6, 3);
  gmap::test_nn::randomize(ref, 3);
  gmap::test_nn::copy_parameters(cpu, ref);
  for (Eigen::Index batch : {1, 2}) {
    auto f = [batch](auto& l, const auto& x, auto& c) -> const auto& {
      return l.forward(x, c, batch);
    };
    gmap::test_nn::expect_gradients_match(ref, random_matrix(6, 6, 4), f, 5);
    gmap::test_nn::expect_gradients_match(cpu, random_matrix(6, 6, 4), f, 5);
  }
}

// The residual form TransformerBlock uses (fused into proj's store on backend::Cpu with AVX-512,
// i.e. in this file's native build): residual + forward, the same input gradient afterwards,
// and a clear error for a residual of the wrong shape or aliasing out.
TEST(MultiHeadAttention, ForwardCachedResidualIsResidualPlusForward) {
  using Mf = gmap::RowMatrix<float>;
  nn::MultiHeadAttention<float> mha(32, 4);
  gmap::test_nn::randomize(mha, 15, -0.2, 0.2);
  const Mf x = random_matrix<float>(2 * 20, 32, 16), r = random_matrix<float>(2 * 20, 32, 17);
  const Mf dy = random_matrix<float>(2 * 20, 32, 18);
  nn::MultiHeadAttention<float>::Cache c1, c2;
  const Mf y = mha.forward(x, c1, 2);
  const Mf dx1 = mha.backward(dy, c1);
  c2.qkv.x = x;
  Mf out;
  EXPECT_EQ(&mha.forward_cached_residual(c2, 2, r, out), &out);
  const Mf expect = r + y;
  EXPECT_TRUE(gmap::testing::allclose(out, expect, 4 * gmap::tol<float>::eps(), 0).ok);
  const Mf dx2 = mha.backward(dy, c2);
  EXPECT_TRUE(gmap::testing::allclose(dx2, dx1, 4 * gmap::tol<float>::eps(), 0).ok);
  using gmap::test::expect_error;
  expect_error([&] { mha.forward_cached_residual(c2, 2, Mf(40, 31), out); },
               "MultiHeadAttention::forward_cached_residual",
               "residual is 40x31, expected 40x32 and another matrix than out");
  expect_error([&] { mha.forward_cached_residual(c2, 2, out, out); },
               "MultiHeadAttention::forward_cached_residual",
               "residual is 40x32, expected 40x32 and another matrix than out");
  expect_error([&] { mha.forward_cached_residual(c2, 3, r, out); },
               "MultiHeadAttention::forward_cached_residual",
               "cannot split 40 rows into 3 sequences");
  expect_error([&] { mha.forward_cached(c2, 0); }, "MultiHeadAttention::forward_cached",
               "cannot split 40 rows into 0 sequences");
  // The input the caller placed in cache.qkv.x is checked as forward() checks x.
  c2.qkv.x = Mf::Zero(40, 31);
  expect_error([&] { mha.forward_cached(c2, 2); }, "MultiHeadAttention::forward_cached",
               "cache.qkv.x has 31 columns, expected 32");
  expect_error([&] { mha.forward_cached_residual(c2, 2, r, out); },
               "MultiHeadAttention::forward_cached_residual",
               "cache.qkv.x has 31 columns, expected 32");
  c2.qkv.x = x;
  EXPECT_TRUE(
      gmap::testing::allclose(mha.forward_cached(c2, 2), y, 4 * gmap::tol<float>::eps(), 0).ok);
}

// Cache::keep_probabilities (the fused path stores P in the forward and the backward reuses it;
// elsewhere P is always stored): the same results as the double oracle, for one and several
// row blocks, and a later forward without it never lets the backward read the stale P.
TEST(MultiHeadAttention, KeptProbabilitiesMatchDoubleAndNeverGoStale) {
  nn::MultiHeadAttention<float, Cpu> cpu(32, 4);
  nn::MultiHeadAttention<double, Reference> dbl(32, 4);
  gmap::test_nn::randomize(dbl, 21, -0.3, 0.3);
  gmap::test_nn::copy_parameters(cpu, dbl);
  auto keep = [](auto& l, const auto& xx, auto& c) -> const auto& {
    c.keep_probabilities = true;
    return l.forward(xx, c, 2);
  };
  auto plain = [](auto& l, const auto& xx, auto& c) -> const auto& { return l.forward(xx, c, 2); };
  const double tol = gmap::tol<float>::eps_12();  // as CpuMatchesDoubleOnLongSequences
  for (Eigen::Index t : {20, 203}) {
    const Md x = random_matrix(2 * t, 32, 22);
    gmap::test_nn::expect_same_results(cpu, dbl, x, keep, plain, tol, tol, 23);
  }
  // Keep, then a forward on other data without keeping: the backward must recompute.
  using Mf = gmap::RowMatrix<float>;
  const Mf x1 = random_matrix<float>(2 * 30, 32, 24), x2 = random_matrix<float>(2 * 30, 32, 25);
  const Mf dy = random_matrix<float>(2 * 30, 32, 26);
  nn::MultiHeadAttention<float, Cpu>::Cache kept, fresh;
  kept.keep_probabilities = true;
  cpu.forward(x1, kept, 2);
#if defined(GMAP_HAS_SGEMM_AVX512)
  // The fused path holds P: rows of (B·H·T) × padded width, each summing to 1 over T columns.
  ASSERT_EQ(kept.p.rows(), 2 * 4 * 30);
  for (Eigen::Index i = 0; i < kept.p.rows(); ++i)
    EXPECT_NEAR(kept.p.row(i).head(30).sum(), 1.0f, 8 * gmap::tol<float>::eps()) << i;
#endif
  kept.keep_probabilities = false;
  cpu.forward(x2, kept, 2);
  cpu.zero_grad();
  const Mf dx_kept = cpu.backward(dy, kept);
  cpu.forward(x2, fresh, 2);
  const Mf dx_fresh = cpu.backward(dy, fresh);
  EXPECT_TRUE(gmap::testing::allclose(dx_kept, dx_fresh, 0, 0).ok);
}

// train(): in training mode a cache that does not say otherwise keeps P; evaluation mode (the
// initial one) does not; Cache::keep_probabilities overrides both. The results never differ.
TEST(MultiHeadAttention, TrainingModeKeepsProbabilitiesUnlessTheCacheSaysOtherwise) {
  nn::MultiHeadAttention<float, Cpu> cpu(32, 4);
  nn::MultiHeadAttention<double, Reference> dbl(32, 4);
  gmap::test_nn::randomize(dbl, 27, -0.3, 0.3);
  gmap::test_nn::copy_parameters(cpu, dbl);
  EXPECT_FALSE(cpu.training());
  auto train = [](auto& l, const auto& xx, auto& c) -> const auto& {
    l.train();
    return l.forward(xx, c, 2);
  };
  const double tol = gmap::tol<float>::eps_12();
  gmap::test_nn::expect_same_results(cpu, dbl, random_matrix(2 * 37, 32, 28), train, train, tol,
                                     tol, 29);
  EXPECT_TRUE(cpu.training());
  using Mf = gmap::RowMatrix<float>;
  const Mf x = random_matrix<float>(2 * 30, 32, 30), dy = random_matrix<float>(2 * 30, 32, 31);
  nn::MultiHeadAttention<float, Cpu>::Cache by_mode, recompute, keep;
  recompute.keep_probabilities = false;
  keep.keep_probabilities = true;
  cpu.zero_grad();
  cpu.forward(x, by_mode, 2);
  const Mf dx_train = cpu.backward(dy, by_mode);
  const Mf dw_train = cpu.qkv().weight_grad();
  cpu.forward(x, recompute, 2);
  cpu.zero_grad();
  const Mf dx_recompute = cpu.backward(dy, recompute);
  const Mf dw_recompute = cpu.qkv().weight_grad();
#if defined(GMAP_HAS_SGEMM_AVX512)
  EXPECT_TRUE(by_mode.p_kept);
  EXPECT_FALSE(recompute.p_kept);
  EXPECT_EQ(by_mode.p.rows(), 2 * 4 * 30);
#endif
  // Kept and recomputed P differ in their last bits only (E/ΣE against exp(S − lse)).
  EXPECT_TRUE(gmap::testing::allclose(dx_train, dx_recompute, 64 * gmap::tol<float>::eps(),
                                      64 * gmap::tol<float>::eps())
                  .ok);
  EXPECT_TRUE(gmap::testing::allclose(dw_train, dw_recompute, 64 * gmap::tol<float>::eps(),
                                      64 * gmap::tol<float>::eps())
                  .ok);
  cpu.train(false);
  EXPECT_FALSE(cpu.training());
  nn::MultiHeadAttention<float, Cpu>::Cache eval;
  cpu.forward(x, eval, 2);
  cpu.forward(x, keep, 2);
#if defined(GMAP_HAS_SGEMM_AVX512)
  EXPECT_FALSE(eval.p_kept);
  EXPECT_EQ(eval.p.size(), 0);
  EXPECT_TRUE(keep.p_kept);
#endif
  cpu.zero_grad();
  EXPECT_TRUE(gmap::testing::allclose(cpu.backward(dy, eval), dx_recompute, 0, 0).ok);
}

TEST(MultiHeadAttention, CpuMatchesReferenceAndFloatMatchesDouble) {
  nn::MultiHeadAttention<float, Reference> ref(64, 4);
  nn::MultiHeadAttention<float, Cpu> cpu(64, 4);
  nn::MultiHeadAttention<double, Cpu> dbl(64, 4);
  gmap::test_nn::randomize(dbl, 6, -0.2, 0.2);
  gmap::test_nn::copy_parameters(ref, dbl);
  gmap::test_nn::copy_parameters(cpu, dbl);
  const Md x = random_matrix(2 * 48, 64, 7);
  auto f = [](auto& l, const auto& xx, auto& c) -> const auto& { return l.forward(xx, c, 2); };
  // Chains of 64- and 48-term float reductions through softmax: eps^(1/2) ≈ 3.5e-4.
  const double tol = gmap::tol<float>::eps_12();
  gmap::test_nn::expect_same_results(cpu, ref, x, f, f, tol, tol, 8);
  gmap::test_nn::expect_same_results(cpu, dbl, x, f, f, tol, tol, 8);
}

// Sequences longer than the fused path's block of query rows (96 for T ≤ 1024), with a ragged
// last block and T not a multiple of 16: blocks, tails and the dK/dV accumulation over blocks.
TEST(MultiHeadAttention, CpuMatchesDoubleOnLongSequences) {
  nn::MultiHeadAttention<float, Cpu> cpu(32, 2);
  nn::MultiHeadAttention<double, Reference> dbl(32, 2);
  gmap::test_nn::randomize(dbl, 12, -0.3, 0.3);
  gmap::test_nn::copy_parameters(cpu, dbl);
  const Md x = random_matrix(2 * 203, 32, 13);
  auto f = [](auto& l, const auto& xx, auto& c) -> const auto& { return l.forward(xx, c, 2); };
  // Softmax over 203 keys and 406-row parameter-gradient sums in float: eps^(1/2) ≈ 3.5e-4.
  const double tol = gmap::tol<float>::eps_12();
  gmap::test_nn::expect_same_results(cpu, dbl, x, f, f, tol, tol, 14);
}

TEST(MultiHeadAttention, LoadNamesAndErrors) {
  nn::MultiHeadAttention<float> mha(4, 2);
  mha.set_prefix("blocks.3.attn.");
  auto p = mha.parameters();
  ASSERT_EQ(p.size(), 4u);
  EXPECT_EQ(p[0].name, "blocks.3.attn.qkv.weight");
  EXPECT_EQ(p[0].value.rows(), 12);
  EXPECT_EQ(p[1].name, "blocks.3.attn.qkv.bias");
  EXPECT_EQ(p[2].name, "blocks.3.attn.proj.weight");
  EXPECT_EQ(p[3].name, "blocks.3.attn.proj.bias");
  gmap::io::TensorMap w;
  w["a.qkv.weight"] = gmap::io::Tensor::from_matrix(Md::Zero(12, 4), {12, 4});
  w["a.qkv.bias"] = gmap::io::Tensor::from_matrix(Md::Zero(1, 12), {12});
  w["a.proj.weight"] = gmap::io::Tensor::from_matrix(Md::Zero(4, 4), {4, 4});
  try {
    mha.load(w, "a.");
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("a.proj.bias"), std::string::npos) << e.what();
  }
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  expect_error([] { nn::MultiHeadAttention<float>(6, 4); }, "MultiHeadAttention",
               "dim 6 must be a positive multiple of heads 4");
  expect_error([] { nn::MultiHeadAttention<float>(6, 0); }, "MultiHeadAttention",
               "dim 6 must be a positive multiple of heads 0");
  expect_error([] { nn::MultiHeadAttention<float>(0, 2); }, "MultiHeadAttention",
               "dim 0 must be a positive multiple of heads 2");
  nn::MultiHeadAttention<float>::Cache c;
  expect_error([&] { mha.forward(Mf::Zero(5, 4), c, 2); }, "MultiHeadAttention::forward",
               "cannot split 5 rows into 2 sequences");
  expect_error([&] { mha.forward(Mf::Zero(0, 4), c); }, "MultiHeadAttention::forward",
               "cannot split 0 rows into 1 sequences");
  expect_error([&] { mha.forward(Mf::Zero(4, 3), c); }, "MultiHeadAttention::forward",
               "input has 3 columns, expected 4");
  expect_error([&] { mha.backward(Mf::Zero(4, 4), c); }, "MultiHeadAttention::backward",
               "dy is 4x4, expected 0x4; call forward with this cache first");
  mha.forward(Mf::Zero(4, 4), c, 2);
  expect_error([&] { mha.backward(Mf::Zero(4, 3), c); }, "MultiHeadAttention::backward",
               "dy is 4x3, expected 4x4");
}
