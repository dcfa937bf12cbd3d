// Tests for gmap/nn/init.hpp: determinism under a seed, bounds, and the sample moments and
// distribution against the analytic truncated-normal / uniform / normal laws.
#include "gmap/nn/init.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "error_check.hpp"
#include "gmap/core/tolerance.hpp"

namespace {

double phi(double x) { return std::exp(-0.5 * x * x) / std::sqrt(2 * M_PI); }
double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

// Kolmogorov–Smirnov statistic of the samples against a CDF.
template <class Cdf>
double ks_statistic(std::vector<double> xs, Cdf cdf) {
  std::sort(xs.begin(), xs.end());
  double d = 0;
  const double n = double(xs.size());
  for (std::size_t i = 0; i < xs.size(); ++i) {
    const double f = cdf(xs[i]);
    d = std::max({d, std::abs(f - double(i) / n), std::abs(double(i + 1) / n - f)});
  }
  return d;
}

template <class Derived>
std::vector<double> values(const Eigen::DenseBase<Derived>& M) {
  std::vector<double> v;
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index j = 0; j < M.cols(); ++j) v.push_back(double(M(i, j)));
  return v;
}

// KS critical value at significance 1e-3: 1.95 / sqrt(n).
double ks_critical(std::size_t n) { return 1.95 / std::sqrt(double(n)); }

template <class T>
class InitTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(InitTest, Scalars);

TEST(Init, NormalQuantileInvertsTheCdf) {
  for (double p :
       {1e-300, 1e-20, 1e-6, 0.01, 0.02425, 0.1, 0.3, 0.5, 0.7, 0.97575, 0.99, 0.999999}) {
    const double x = gmap::detail::normal_quantile(p);
    // Relative error in p after one Halley refinement: ~1e-16 near the centre, limited by erfc in
    // the far tail.
    EXPECT_NEAR(Phi(x), p, 1e-12 * p) << p;
  }
  // The published 97.5 % point of the standard normal.
  EXPECT_NEAR(gmap::detail::normal_quantile(0.975), 1.959963984540054, 1e-14);
  EXPECT_EQ(gmap::detail::normal_quantile(0.5), 0.0);
}

TYPED_TEST(InitTest, TruncNormalMatchesTheTruncatedLaw) {
  using Scalar = TypeParam;
  struct Case {
    double mean, std, a, b;
  };
  for (Case c : {Case{0, 1, -2, 2}, Case{0.5, 0.02, -2, 2}, Case{1, 2, 0, 3}, Case{0, 1, 3, 5},
                 Case{0, 1, -6, -4}}) {
    gmap::RowMatrix<Scalar> W(200, 100);
    gmap::nn::trunc_normal(W, c.mean, c.std, c.a, c.b, /*seed=*/1234);
    const auto xs = values(W);
    const double al = (c.a - c.mean) / c.std, be = (c.b - c.mean) / c.std;
    const double Z = Phi(be) - Phi(al);
    // Analytic moments of the truncated normal.
    const double mean = c.mean + c.std * (phi(al) - phi(be)) / Z;
    const double var =
        c.std * c.std *
        (1 + (al * phi(al) - be * phi(be)) / Z - std::pow((phi(al) - phi(be)) / Z, 2));
    double m = 0, v = 0;
    for (double x : xs) m += x;
    m /= double(xs.size());
    for (double x : xs) v += (x - m) * (x - m);
    v /= double(xs.size() - 1);
    const double n = double(xs.size());
    EXPECT_NEAR(m, mean, 5 * std::sqrt(var / n)) << c.a << " " << c.b;  // 5 standard errors
    EXPECT_NEAR(v, var, 5 * var * std::sqrt(2.0 / n)) << c.a << " " << c.b;
    EXPECT_GE(*std::min_element(xs.begin(), xs.end()), c.a);
    EXPECT_LE(*std::max_element(xs.begin(), xs.end()), c.b);
    const double ks =
        ks_statistic(xs, [&](double x) { return (Phi((x - c.mean) / c.std) - Phi(al)) / Z; });
    // float rounding of the samples shifts the empirical CDF by < 1e-6: negligible here.
    EXPECT_LT(ks, ks_critical(xs.size())) << c.a << " " << c.b;
  }
}

TYPED_TEST(InitTest, SeedsAreReproducibleAndDistinct) {
  using Scalar = TypeParam;
  gmap::RowMatrix<Scalar> A(8, 9), B(8, 9), C(8, 9);
  gmap::nn::trunc_normal(A, 0, 0.02, -2, 2, 7);
  gmap::nn::trunc_normal(B, 0, 0.02, -2, 2, 7);
  gmap::nn::trunc_normal(C, 0, 0.02, -2, 2, 8);
  EXPECT_EQ(A, B);
  EXPECT_NE(A, C);
  gmap::nn::xavier_uniform(A, 9, 8, 1.0, 3);
  gmap::nn::xavier_uniform(B, 9, 8, 1.0, 3);
  EXPECT_EQ(A, B);
  gmap::nn::xavier_normal(A, 9, 8, 1.0, 3);
  gmap::nn::xavier_normal(B, 9, 8, 1.0, 3);
  EXPECT_EQ(A, B);
  // Row-major fill order: a column-major matrix gets the same values at the same (i, j).
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> D(8, 9);
  gmap::nn::xavier_normal(D, 9, 8, 1.0, 3);
  EXPECT_EQ(gmap::RowMatrix<Scalar>(D), A);
}

TYPED_TEST(InitTest, XavierUniformAndNormalLaws) {
  using Scalar = TypeParam;
  const double fan_in = 300, fan_out = 200, gain = std::sqrt(2.0);
  gmap::RowMatrix<Scalar> W(200, 300);
  gmap::nn::xavier_uniform(W, fan_in, fan_out, gain, 11);
  const double bound = gain * std::sqrt(6.0 / (fan_in + fan_out));
  auto xs = values(W);
  EXPECT_LE(*std::max_element(xs.begin(), xs.end()), bound);
  EXPECT_GE(*std::min_element(xs.begin(), xs.end()), -bound);
  EXPECT_LT(
      ks_statistic(xs, [&](double x) { return std::clamp((x + bound) / (2 * bound), 0.0, 1.0); }),
      ks_critical(xs.size()));
  gmap::nn::xavier_normal(W, fan_in, fan_out, gain, 12);
  const double sd = gain * std::sqrt(2.0 / (fan_in + fan_out));
  xs = values(W);
  EXPECT_LT(ks_statistic(xs, [&](double x) { return Phi(x / sd); }), ks_critical(xs.size()));
}

TYPED_TEST(InitTest, ParameterOverloadsUseThePyTorchFans) {
  using Scalar = TypeParam;
  // A Conv1d weight (out=6, in=4, k=1) held as 6×4, and a 1-D bias.
  gmap::RowMatrix<Scalar> w(6, 4), g(6, 4), b(1, 6), gb(1, 6);
  gmap::nn::Parameter<Scalar> pw{
      "conv.weight", {w.data(), 6, 4}, {g.data(), 6, 4}, {6, 4, 1}, true};
  gmap::nn::Parameter<Scalar> pb{"conv.bias", {b.data(), 1, 6}, {gb.data(), 1, 6}, {6}, true};
  gmap::nn::xavier_uniform(pw, 1.0, 5);
  gmap::RowMatrix<Scalar> expected(6, 4);
  gmap::nn::xavier_uniform(expected, /*fan_in=*/4, /*fan_out=*/6, 1.0, 5);
  EXPECT_EQ(w, expected);
  gmap::nn::xavier_normal(pw, 1.0, 5);
  gmap::nn::xavier_normal(expected, 4, 6, 1.0, 5);
  EXPECT_EQ(w, expected);
  const std::string rank =
      "fan in and fan out need a tensor of rank >= 2, got rank 1; pass fan_in and fan_out "
      "explicitly";
  gmap::test::expect_error([&] { gmap::nn::xavier_uniform(pb, 1.0, 5); }, "xavier_uniform", rank);
  gmap::test::expect_error([&] { gmap::nn::xavier_normal(pb, 1.0, 5); }, "xavier_normal", rank);
  gmap::nn::trunc_normal(pb, 0, 0.02, -0.01, 0.01, 9);
  EXPECT_LE(b.cwiseAbs().maxCoeff(), Scalar(0.01));
}

TYPED_TEST(InitTest, RejectsBadArguments) {
  using Scalar = TypeParam;
  gmap::RowMatrix<Scalar> W(2, 2);
  using gmap::test::expect_error;
  const std::string need = "need std > 0 and a < b, got mean=";
  expect_error([&] { gmap::nn::trunc_normal(W, 0, 0, -2, 2, 1); }, "trunc_normal",
               need + "0 std=0 a=-2 b=2");
  expect_error([&] { gmap::nn::trunc_normal(W, 0, -1, -2, 2, 1); }, "trunc_normal",
               need + "0 std=-1 a=-2 b=2");
  expect_error([&] { gmap::nn::trunc_normal(W, 0, 1, 2, 2, 1); }, "trunc_normal",
               need + "0 std=1 a=2 b=2");
  expect_error([&] { gmap::nn::trunc_normal(W, NAN, 1, -2, 2, 1); }, "trunc_normal", need);
  expect_error([&] { gmap::nn::trunc_normal(W, 0, INFINITY, -2, 2, 1); }, "trunc_normal", need);
  expect_error([&] { gmap::nn::trunc_normal(W, 0, 1, NAN, 2, 1); }, "trunc_normal", need);
  const std::string fans = "need fan_in, fan_out > 0 and gain >= 0, got fan_in=";
  expect_error([&] { gmap::nn::xavier_uniform(W, 0, 2, 1, 1); }, "xavier_uniform",
               fans + "0 fan_out=2 gain=1");
  expect_error([&] { gmap::nn::xavier_uniform(W, 2, 2, -1, 1); }, "xavier_uniform",
               fans + "2 fan_out=2 gain=-1");
  expect_error([&] { gmap::nn::xavier_uniform(W, 2, 2, INFINITY, 1); }, "xavier_uniform",
               fans + "2 fan_out=2 gain=inf");
  expect_error([&] { gmap::nn::xavier_normal(W, 2, -2, 1, 1); }, "xavier_normal",
               fans + "2 fan_out=-2 gain=1");
  try {
    gmap::nn::trunc_normal(W, 0, 1, 3, 1, 1);
    FAIL();
  } catch (const gmap::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("[gmap] trunc_normal: need std > 0 and a < b", 0), 0u);
  }
  // An interval deep in the tail still yields values inside it.
  gmap::nn::trunc_normal(W, 0, 1, 40, 41, 1);
  EXPECT_GE(W.minCoeff(), Scalar(40));
  EXPECT_LE(W.maxCoeff(), Scalar(41));
}

}  // namespace
