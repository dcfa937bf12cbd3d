// Mlp, TransformerBlock and TransformerEncoder (the composed transformer layers).
#include <gtest/gtest.h>

#include <array>
#include <string>

#include "error_check.hpp"
#include "gmap/nn/mlp.hpp"
#include "gmap/nn/transformer_block.hpp"
#include "gmap/nn/transformer_encoder.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::Mlp<float, Cpu>;
template class gmap::nn::Mlp<double, Reference>;
template class gmap::nn::TransformerBlock<float, Cpu>;
template class gmap::nn::TransformerBlock<double, Reference>;
template class gmap::nn::TransformerEncoder<float, Cpu>;
template class gmap::nn::TransformerEncoder<double, Reference>;

namespace {
auto fwd = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c); };
}  // namespace

TEST(Mlp, ForwardIsFc2GeluFc1AndGradientCheck) {
  nn::Mlp<double> mlp(4, 7);
  gmap::test_nn::randomize(mlp, 1);
  const Md x = random_matrix(5, 4, 2);
  nn::Mlp<double>::Cache c;
  const Md y = mlp.forward(x, c);
  Md h = (x * mlp.fc1().weight().transpose()).rowwise() + mlp.fc1().bias().row(0);
  for (int i = 0; i < h.size(); ++i)
    h.data()[i] = 0.5 * h.data()[i] * (1 + std::erf(h.data()[i] / std::sqrt(2.0)));
  const Md expect = (h * mlp.fc2().weight().transpose()).rowwise() + mlp.fc2().bias().row(0);
  EXPECT_TRUE(gmap::testing::allclose(y, expect, 64 * gmap::tol<double>::eps(), 0).ok);
  nn::Mlp<double, Reference> ref(4, 7);
  gmap::test_nn::copy_parameters(ref, mlp);
  gmap::test_nn::expect_gradients_match(ref, x, fwd, 3);
  gmap::test_nn::expect_gradients_match(mlp, x, fwd, 3);
}

// The float backward of backend::Cpu (in the native build: the AVX-512 products and GELU) against
// the double Reference, on a small shape and on one above the threading threshold, with a
// tolerance tight enough that a 0.1% error in GELU's derivative fails (checked by mutation): 64
// float ulps of the largest gradient entry (the measured error is under 8).
TEST(Mlp, FloatCpuBackwardMatchesDoubleReferenceTightly) {
  for (const auto [n, in, hidden] : {std::array<int, 3>{30, 24, 40}, {200, 96, 384}}) {
    nn::Mlp<float, Cpu> f(in, hidden);
    nn::Mlp<double, Reference> d(in, hidden);
    gmap::test_nn::randomize(d, 21, -0.2, 0.2);
    gmap::test_nn::copy_parameters(f, d);
    const Md x = random_matrix(n, in, 22), dy = random_matrix(n, in, 23);
    nn::Mlp<float, Cpu>::Cache cf;
    nn::Mlp<double, Reference>::Cache cd;
    f.forward(x.cast<float>().eval(), cf);
    d.forward(x, cd);
    f.zero_grad();
    d.zero_grad();
    const Md dxf = f.backward(dy.cast<float>().eval(), cf).cast<double>();
    const Md dxd = d.backward(dy, cd);
    auto close = [](const Md& a, const Md& b, const std::string& what) {
      const double tol = 64 * gmap::tol<float>::eps() * b.cwiseAbs().maxCoeff();
      const auto r = gmap::testing::allclose(a, b, tol, 0);
      EXPECT_TRUE(r.ok) << what << "\n" << r.report;
    };
    close(dxf, dxd, "dx, n = " + std::to_string(n));
    auto pf = f.parameters();
    auto pd = d.parameters();
    for (std::size_t i = 0; i < pf.size(); ++i)
      close(Md(pf[i].grad.cast<double>()), Md(pd[i].grad), pf[i].name);
  }
}

// The residual form TransformerBlock uses (fused into fc2's store on backend::Cpu with AVX-512,
// i.e. in this file's native build; added afterwards elsewhere): residual + forward, the same
// backward afterwards, and a clear error for a residual of the wrong shape or aliasing out.
TEST(Mlp, ForwardCachedResidualIsResidualPlusForward) {
  using Mf = gmap::RowMatrix<float>;
  nn::Mlp<float> mlp(24, 40);
  gmap::test_nn::randomize(mlp, 11);
  const Mf x = random_matrix<float>(50, 24, 12), r = random_matrix<float>(50, 24, 13);
  const Mf dy = random_matrix<float>(50, 24, 14);
  nn::Mlp<float>::Cache c1, c2;
  const Mf y = mlp.forward(x, c1);
  const Mf dx1 = mlp.backward(dy, c1);
  const auto grads = [&] {
    std::vector<Mf> g;
    for (auto& p : mlp.parameters()) g.emplace_back(p.grad);
    return g;
  };
  const auto g1 = grads();
  mlp.zero_grad();
  c2.fc1.x = x;
  Mf out;
  EXPECT_EQ(&mlp.forward_cached_residual(c2, r, out), &out);
  const Mf expect = r + y;
  EXPECT_TRUE(gmap::testing::allclose(out, expect, 4 * gmap::tol<float>::eps(), 0).ok);
  const Mf dx2 = mlp.backward(dy, c2);
  EXPECT_TRUE(gmap::testing::allclose(dx2, dx1, 4 * gmap::tol<float>::eps(), 0).ok);
  const auto g2 = grads();
  for (std::size_t i = 0; i < g1.size(); ++i)
    EXPECT_TRUE(gmap::testing::allclose(g2[i], g1[i], 8 * gmap::tol<float>::eps(), 0).ok) << i;
  using gmap::test::expect_error;
  expect_error([&] { mlp.forward_cached_residual(c2, Mf(49, 24), out); },
               "Mlp::forward_cached_residual",
               "residual is 49x24, expected 50x24 and another matrix than out");
  expect_error([&] { mlp.forward_cached_residual(c2, out, out); }, "Mlp::forward_cached_residual",
               "residual is 50x24, expected 50x24 and another matrix than out");
  // An input of another width: where fc1 + GELU is one fused store (the native build), Mlp
  // checks it itself; elsewhere fc1's forward_cached does.
  nn::Mlp<float>::Cache c3;
  for (int form = 0; form < 3; ++form) {
    auto call = [&] {
      if (form == 0) mlp.forward(Mf::Zero(3, 5), c3);
      c3.fc1.x = Mf::Zero(3, 5);
      if (form == 1) mlp.forward_cached(c3);
      if (form == 2) mlp.forward_cached_residual(c3, Mf::Zero(3, 24), out);
    };
    if constexpr (gmap::detail::fused_epilogue<Cpu, float>)
      expect_error(call, "Mlp::forward", "input has 5 columns, expected 24");
    else
      expect_error(call, "Linear::forward_cached", "cache.x has 5 columns, expected 24");
  }
}

TEST(TransformerBlock, ContractAndPreNormForward) {
  // The contract, spelled exactly (small sizes).
  gmap::nn::TransformerBlock<float> block(/*dim=*/12, /*heads=*/3, /*mlp_ratio=*/4.0);
  gmap::test_nn::randomize(block, 4);
  gmap::io::TensorMap weights;
  for (auto& p : block.parameters())
    weights["blocks.0." + p.name] = gmap::io::Tensor::from_matrix(p.value, p.shape);
  block.load(weights, "blocks.0.");
  typename decltype(block)::Cache cache;
  const Eigen::MatrixX<float> x = random_matrix<float>(5, 12, 5);
  Eigen::MatrixX<float> y = block.forward(x, cache);
  Eigen::MatrixX<float> dx = block.backward(Eigen::MatrixX<float>::Ones(5, 12), cache);
  EXPECT_EQ(dx.rows(), 5);
  int n = 0;
  for (auto& p : block.parameters()) {
    EXPECT_EQ(p.name.rfind("blocks.0.", 0), 0u) << p.name;
    EXPECT_GT(p.grad.cwiseAbs().maxCoeff(), 0.0f) << p.name;
    ++n;
  }
  EXPECT_EQ(n, 12);
  block.zero_grad();
  for (auto& p : block.parameters()) EXPECT_EQ(p.grad.cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_EQ(block.parameters()[0].name, "blocks.0.norm1.weight");
  EXPECT_EQ(block.parameters()[4].name, "blocks.0.attn.proj.weight");
  EXPECT_EQ(block.parameters()[8].name, "blocks.0.mlp.fc1.weight");
  EXPECT_EQ(block.parameters()[8].value.rows(), 48);

  // Composition oracle: the sub-layers applied by hand.
  nn::LayerNorm<float>::Cache n1, n2;
  nn::MultiHeadAttention<float>::Cache a;
  nn::Mlp<float>::Cache m;
  const gmap::RowMatrix<float> xr = x;
  const gmap::RowMatrix<float> x1 = xr + block.attn().forward(block.norm1().forward(xr, n1), a);
  const gmap::RowMatrix<float> y2 = x1 + block.mlp().forward(block.norm2().forward(x1, n2), m);
  // Same operations; only the reduction order differs (x arrives column-major here, row-major
  // in the oracle), so a few float ulps of O(1) values: eps^(3/4) ≈ 6.4e-6.
  const double tol = gmap::tol<float>::eps_34();
  auto r = gmap::testing::allclose(gmap::RowMatrix<float>(y), y2, tol, tol);
  EXPECT_TRUE(r.ok) << r.report;
}

TEST(TransformerBlock, GradientCheckReferenceAndCpuBatched) {
  nn::TransformerBlock<double, Reference> ref(6, 2, 2.0);
  nn::TransformerBlock<double, Cpu> cpu(6, 2, 2.0);
  gmap::test_nn::randomize(ref, 6);
  gmap::test_nn::copy_parameters(cpu, ref);
  auto f = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c, 2); };
  gmap::test_nn::expect_gradients_match(ref, random_matrix(6, 6, 7), f, 8);
  gmap::test_nn::expect_gradients_match(cpu, random_matrix(6, 6, 7), f, 8);
}

TEST(TransformerBlock, CpuMatchesReferenceAndFloatMatchesDouble) {
  nn::TransformerBlock<float, Reference> ref(32, 4);
  nn::TransformerBlock<float, Cpu> cpu(32, 4);
  nn::TransformerBlock<double, Cpu> dbl(32, 4);
  gmap::test_nn::randomize(dbl, 9, -0.2, 0.2);
  gmap::test_nn::copy_parameters(ref, dbl);
  gmap::test_nn::copy_parameters(cpu, dbl);
  const Md x = random_matrix(40, 32, 10);
  // Two residual branches of 32/128-term float reductions and two LayerNorms: eps^(1/2) scale,
  // ×4 for the LayerNorm backward's division by σ.
  const double tol = 4 * gmap::tol<float>::eps_12();
  gmap::test_nn::expect_same_results(cpu, ref, x, fwd, fwd, tol, tol, 11);
  gmap::test_nn::expect_same_results(cpu, dbl, x, fwd, fwd, tol, tol, 11);
  // Training mode (Cache::keep_for_backward): the same results, batched.
  auto keep = [](auto& l, const auto& xx, auto& c) -> const auto& {
    c.keep_for_backward(true);
    return l.forward(xx, c, 2);
  };
  auto plain = [](auto& l, const auto& xx, auto& c) -> const auto& { return l.forward(xx, c, 2); };
  gmap::test_nn::expect_same_results(cpu, dbl, x, keep, plain, tol, tol, 12);
  // train(): the same, P kept because of the block's mode.
  auto train = [](auto& l, const auto& xx, auto& c) -> const auto& {
    l.train();
    return l.forward(xx, c, 2);
  };
  EXPECT_FALSE(cpu.training());
  gmap::test_nn::expect_same_results(cpu, dbl, x, train, train, tol, tol, 13);
  EXPECT_TRUE(cpu.training() && cpu.attn().training());
}

TEST(TransformerEncoder, GradientCheckWithAndWithoutPositions) {
  nn::TransformerEncoder<double, Cpu> enc(2, 4, 2, 2.0);
  gmap::test_nn::randomize(enc, 12);
  gmap::test_nn::expect_gradients_match(enc, random_matrix(5, 4, 13), fwd, 14);
  Md pos = random_matrix(5, 4, 15);
  auto fp = [&](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, pos, c); };
  gmap::test_nn::expect_gradients_match(enc, random_matrix(5, 4, 13), fp, 14);
  // dpos by central differences.
  const Md x = random_matrix(5, 4, 13);
  const Md r = random_matrix(5, 4, 16);
  nn::TransformerEncoder<double, Cpu>::Cache c;
  enc.forward(x, pos, c);
  enc.backward(r, c);
  const Md dpos = c.dpos;
  auto loss = [&] {
    nn::TransformerEncoder<double, Cpu>::Cache cc;
    return enc.forward(x, pos, cc).cwiseProduct(r).sum();
  };
  const Md num = gmap::testing::central_diff_gradient(loss, pos);
  auto res = gmap::testing::allclose(dpos, num, gmap::tol<double>::eps_12() * 10,
                                     100 * gmap::tol<double>::eps_12());
  EXPECT_TRUE(res.ok) << res.report;
}

TEST(TransformerEncoder, NamesLoadAndErrors) {
  nn::TransformerEncoder<float> enc(3, 8, 2);
  // train() sets every block's mode; in training mode each block's forward keeps P.
  EXPECT_FALSE(enc.training());
  enc.train();
  EXPECT_TRUE(enc.training());
  nn::TransformerEncoder<float>::Cache tc;
  enc.forward(random_matrix<float>(6, 8, 40), tc);
#if defined(GMAP_HAS_SGEMM_AVX512)
  for (const auto& b : tc.blocks) EXPECT_TRUE(b.attn.p_kept);
#endif
  enc.train(false);
  EXPECT_FALSE(enc.training());
  enc.forward(random_matrix<float>(6, 8, 40), tc);
  for (const auto& b : tc.blocks) EXPECT_FALSE(b.attn.p_kept);
  auto p = enc.parameters();
  EXPECT_EQ(p.size(), 3u * 12 + 2);
  EXPECT_EQ(p[0].name, "blocks.0.norm1.weight");
  EXPECT_EQ(p[12].name, "blocks.1.norm1.weight");
  EXPECT_EQ(p.back().name, "norm.bias");
  gmap::io::TensorMap w;
  for (auto& q : p) w["enc." + q.name] = gmap::io::Tensor::from_matrix(q.value, q.shape);
  w.erase("enc.blocks.2.mlp.fc2.bias");
  try {
    enc.load(w, "enc.");
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("enc.blocks.2.mlp.fc2.bias"), std::string::npos)
        << e.what();
  }
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  expect_error([] { nn::TransformerEncoder<float>(0, 8, 2); }, "TransformerEncoder",
               "depth must be >= 1, got 0");
  expect_error([] { nn::TransformerBlock<float>(8, 2, 0.0); }, "TransformerBlock",
               "mlp_ratio must give a hidden width >= 1, got 0");
  nn::TransformerEncoder<float>::Cache c;
  expect_error([&] { enc.backward(Mf::Zero(2, 8), c); }, "TransformerEncoder::backward",
               "call forward with this cache first");
  expect_error([&] { enc.forward(Mf::Zero(2, 8), Mf::Zero(3, 8), c); },
               "TransformerEncoder::forward", "pos is 3x8, expected the shape of x 2x8");
  expect_error([&] { enc.forward(Mf::Zero(2, 8), Mf::Zero(2, 7), c); },
               "TransformerEncoder::forward", "pos is 2x7, expected the shape of x 2x8");
}

TEST(TransformerBlock, BackwardChecksDyAndCallOrder) {
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  nn::TransformerBlock<float> block(8, 2);
  gmap::test_nn::randomize(block, 41);
  nn::TransformerBlock<float>::Cache c;
  expect_error([&] { block.backward(Mf::Zero(6, 8), c); }, "TransformerBlock::backward",
               "dy is 6x8, expected 0x0; call forward with this cache first");
  block.forward(random_matrix<float>(6, 8, 42), c, 2);
  expect_error([&] { block.backward(Mf::Zero(6, 7), c); }, "TransformerBlock::backward",
               "dy is 6x7, expected 6x8");
  expect_error([&] { block.backward(Mf::Zero(5, 8), c); }, "TransformerBlock::backward",
               "dy is 5x8, expected 6x8");
  EXPECT_EQ(block.backward(Mf::Ones(6, 8), c).rows(), 6);
}
