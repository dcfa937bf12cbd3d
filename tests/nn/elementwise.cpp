// ReLU, GELU, Softmax and Dropout (the parameter-free elementwise/row-wise layers).
#include <gtest/gtest.h>

#include <cmath>

#include "error_check.hpp"
#include "gmap/nn/dropout.hpp"
#include "gmap/nn/gelu.hpp"
#include "gmap/nn/relu.hpp"
#include "gmap/nn/softmax.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::backend::Cpu;
using gmap::backend::Reference;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

template class gmap::nn::ReLU<float, Cpu>;
template class gmap::nn::ReLU<double, Reference>;
template class gmap::nn::GELU<float, Cpu>;
template class gmap::nn::GELU<double, Reference>;
template class gmap::nn::Softmax<float, Cpu>;
template class gmap::nn::Softmax<double, Reference>;
template class gmap::nn::Dropout<float, Cpu>;
template class gmap::nn::Dropout<double, Reference>;

namespace {
auto fwd = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c); };
}  // namespace

TEST(ReLU, ForwardAndGradientCheck) {
  nn::ReLU<double, Reference> ref;
  nn::ReLU<double, Cpu> cpu;
  const Md x = random_matrix(6, 5, 1);
  nn::ReLU<double>::Cache c;
  const Md y = cpu.forward(x, c);
  for (int i = 0; i < x.size(); ++i) EXPECT_EQ(y.data()[i], x.data()[i] > 0 ? x.data()[i] : 0.0);
  gmap::test_nn::expect_gradients_match(ref, x, fwd, 2);
  gmap::test_nn::expect_gradients_match(cpu, x, fwd, 2);
  EXPECT_TRUE(cpu.parameters().empty());
  gmap::test::expect_error([&] { cpu.backward(Md::Zero(2, 2), c); }, "ReLU::backward",
                           "dy is 2x2, expected 6x5");
}

TEST(GELU, ForwardMatchesErfFormulaInFloatAndDouble) {
  const Md x = random_matrix(8, 33, 3, -5, 5);
  nn::GELU<double> gd;
  nn::GELU<double>::Cache cd;
  const Md yd = gd.forward(x, cd);
  nn::GELU<float> gf;
  nn::GELU<float>::Cache cf;
  const Md yf = gf.forward(x.cast<float>(), cf).cast<double>();
  for (int i = 0; i < x.size(); ++i) {
    const double v = x.data()[i];
    const double expect = 0.5 * v * (1 + std::erf(v / std::sqrt(2.0)));
    EXPECT_NEAR(yd.data()[i], expect, 8 * gmap::tol<double>::eps() * (1 + std::abs(v)));
    // Eigen's float erf is a polynomial approximation: a few float ulps.
    EXPECT_NEAR(yf.data()[i], expect, gmap::tol<float>::eps_34() * (1 + std::abs(v)));
  }
}

TEST(GELU, GradientCheckAndBackendParity) {
  nn::GELU<double, Reference> ref;
  nn::GELU<double, Cpu> cpu;
  gmap::test_nn::expect_gradients_match(ref, random_matrix(5, 7, 4, -3, 3), fwd, 5);
  gmap::test_nn::expect_gradients_match(cpu, random_matrix(5, 7, 4, -3, 3), fwd, 5);
  nn::GELU<float, Reference> rf;
  nn::GELU<float, Cpu> cf;
  const double tol = gmap::tol<float>::eps_34();
  gmap::test_nn::expect_same_results(cf, rf, random_matrix(64, 40, 6, -4, 4), fwd, fwd, tol, tol,
                                     7);
}

TEST(GELU, BackwardChecksTheShapeOfDy) {
  nn::GELU<double> gelu;
  nn::GELU<double>::Cache c;
  gmap::test::expect_error([&] { gelu.backward(Md::Zero(3, 2), c); }, "GELU::backward",
                           "dy is 3x2, expected 0x0");  // before any forward
  gelu.forward(random_matrix(3, 4, 5), c);
  gmap::test::expect_error([&] { gelu.backward(Md::Zero(3, 2), c); }, "GELU::backward",
                           "dy is 3x2, expected 3x4");
  gmap::test::expect_error([&] { gelu.backward(Md::Zero(2, 4), c); }, "GELU::backward",
                           "dy is 2x4, expected 3x4");
  EXPECT_EQ(gelu.backward(Md::Zero(3, 4), c).cols(), 4);
}

TEST(Softmax, RowsSumToOneStableAndGradientCheck) {
  nn::Softmax<double> sm;
  nn::Softmax<double>::Cache c;
  Md x = random_matrix(4, 6, 8, -3, 3);
  x.row(3).array() += 1000;  // exp(1000) overflows without the max subtraction
  const Md y = sm.forward(x, c);
  EXPECT_TRUE(y.allFinite());
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(y.row(i).sum(), 1.0, 8 * gmap::tol<double>::eps());
    double z = 0;
    const double mx = x.row(i).maxCoeff();
    for (int j = 0; j < 6; ++j) z += std::exp(x(i, j) - mx);
    for (int j = 0; j < 6; ++j)
      EXPECT_NEAR(y(i, j), std::exp(x(i, j) - mx) / z, 8 * gmap::tol<double>::eps());
  }
  nn::Softmax<double, Reference> ref;
  gmap::test_nn::expect_gradients_match(ref, random_matrix(4, 6, 9), fwd, 10);
  gmap::test_nn::expect_gradients_match(sm, random_matrix(4, 6, 9), fwd, 10);
  gmap::test::expect_error([&] { sm.forward(Md(3, 0), c); }, "Softmax::forward",
                           "input has no columns");
  sm.forward(random_matrix(4, 6, 9), c);
  gmap::test::expect_error([&] { sm.backward(Md::Zero(4, 5), c); }, "Softmax::backward",
                           "dy is 4x5, expected 4x6");
  gmap::test::expect_error([&] { sm.backward(Md::Zero(3, 6), c); }, "Softmax::backward",
                           "dy is 3x6, expected 4x6");
}

TEST(Dropout, EvalIsIdentityTrainIsSeededAndScaled) {
  const Md x = random_matrix(40, 50, 11);
  nn::Dropout<double> d(0.25, 42);
  nn::Dropout<double>::Cache c;
  EXPECT_EQ(d.forward(x, c), x);
  d.train(true);
  const Md y1 = d.forward(x, c);
  d.seed(42);
  const Md y2 = d.forward(x, c);
  EXPECT_EQ(y1, y2);  // same seed, same mask
  const Md y3 = d.forward(x, c);
  EXPECT_NE(y1, y3);
  int kept = 0;
  for (int i = 0; i < x.size(); ++i) {
    if (y1.data()[i] != 0) {
      ++kept;
      EXPECT_NEAR(y1.data()[i], x.data()[i] / 0.75, 4 * gmap::tol<double>::eps());
    }
  }
  // 2000 Bernoulli(0.75) draws: mean 1500, sd ≈ 19.4; 5 sd.
  EXPECT_NEAR(kept, 1500, 100);
  auto seeded = [](auto& l, const auto& xx, auto& cc) -> const auto& {
    l.seed(7);
    return l.forward(xx, cc);
  };
  gmap::test_nn::expect_gradients_match(d, random_matrix(5, 6, 12), seeded, 13);
  gmap::test::expect_error([] { nn::Dropout<float>(1.0); }, "Dropout",
                           "p must be in [0, 1), got 1");
  gmap::test::expect_error([] { nn::Dropout<float>(-0.1); }, "Dropout",
                           "p must be in [0, 1), got -0.1");
  gmap::test::expect_error([&] { d.backward(Md::Zero(1, 1), c); }, "Dropout::backward",
                           "dy is 1x1, expected 40x50");
}
