// Tests of gmap/loss/chamfer.hpp: exact values on constructed cases (a permuted copy, a small
// shift of well-separated points), the brute-force sum over all pairs written independently,
// gradients against central differences in double for both norms, float against double and the
// errors. (libtorch's cdist-based Chamfer: torch_parity.cpp.)
#include "gmap/loss/chamfer.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "loss_check.hpp"

namespace {

using namespace gmap::test_loss;  // uniform, Md, expect_gradient, expect_error
namespace loss = gmap::loss;
using loss::ChamferNorm;

template <class T>
class Chamfer : public ::testing::Test {};
TYPED_TEST_SUITE(Chamfer, gmap::test_loss::Scalars);

// Independent form: all pairwise distances of a group in a matrix, then row and column minima.
long double chamfer_matrix(const Md& P, int k, const Md& Q, int m, bool squared) {
  const int G = int(P.rows()) / k;
  long double total = 0;
  for (int g = 0; g < G; ++g) {
    Eigen::Matrix<long double, Eigen::Dynamic, Eigen::Dynamic> D(k, m);
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < m; ++j) {
        const long double d2 =
            (P.row(g * k + i) - Q.row(g * m + j)).cast<long double>().squaredNorm();
        D(i, j) = squared ? d2 : std::sqrt(d2);
      }
    total += D.rowwise().minCoeff().mean() + D.colwise().minCoeff().mean();
  }
  return total / G;
}

TYPED_TEST(Chamfer, MatchesTheDistanceMatrixForm) {
  using S = TypeParam;
  const Md P = uniform(5 * 12, 3, 1), Q = uniform(5 * 9, 3, 2);
  for (bool sq : {true, false}) {
    const double ref = double(chamfer_matrix(P, 12, Q, 9, sq));
    const S got = loss::chamfer_distance(P.cast<S>().eval(), 12, Q.cast<S>().eval(), 9,
                                         sq ? ChamferNorm::squared : ChamferNorm::euclidean);
    EXPECT_NEAR(double(got), ref, 16 * gmap::tol<S>::eps() * ref) << (sq ? "squared" : "euclidean");
  }
}

TYPED_TEST(Chamfer, PermutedCopyIsZeroAndASmallShiftCostsItsLength) {
  using S = TypeParam;
  // Points on a grid with spacing 1 in each of 3 groups; a shift of length 0.1 keeps every
  // nearest neighbour, so L = 2·0.1² (squared) or 2·0.1 (euclidean).
  Md P(3 * 8, 3);
  for (int g = 0; g < 3; ++g)
    for (int i = 0; i < 8; ++i) P.row(g * 8 + i) << (i & 1), (i >> 1 & 1) + 10 * g, (i >> 2);
  std::vector<int> perm(24);
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937 rng(3);
  for (int g = 0; g < 3; ++g) std::shuffle(perm.begin() + 8 * g, perm.begin() + 8 * g + 8, rng);
  Md Q(24, 3);
  for (int i = 0; i < 24; ++i) Q.row(i) = P.row(perm[i]);
  EXPECT_EQ(double(loss::chamfer_distance(P.cast<S>().eval(), 8, Q.cast<S>().eval(), 8)), 0.0);
  const Eigen::RowVector3d shift(0.06, 0.0, 0.08);
  const Md Qs = Q.rowwise() + shift;
  const S tol = 8 * gmap::tol<S>::eps();
  EXPECT_NEAR(double(loss::chamfer_distance(P.cast<S>().eval(), 8, Qs.cast<S>().eval(), 8)), 0.02,
              double(tol));
  EXPECT_NEAR(double(loss::chamfer_distance(P.cast<S>().eval(), 8, Qs.cast<S>().eval(), 8,
                                            ChamferNorm::euclidean)),
              0.2, double(tol));
}

TEST(Chamfer, GradientsMatchCentralDifferencesForBothNorms) {
  Md P = uniform(3 * 7, 3, 4);
  const Md Q = uniform(3 * 5, 3, 5);
  for (auto norm : {ChamferNorm::squared, ChamferNorm::euclidean}) {
    Md g;
    loss::chamfer_distance_backward(P, 7, Q, 5, norm, 0.7, g);
    expect_gradient([&] { return 0.7 * loss::chamfer_distance(P, 7, Q, 5, norm); }, P, g,
                    norm == ChamferNorm::squared ? "squared" : "euclidean");
  }
}

TEST(Chamfer, CoincidentPointsGiveAFiniteGradient) {
  const Md P = uniform(4, 3, 6);
  Md g;
  loss::chamfer_distance_backward(P, 4, P, 4, ChamferNorm::euclidean, 1.0, g);
  EXPECT_TRUE(g.allFinite());
  EXPECT_EQ(g.norm(), 0.0);
}

TYPED_TEST(Chamfer, FloatGradientMatchesDouble) {
  using S = TypeParam;
  const Md P = uniform(2 * 16, 3, 7), Q = uniform(2 * 16, 3, 8);
  Md gd;
  gmap::RowMatrix<S> gs;
  loss::chamfer_distance_backward(P, 16, Q, 16, ChamferNorm::squared, 1.0, gd);
  loss::chamfer_distance_backward(P.cast<S>().eval(), 16, Q.cast<S>().eval(), 16,
                                  ChamferNorm::squared, S(1), gs);
  EXPECT_TRUE(gmap::testing::allclose(gs.template cast<double>().eval(), gd,
                                      16 * gmap::tol<S>::eps(), 16 * gmap::tol<S>::eps())
                  .ok);
}

TEST(Chamfer, BadInputGetsClearErrors) {
  const Md P = uniform(12, 3, 9), Q = uniform(8, 3, 10);
  expect_error([&] { loss::chamfer_distance(P, 5, Q, 2); }, "chamfer_distance",
               "not a positive multiple of k = 5");
  expect_error([&] { loss::chamfer_distance(P, 4, Q, 3); }, "chamfer_distance",
               "Q has 8 rows for 3 groups of m = 3");
  expect_error([&] { loss::chamfer_distance(P, 0, Q, 2); }, "chamfer_distance",
               "at least one point per group");
  expect_error([&] { loss::chamfer_distance(Md(12, 2), 4, Q, 2); }, "chamfer_distance",
               "P is 12x2, expected 12x3");
  Md g(3, 3);
  expect_error(
      [&] { loss::chamfer_distance_backward(P, 4, Q.topRows(6), 2, ChamferNorm::squared, 1.0, g); },
      "chamfer_distance_backward", "dP is 3x3");
}

TEST(Chamfer, NonFiniteInputIsRefused) {
  const Md P = uniform(12, 3, 11), Q = uniform(6, 3, 12);
  Md nan = P, inf = Q, g;
  nan(2, 1) = std::nan("");
  inf(0, 0) = -INFINITY;
  expect_error([&] { loss::chamfer_distance(nan, 4, Q, 2); }, "chamfer_distance",
               "P(2, 1) is nan; losses need finite inputs");
  expect_error([&] { loss::chamfer_distance(P, 4, inf, 2); }, "chamfer_distance",
               "Q(0, 0) is -inf; losses need finite inputs");
  expect_error([&] { loss::chamfer_distance_backward(nan, 4, Q, 2, ChamferNorm::squared, 1.0, g); },
               "chamfer_distance_backward", "P(2, 1) is nan");
  expect_error(
      [&] { loss::chamfer_distance_backward(P, 4, inf, 2, ChamferNorm::euclidean, 1.0, g); },
      "chamfer_distance_backward", "Q(0, 0) is -inf");
}

}  // namespace
