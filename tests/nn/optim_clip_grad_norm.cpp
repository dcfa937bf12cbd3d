// Tests for gmap/nn/optim/clip_grad_norm.hpp against global norms computed plainly in long double.
#include "gmap/nn/optim/clip_grad_norm.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "error_check.hpp"
#include "gmap/core/tolerance.hpp"

template float gmap::nn::clip_grad_norm<float>(std::vector<gmap::nn::Parameter<float>>&, double,
                                               double, bool);
template double gmap::nn::clip_grad_norm<double>(std::vector<gmap::nn::Parameter<double>>&, double,
                                                 double, bool);

namespace {

template <class Scalar>
struct Blocks {
  std::vector<gmap::RowMatrix<Scalar>> values, grads;
  std::vector<gmap::nn::Parameter<Scalar>> params;
  explicit Blocks(std::uint64_t seed, double scale) {
    std::mt19937_64 rng(seed);
    std::normal_distribution<double> n(0.0, scale);
    const int shapes[][2] = {{3, 4}, {1, 7}, {2, 2}};
    values.resize(3);
    grads.resize(3);
    for (int k = 0; k < 3; ++k) {
      values[k].setZero(shapes[k][0], shapes[k][1]);
      grads[k].resize(shapes[k][0], shapes[k][1]);
      for (Eigen::Index i = 0; i < grads[k].size(); ++i) grads[k].data()[i] = Scalar(n(rng));
      params.push_back(
          {"p" + std::to_string(k),
           Eigen::Map<gmap::RowMatrix<Scalar>>(values[k].data(), shapes[k][0], shapes[k][1]),
           Eigen::Map<gmap::RowMatrix<Scalar>>(grads[k].data(), shapes[k][0], shapes[k][1]),
           {shapes[k][0], shapes[k][1]},
           true});
    }
  }
  long double norm(double p) const {
    long double s = 0, mx = 0;
    for (const auto& g : grads)
      for (Eigen::Index i = 0; i < g.size(); ++i) {
        const long double a = std::fabs((long double)g.data()[i]);
        s += std::pow(a, (long double)p);
        mx = std::max(mx, a);
      }
    return std::isinf(p) ? mx : std::pow(s, 1 / (long double)p);
  }
};

template <class T>
class ClipGradNormTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(ClipGradNormTest, Scalars);

TYPED_TEST(ClipGradNormTest, ReturnsTheGlobalNormAndClipsToMaxNorm) {
  using Scalar = TypeParam;
  const double rtol = 64 * gmap::tol<Scalar>::eps();
  for (double p : {2.0, 1.0, 3.0, double(INFINITY)}) {
    Blocks<Scalar> b(1, 1.0);
    const long double before = b.norm(p);
    const auto original = b.grads;
    const double max_norm = 0.5;
    const Scalar total = gmap::nn::clip_grad_norm(b.params, max_norm, p);
    EXPECT_NEAR(double(total), double(before), rtol * double(before)) << "p=" << p;
    // Every gradient scaled by the same coefficient max_norm / (total + 1e-6).
    const double coef = max_norm / (double(before) + 1e-6);
    for (std::size_t k = 0; k < b.grads.size(); ++k)
      for (Eigen::Index i = 0; i < b.grads[k].size(); ++i)
        EXPECT_NEAR(double(b.grads[k].data()[i]), coef * double(original[k].data()[i]),
                    rtol * std::abs(double(original[k].data()[i])) + gmap::tol<Scalar>::eps());
    EXPECT_NEAR(double(b.norm(p)), coef * double(before), rtol) << "p=" << p;
  }
}

TYPED_TEST(ClipGradNormTest, LeavesSmallGradientsAndBuffersAlone) {
  using Scalar = TypeParam;
  Blocks<Scalar> b(2, 0.01);
  const auto original = b.grads;
  const Scalar total = gmap::nn::clip_grad_norm(b.params, 10.0);
  EXPECT_NEAR(double(total), double(b.norm(2)), 64 * gmap::tol<Scalar>::eps());
  for (std::size_t k = 0; k < b.grads.size(); ++k) EXPECT_EQ(b.grads[k], original[k]);
  // A non-trainable parameter neither counts nor is scaled.
  Blocks<Scalar> c(3, 1.0);
  c.params[1].trainable = false;
  const auto frozen = c.grads[1];
  long double s = 0;
  for (int k : {0, 2}) s += (long double)c.grads[std::size_t(k)].squaredNorm();
  const Scalar t = gmap::nn::clip_grad_norm(c.params, 0.1);
  EXPECT_NEAR(double(t), double(std::sqrt(s)), 64 * gmap::tol<Scalar>::eps() * double(t));
  EXPECT_EQ(c.grads[1], frozen);
  std::vector<gmap::nn::Parameter<Scalar>> none;
  EXPECT_EQ(gmap::nn::clip_grad_norm(none, 1.0), Scalar(0));
}

TYPED_TEST(ClipGradNormTest, ErrorPaths) {
  using Scalar = TypeParam;
  Blocks<Scalar> b(4, 1.0);
  using gmap::test::expect_error;
  expect_error([&] { gmap::nn::clip_grad_norm(b.params, -1.0); }, "clip_grad_norm",
               "max_norm = -1 must be >= 0");
  expect_error([&] { gmap::nn::clip_grad_norm(b.params, NAN); }, "clip_grad_norm", "must be >= 0");
  expect_error([&] { gmap::nn::clip_grad_norm(b.params, 1.0, 0.5); }, "clip_grad_norm",
               "norm_type = 0.5 must be >= 1 (or infinity for the max norm)");
  expect_error([&] { gmap::nn::clip_grad_norm(b.params, 1.0, NAN); }, "clip_grad_norm",
               "must be >= 1 (or infinity for the max norm)");
  b.grads[1](0, 3) = Scalar(NAN);
  const auto before = b.grads[0];
  try {
    gmap::nn::clip_grad_norm(b.params, 1.0, 2.0, /*error_if_nonfinite=*/true);
    FAIL();
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("[gmap] clip_grad_norm: the total gradient norm is"),
              std::string::npos);
  }
  EXPECT_EQ(b.grads[0], before);  // untouched when it throws
  // Without the flag NaN propagates as in PyTorch (the caller sees a NaN norm).
  EXPECT_TRUE(std::isnan(double(gmap::nn::clip_grad_norm(b.params, 1.0))));
}

}  // namespace
