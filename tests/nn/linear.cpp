#include "gmap/nn/linear.hpp"

#include <gtest/gtest.h>

#include "error_check.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::Linear<float, Cpu>;
template class gmap::nn::Linear<double, Reference>;

namespace {
auto fwd = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c); };
}  // namespace

TEST(Linear, GradientCheckReferenceAndCpu) {
  for (bool bias : {true, false}) {
    nn::Linear<double, Reference> ref(5, 4, bias);
    nn::Linear<double, Cpu> cpu(5, 4, bias);
    gmap::test_nn::randomize(ref, 1);
    gmap::test_nn::copy_parameters(cpu, ref);
    gmap::test_nn::expect_gradients_match(ref, random_matrix(7, 5, 2), fwd, 3);
    gmap::test_nn::expect_gradients_match(cpu, random_matrix(7, 5, 2), fwd, 3);
  }
}

TEST(Linear, ForwardMatchesPlainLoops) {
  nn::Linear<double> lin(6, 3);
  gmap::test_nn::randomize(lin, 4);
  const Md x = random_matrix(5, 6, 5);
  nn::Linear<double>::Cache c;
  const Md y = lin.forward(x, c);
  for (int i = 0; i < 5; ++i)
    for (int o = 0; o < 3; ++o) {
      double acc = lin.bias()(0, o);
      for (int k = 0; k < 6; ++k) acc += x(i, k) * lin.weight()(o, k);
      EXPECT_NEAR(y(i, o), acc, 8 * gmap::tol<double>::eps());
    }
}

TEST(Linear, CpuMatchesReferenceAndFloatMatchesDouble) {
  // Large enough (m·n·k ≥ 2^21) that backend::Cpu splits the product over threads.
  nn::Linear<float, Reference> ref(128, 96);
  nn::Linear<float, Cpu> cpu(128, 96);
  nn::Linear<double, Cpu> dbl(128, 96);
  gmap::test_nn::randomize(dbl, 6);
  gmap::test_nn::copy_parameters(ref, dbl);
  gmap::test_nn::copy_parameters(cpu, dbl);
  const Md x = random_matrix(256, 128, 7);
  // 128-term float sums of O(0.5) products: a few hundred eps (eps_12 ≈ 3.5e-4 is ample).
  const double tol = gmap::tol<float>::eps_12();
  gmap::test_nn::expect_same_results(cpu, ref, x, fwd, fwd, tol, tol, 8);
  gmap::test_nn::expect_same_results(cpu, dbl, x, fwd, fwd, tol, tol, 8);
}

TEST(Linear, LoadsLinearAndConv1dShapesAndNamesParameters) {
  gmap::io::TensorMap w;
  const Md W = random_matrix(3, 2, 9), b = random_matrix(1, 3, 10);
  w["enc.0.weight"] = gmap::io::Tensor::from_matrix(W, {3, 2, 1});
  w["enc.0.bias"] = gmap::io::Tensor::from_matrix(b, {3});
  nn::Linear<double> lin(2, 3);
  lin.load(w, "enc.0.");
  EXPECT_EQ(lin.weight(), W);
  EXPECT_EQ(lin.bias(), b);
  auto p = lin.parameters();
  ASSERT_EQ(p.size(), 2u);
  EXPECT_EQ(p[0].name, "enc.0.weight");
  EXPECT_EQ(p[0].shape, (std::vector<std::int64_t>{3, 2, 1}));
  EXPECT_EQ(p[1].name, "enc.0.bias");
  EXPECT_EQ(p[1].shape, (std::vector<std::int64_t>{3}));
  EXPECT_EQ(p[0].value(2, 1), W(2, 1));
  p[0].value(0, 0) = 42;  // the view aliases the layer's storage
  EXPECT_EQ(lin.weight()(0, 0), 42);

  w["enc.0.weight"] = gmap::io::Tensor::from_matrix(W, {3, 2});
  lin.load(w, "enc.0.");
  EXPECT_EQ(lin.parameters()[0].shape, (std::vector<std::int64_t>{3, 2}));
}

TEST(Linear, LoadErrorsNameTheTensorAndShapes) {
  nn::Linear<float> lin(2, 3);
  gmap::io::TensorMap w;
  w["fc.weight"] = gmap::io::Tensor::from_matrix(Md::Zero(3, 2), {3, 2});
  try {
    lin.load(w, "fc.");
    FAIL() << "missing bias not reported";
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("fc.bias"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("(3,)"), std::string::npos) << e.what();
  }
  w["fc.bias"] = gmap::io::Tensor::from_matrix(Md::Zero(1, 3), {3});
  w["fc.weight"] = gmap::io::Tensor::from_matrix(Md::Zero(2, 3), {2, 3});
  try {
    lin.load(w, "fc.");
    FAIL() << "mis-shaped weight not reported";
  } catch (const gmap::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("fc.weight"), std::string::npos) << m;
    EXPECT_NE(m.find("(2, 3)"), std::string::npos) << m;
    EXPECT_NE(m.find("(3, 2)"), std::string::npos) << m;
  }
  w["fc.weight"] = gmap::io::Tensor::from_matrix(Md::Zero(3, 2), {3, 2, 2});
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { lin.load(w, "fc."); }, "Linear::load",
      "tensor 'fc.weight' has shape (3, 2, 2), expected (3, 2) or (O, I, 1)");
  // A tensor whose shape is right but whose values are not prod(shape) (e.g. built by hand).
  w["fc.weight"] = gmap::io::Tensor::from_matrix(Md::Zero(1, 5), {3, 2});
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { lin.load(w, "fc."); }, "Linear::load",
      "tensor 'fc.weight' holds 5 values but its shape needs 6");
  w["fc.weight"] = gmap::io::Tensor::from_matrix(Md::Zero(3, 2), {3, 2});
  w["fc.bias"] = gmap::io::Tensor::from_matrix(Md::Zero(1, 4), {3});
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { lin.load(w, "fc."); }, "Linear::load",
      "tensor 'fc.bias' holds 4 values but its shape needs 3");
}

TEST(Linear, BadArgumentsThrow) {
  using gmap::test::expect_error;
  using Mf = gmap::RowMatrix<float>;
  expect_error([] { nn::Linear<float>(0, 3); }, "Linear", "sizes must be >= 1, got in=0 out=3");
  expect_error([] { nn::Linear<float>(2, -1); }, "Linear", "sizes must be >= 1, got in=2 out=-1");
  nn::Linear<float> lin(2, 3);
  nn::Linear<float>::Cache c;
  expect_error([&] { lin.forward(Mf::Zero(4, 3), c); }, "Linear::forward",
               "input has 3 columns, expected 2");
  expect_error([&] { lin.backward(Mf::Zero(4, 3), c); }, "Linear::backward",
               "dy is 4x3, expected 0x3; call forward with this cache first");
  lin.forward(Mf::Zero(4, 2), c);
  expect_error([&] { lin.backward(Mf::Zero(5, 3), c); }, "Linear::backward",
               "dy is 5x3, expected 4x3");
  expect_error([&] { lin.backward(Mf::Zero(4, 2), c); }, "Linear::backward",
               "dy is 4x2, expected 4x3");
  c.x = Mf::Zero(4, 5);  // forward_cached takes the input the caller placed in cache.x
  expect_error([&] { lin.forward_cached(c); }, "Linear::forward_cached",
               "cache.x has 5 columns, expected 2");
  c.x = Mf::Ones(4, 2);
  EXPECT_EQ(lin.forward_cached(c).rows(), 4);
}

TEST(Linear, SteadyStateReusesCacheBuffers) {
  nn::Linear<float> lin(8, 8);
  nn::Linear<float>::Cache c;
  const auto x = random_matrix<float>(16, 8, 11);
  lin.forward(x, c);
  lin.backward(x, c);
  const float* y = c.y.data();
  const float* dx = c.dx.data();
  lin.forward(x, c);
  lin.backward(x, c);
  EXPECT_EQ(c.y.data(), y);
  EXPECT_EQ(c.dx.data(), dx);
}
