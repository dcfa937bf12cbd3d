// Tests of gmap/loss/classification.hpp: binary cross-entropy and softmax cross-entropy on logits
// against the textbook formulas in long double, central differences in double, float against
// double, the accumulator convention and the errors. (libtorch parity: torch_parity.cpp.)
#include "gmap/loss/classification.hpp"

#include <cmath>

#include "loss_check.hpp"

namespace {

using namespace gmap::test_loss;  // uniform, Md, expect_gradient, expect_error
namespace loss = gmap::loss;

template <class T>
class Classification : public ::testing::Test {};
TYPED_TEST_SUITE(Classification, gmap::test_loss::Scalars);

// −[t log σ(z) + (1 − t) log(1 − σ(z))] with σ and the logs in long double (moderate z only).
long double bce_naive(long double z, long double t) {
  const long double s = 1.0L / (1.0L + std::exp(-z));
  return -(t * std::log(s) + (1.0L - t) * std::log(1.0L - s));
}

TYPED_TEST(Classification, BinaryCrossEntropyMatchesTheTextbookFormula) {
  using S = TypeParam;
  const Md z = uniform(40, 1, 1, -6, 6), t = uniform(40, 1, 2, 0, 1);
  long double ref = 0;
  for (int i = 0; i < 40; ++i) ref += bce_naive(z(i, 0), t(i, 0));
  ref /= 40;
  const S got = loss::binary_cross_entropy_with_logits(z.cast<S>().eval(), t.cast<S>().eval());
  // float: inputs rounded to float (relative eps) and 40 terms summed: 8·eps_12 is ample.
  EXPECT_NEAR(double(got), double(ref), 8 * gmap::tol<S>::eps_12() * double(ref));
}

TYPED_TEST(Classification, BinaryCrossEntropyDoesNotOverflowOnLargeLogits) {
  using S = TypeParam;
  gmap::RowMatrix<S> z(4, 1), t(4, 1);
  z << S(200), S(-200), S(90), S(-90);
  t << S(0), S(1), S(1), S(0);
  // Loss of a confident wrong answer is |z| (log σ(−200) = −200 − log(1 + e⁻²⁰⁰)); right ones ~0.
  const S got = loss::binary_cross_entropy_with_logits(z, t);
  EXPECT_NEAR(double(got), 400.0 / 4, 1e-4);
  gmap::RowMatrix<S> dz;
  loss::binary_cross_entropy_with_logits_backward(z, t, S(1), dz);
  EXPECT_NEAR(double(dz(0, 0)), 0.25, 1e-6);  // (σ(200) − 0)/4
  EXPECT_NEAR(double(dz(1, 0)), -0.25, 1e-6);
  EXPECT_NEAR(double(dz(2, 0)), 0.0, 1e-6);
  EXPECT_TRUE(dz.allFinite());
}

TEST(Classification, BinaryCrossEntropyGradientMatchesCentralDifferences) {
  Md z = uniform(17, 1, 3, -4, 4);
  const Md t = uniform(17, 1, 4, 0, 1);
  Md dz;
  loss::binary_cross_entropy_with_logits_backward(z, t, 1.7, dz);
  expect_gradient([&] { return 1.7 * loss::binary_cross_entropy_with_logits(z, t); }, z, dz, "dz");
}

TEST(Classification, BackwardAccumulatesIntoTheCallersGradient) {
  const Md z = uniform(5, 1, 5), t = uniform(5, 1, 6, 0, 1);
  Md once, twice = Md::Constant(5, 1, 0.5);
  loss::binary_cross_entropy_with_logits_backward(z, t, 1.0, once);
  loss::binary_cross_entropy_with_logits_backward(z, t, 1.0, twice);
  EXPECT_TRUE(gmap::testing::allclose(twice, (once.array() + 0.5).matrix(), 1e-15, 0).ok);
  Md wrong(4, 1);
  expect_error([&] { loss::binary_cross_entropy_with_logits_backward(z, t, 1.0, wrong); },
               "binary_cross_entropy_with_logits_backward", "dz is 4x1");
}

// log Σ exp(z_ik) − z_{i,y_i} in long double, over labelled rows.
long double ce_naive(const Md& z, const Eigen::VectorXi& y) {
  long double s = 0;
  int m = 0;
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    if (y(i) < 0) continue;
    long double e = 0;
    for (Eigen::Index k = 0; k < z.cols(); ++k) e += std::exp((long double)z(i, k));
    s += std::log(e) - z(i, y(i));
    ++m;
  }
  return s / m;
}

Eigen::VectorXi labels(Eigen::Index n, int k, unsigned seed, bool with_ignored) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(with_ignored ? -1 : 0, k - 1);
  Eigen::VectorXi y(n);
  for (Eigen::Index i = 0; i < n; ++i) y(i) = u(rng);
  return y;
}

TYPED_TEST(Classification, CrossEntropyMatchesTheTextbookFormulaAndIgnoresNegativeLabels) {
  using S = TypeParam;
  const Md z = uniform(50, 7, 7, -5, 5);
  const Eigen::VectorXi y = labels(50, 7, 8, true);
  ASSERT_GT((y.array() < 0).count(), 0);
  const long double ref = ce_naive(z, y);
  const S got = loss::cross_entropy(z.cast<S>().eval(), y);
  EXPECT_NEAR(double(got), double(ref), 8 * gmap::tol<S>::eps_12() * double(ref));
  // Large logits: the row maximum is subtracted, so nothing overflows.
  const S big = loss::cross_entropy((z.array() + 1000).matrix().cast<S>().eval(), y);
  EXPECT_NEAR(double(big), double(ref), 1e-4 * double(ref) + (sizeof(S) == 4 ? 1e-2 : 0));
}

TEST(Classification, CrossEntropyGradientMatchesCentralDifferences) {
  Md z = uniform(13, 5, 9, -3, 3);
  const Eigen::VectorXi y = labels(13, 5, 10, true);
  Md dz;
  loss::cross_entropy_backward(z, y, 0.8, dz);
  expect_gradient([&] { return 0.8 * loss::cross_entropy(z, y); }, z, dz, "dz");
  for (Eigen::Index i = 0; i < 13; ++i) {
    if (y(i) < 0) {
      EXPECT_EQ(dz.row(i).norm(), 0.0) << "ignored row " << i;
    }
  }
}

TYPED_TEST(Classification, FloatMatchesDouble) {
  using S = TypeParam;
  const Md z = uniform(30, 4, 11, -4, 4);
  const Eigen::VectorXi y = labels(30, 4, 12, false);
  Md gd;
  gmap::RowMatrix<S> gs;
  loss::cross_entropy_backward(z, y, 1.0, gd);
  loss::cross_entropy_backward(z.cast<S>().eval(), y, S(1), gs);
  EXPECT_TRUE(gmap::testing::allclose(gs.template cast<double>().eval(), gd,
                                      4 * gmap::tol<S>::eps(), 8 * gmap::tol<S>::eps())
                  .ok);
}

TEST(Classification, AllIgnoredGivesZeroLossAndGradient) {
  const Md z = uniform(3, 2, 13);
  const Eigen::VectorXi y = Eigen::VectorXi::Constant(3, -1);
  EXPECT_EQ(loss::cross_entropy(z, y), 0.0);
  Md dz;
  loss::cross_entropy_backward(z, y, 1.0, dz);
  EXPECT_EQ(dz.norm(), 0.0);
}

TEST(Classification, BadInputGetsClearErrors) {
  const Md z = uniform(3, 4, 14);
  Eigen::VectorXi y(3);
  y << 0, 4, 1;
  expect_error([&] { loss::cross_entropy(z, y); }, "cross_entropy", "labels must be < K");
  expect_error([&] { loss::cross_entropy(z, Eigen::VectorXi::Zero(2)); }, "cross_entropy",
               "2 labels for 3 rows");
  Md nan = z;
  nan(1, 2) = std::nan("");
  expect_error([&] { loss::cross_entropy(nan, Eigen::VectorXi::Zero(3)); }, "cross_entropy",
               "finite");
  expect_error([&] { loss::binary_cross_entropy_with_logits(z.col(0), Md::Constant(3, 1, 1.5)); },
               "binary_cross_entropy_with_logits", "[0, 1]");
  expect_error([&] { loss::binary_cross_entropy_with_logits(z, Md::Zero(3, 4)); },
               "binary_cross_entropy_with_logits", "z is 3x4, expected 3x1");
  expect_error([&] { loss::binary_cross_entropy_with_logits(Md(0, 1), Md(0, 1)); },
               "binary_cross_entropy_with_logits", "at least one row");
}

// The checks the forward tests above do not reach: an empty batch for the BCE backward, logits
// without classes, and every check of cross_entropy_backward (it shares the forward's checks
// but reports under its own name) plus its gradient shape.
TEST(Classification, EmptyInputsAndCrossEntropyBackwardErrors) {
  Md dz;
  expect_error(
      [&] { loss::binary_cross_entropy_with_logits_backward(Md(0, 1), Md(0, 1), 1.0, dz); },
      "binary_cross_entropy_with_logits_backward", "no logits; pass at least one row");
  const Eigen::VectorXi y0 = Eigen::VectorXi::Zero(3);
  expect_error([&] { loss::cross_entropy(Md(3, 0), y0); }, "cross_entropy",
               "z has no columns; pass K ≥ 1 classes");
  expect_error([&] { loss::cross_entropy_backward(Md(3, 0), y0, 1.0, dz); },
               "cross_entropy_backward", "z has no columns; pass K ≥ 1 classes");
  const Md z = uniform(3, 4, 15);
  expect_error([&] { loss::cross_entropy_backward(z, Eigen::VectorXi::Zero(2), 1.0, dz); },
               "cross_entropy_backward", "y has 2 labels for 3 rows of logits");
  Eigen::VectorXi y(3);
  y << 0, 4, 1;
  expect_error([&] { loss::cross_entropy_backward(z, y, 1.0, dz); }, "cross_entropy_backward",
               "y(1) = 4 but there are only 4 classes");
  Md nan = z;
  nan(2, 3) = std::nan("");
  expect_error([&] { loss::cross_entropy_backward(nan, y0, 1.0, dz); }, "cross_entropy_backward",
               "z(2, 3) is nan; losses need finite inputs");
  Md wrong(3, 3);
  expect_error([&] { loss::cross_entropy_backward(z, y0, 1.0, wrong); }, "cross_entropy_backward",
               "dz is 3x3, expected 3x4; pass an empty matrix or one of the input's shape");
  EXPECT_EQ(dz.size(), 0);  // every refusal came before the accumulator was touched
}

}  // namespace
