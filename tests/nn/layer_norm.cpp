#include "gmap/nn/layer_norm.hpp"

#include <gtest/gtest.h>

#include "error_check.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::LayerNorm<float, Cpu>;
template class gmap::nn::LayerNorm<double, Reference>;

namespace {
auto fwd = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c); };
}  // namespace

TEST(LayerNorm, GradientCheckReferenceAndCpu) {
  nn::LayerNorm<double, Reference> ref(6);
  nn::LayerNorm<double, Cpu> cpu(6);
  gmap::test_nn::randomize(ref, 1);
  gmap::test_nn::copy_parameters(cpu, ref);
  gmap::test_nn::expect_gradients_match(ref, random_matrix(5, 6, 2), fwd, 3);
  gmap::test_nn::expect_gradients_match(cpu, random_matrix(5, 6, 2), fwd, 3);
}

TEST(LayerNorm, ForwardMatchesPlainFormula) {
  nn::LayerNorm<double> ln(7, 1e-6);
  gmap::test_nn::randomize(ln, 4);
  const Md x = random_matrix(4, 7, 5, -3, 3);
  nn::LayerNorm<double>::Cache c;
  const Md y = ln.forward(x, c);
  for (int i = 0; i < 4; ++i) {
    double mean = 0, var = 0;
    for (int j = 0; j < 7; ++j) mean += x(i, j) / 7;
    for (int j = 0; j < 7; ++j) var += (x(i, j) - mean) * (x(i, j) - mean) / 7;
    for (int j = 0; j < 7; ++j)
      EXPECT_NEAR(y(i, j),
                  (x(i, j) - mean) / std::sqrt(var + 1e-6) * ln.weight()(0, j) + ln.bias()(0, j),
                  16 * gmap::tol<double>::eps());
  }
}

TEST(LayerNorm, CpuMatchesReferenceAndFloatMatchesDouble) {
  nn::LayerNorm<float, Reference> ref(64);
  nn::LayerNorm<float, Cpu> cpu(64);
  nn::LayerNorm<double, Cpu> dbl(64);
  gmap::test_nn::randomize(dbl, 6);
  gmap::test_nn::copy_parameters(ref, dbl);
  gmap::test_nn::copy_parameters(cpu, dbl);
  const Md x = random_matrix(100, 64, 7);
  const double tol = gmap::tol<float>::eps_12();  // 64-term float reductions
  gmap::test_nn::expect_same_results(cpu, ref, x, fwd, fwd, tol, tol, 8);
  gmap::test_nn::expect_same_results(cpu, dbl, x, fwd, fwd, tol, tol, 8);
}

// float on Cpu (with AVX-512: one pass per block of rows, dγ and dβ summed per block) against
// double: fewer rows than blocks, a width that is no multiple of 16, and ViT-S's 384; then
// backward_add against the double residual + backward.
TEST(LayerNorm, FloatCpuBackwardMatchesDoubleOnRaggedShapes) {
  using Mf = gmap::RowMatrix<float>;
  for (auto [n, c] : {std::pair<Eigen::Index, Eigen::Index>{3, 37}, {101, 37}, {513, 384}}) {
    nn::LayerNorm<float, Cpu> cpu(c);
    nn::LayerNorm<double, Cpu> dbl(c);
    gmap::test_nn::randomize(dbl, 41);
    gmap::test_nn::copy_parameters(cpu, dbl);
    const Md x = random_matrix(n, c, 42, -2, 2);
    const double tol = 4 * gmap::tol<float>::eps_12();  // c-term float reductions, ÷σ
    gmap::test_nn::expect_same_results(cpu, dbl, x, fwd, fwd, tol, tol, 43);
    const Md dy = random_matrix(n, c, 44), r = random_matrix(n, c, 45);
    nn::LayerNorm<float, Cpu>::Cache cf;
    nn::LayerNorm<double, Cpu>::Cache cd;
    cpu.forward(Mf(x.cast<float>()), cf);
    dbl.forward(x, cd);
    cpu.zero_grad();
    dbl.zero_grad();
    Mf out;
    cpu.backward_add(Mf(dy.cast<float>()), cf, Mf(r.cast<float>()), out);
    const Md expect = r + dbl.backward(dy, cd);
    auto ok = gmap::testing::allclose(out, expect, tol, tol);
    EXPECT_TRUE(ok.ok) << "n=" << n << " c=" << c << " " << ok.report;
    ok = gmap::testing::allclose(cpu.weight_grad(), dbl.weight_grad(), tol * std::sqrt(double(n)),
                                 tol);
    EXPECT_TRUE(ok.ok) << "dgamma n=" << n << " " << ok.report;
    ok = gmap::testing::allclose(cpu.bias_grad(), dbl.bias_grad(), tol * std::sqrt(double(n)), tol);
    EXPECT_TRUE(ok.ok) << "dbeta n=" << n << " " << ok.report;
  }
}

// backward_add (the pre-norm block's residual gradient in the same pass): residual + backward,
// the same parameter gradients, the cache's dx untouched, errors for a bad residual.
TEST(LayerNorm, BackwardAddIsResidualPlusBackward) {
  nn::LayerNorm<double, Cpu> ln(24);
  gmap::test_nn::randomize(ln, 31);
  const Md x = random_matrix(37, 24, 32), dy = random_matrix(37, 24, 33);
  const Md r = random_matrix(37, 24, 34);
  nn::LayerNorm<double, Cpu>::Cache c;
  ln.forward(x, c);
  ln.zero_grad();
  const Md dx = ln.backward(dy, c);
  const Md dgamma = ln.weight_grad(), dbeta = ln.bias_grad();
  ln.zero_grad();
  c.dx.setConstant(7.0);
  Md out;
  EXPECT_EQ(&ln.backward_add(dy, c, r, out), &out);
  const Md expect = r + dx;
  auto ok = gmap::testing::allclose(out, expect, 4 * gmap::tol<double>::eps(), 0);
  EXPECT_TRUE(ok.ok) << ok.report;
  EXPECT_TRUE(gmap::testing::allclose(ln.weight_grad(), dgamma, 0, 0).ok);
  EXPECT_TRUE(gmap::testing::allclose(ln.bias_grad(), dbeta, 0, 0).ok);
  EXPECT_EQ(c.dx.maxCoeff(), 7.0);
  EXPECT_EQ(c.dx.minCoeff(), 7.0);
  gmap::test::expect_error([&] { ln.backward_add(dy, c, Md(37, 23), out); },
                           "LayerNorm::backward_add",
                           "residual is 37x23, expected 37x24 and another matrix than out");
  gmap::test::expect_error([&] { ln.backward_add(dy, c, out, out); }, "LayerNorm::backward_add",
                           "residual is 37x24, expected 37x24 and another matrix than out");
  gmap::test::expect_error([&] { ln.backward_add(Md(36, 24), c, r, out); },
                           "LayerNorm::backward_add",
                           "dy is 36x24, expected 37x24; call forward with this cache first");
}

TEST(LayerNorm, LoadAndErrors) {
  nn::LayerNorm<float> ln(3);
  gmap::io::TensorMap w;
  w["norm.weight"] = gmap::io::Tensor::from_matrix(Md::Constant(1, 3, 2.0), {3});
  try {
    ln.load(w, "norm.");
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("norm.bias"), std::string::npos) << e.what();
  }
  w["norm.bias"] = gmap::io::Tensor::from_matrix(Md::Constant(1, 4, 1.0), {4});
  try {
    ln.load(w, "norm.");
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("(4,)"), std::string::npos) << e.what();
  }
  w["norm.bias"] = gmap::io::Tensor::from_matrix(Md::Constant(1, 3, 1.0), {3});
  ln.load(w, "norm.");
  EXPECT_EQ(ln.weight()(0, 2), 2.0f);
  auto p = ln.parameters();
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].name, "norm.weight");
  EXPECT_EQ(p[1].name, "norm.bias");
  w["norm.weight"] = gmap::io::Tensor::from_matrix(Md::Constant(1, 2, 2.0), {3});
  gmap::test::expect_error<gmap::runtime_error>([&] { ln.load(w, "norm."); }, "LayerNorm::load",
                                                "tensor 'norm.weight' holds 2 values but its "
                                                "shape needs 3");
  using gmap::test::expect_error;
  expect_error([] { nn::LayerNorm<float>(0); }, "LayerNorm",
               "need channels >= 1 and eps > 0, got 0 and ");
  expect_error([] { nn::LayerNorm<float>(3, 0.0); }, "LayerNorm",
               "need channels >= 1 and eps > 0, got 3 and 0");
  nn::LayerNorm<float>::Cache c;
  expect_error([&] { ln.forward(gmap::RowMatrix<float>::Zero(2, 4), c); }, "LayerNorm::forward",
               "input has 4 columns, expected 3");
  expect_error([&] { ln.backward(gmap::RowMatrix<float>::Zero(2, 3), c); }, "LayerNorm::backward",
               "dy is 2x3, expected 0x3; call forward with this cache first");
}
