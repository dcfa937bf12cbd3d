// Tests for gmap/geometry/feature_propagation.hpp: the PointNet++ formula evaluated plainly in
// double on the oracle's neighbours, exact hits, invariances, reuse and every error path.
#include "gmap/geometry/feature_propagation.hpp"

#include <gtest/gtest.h>

#include "geometry/oracle.hpp"
#include "gmap/core/tolerance.hpp"

namespace {
template <class Scalar>
class Propagation : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Propagation, Scalars);

template <class Scalar>
gmap::RowMatrix<Scalar> features(Eigen::Index n, Eigen::Index C, unsigned seed) {
  gmap::RowMatrix<Scalar> r = oracle::random_cloud<Scalar>(n * C, seed);  // values in [-1, 1]
  return r.template reshaped<Eigen::RowMajor>(n, 3 * C).leftCols(C);
}

/// F(q) = Σ w_j Fs(s_j) / Σ w_j, w_j = 1/(d_j² + 1e-8), in double.
template <class Scalar>
gmap::RowMatrix<double> oracle_fp(const gmap::RowMatrix<Scalar>& Q,
                                  const gmap::RowMatrix<Scalar>& S,
                                  const gmap::RowMatrix<Scalar>& Fs, Eigen::Index K) {
  std::vector<std::vector<Eigen::Index>> I;
  std::vector<std::vector<Scalar>> D;
  oracle::knn(S, Q, K, I, D);
  gmap::RowMatrix<double> F = gmap::RowMatrix<double>::Zero(Q.rows(), Fs.cols());
  for (Eigen::Index q = 0; q < Q.rows(); ++q) {
    if (D[q][0] == Scalar(0)) {
      F.row(q) = Fs.row(I[q][0]).template cast<double>();
      continue;
    }
    double wsum = 0;
    for (Eigen::Index k = 0; k < K; ++k) wsum += 1.0 / (double(D[q][k]) + 1e-8);
    for (Eigen::Index k = 0; k < K; ++k)
      F.row(q) += (1.0 / (double(D[q][k]) + 1e-8) / wsum) * Fs.row(I[q][k]).template cast<double>();
  }
  return F;
}
}  // namespace

template struct gmap::FeaturePropagationWorkspace<float>;
template struct gmap::FeaturePropagationOptions<double>;

TYPED_TEST(Propagation, MatchesPointNetFormula) {
  using Scalar = TypeParam;
  auto S = oracle::box_surface<Scalar>(512, 1);
  auto Q = oracle::box_surface<Scalar>(3000, 2);
  auto Fs = features<Scalar>(512, 24, 3);
  for (Eigen::Index K : {Eigen::Index(1), Eigen::Index(3), Eigen::Index(8)}) {
    auto F = gmap::feature_propagation(Q, S, Fs, K);
    auto want = oracle_fp(Q, S, Fs, K);
    ASSERT_EQ(F.rows(), 3000);
    ASSERT_EQ(F.cols(), 24);
    // Convex combination of values in [-1, 1]: rounding of K terms in Scalar.
    EXPECT_LT((F.template cast<double>() - want).cwiseAbs().maxCoeff(),
              16.0 * double(K) * gmap::tol<Scalar>::eps());
  }
}

TYPED_TEST(Propagation, ExactHitsTakeTheSourceFeature) {
  using Scalar = TypeParam;
  auto S = oracle::random_cloud<Scalar>(100, 4);
  auto Fs = features<Scalar>(100, 5, 5);
  auto F = gmap::feature_propagation(S, S, Fs);  // every query is a source
  EXPECT_TRUE(F == Fs);
  // Duplicated sources: the lower index wins the hit.
  gmap::RowMatrix<Scalar> S2(2, 3);
  S2 << 0, 0, 0, 0, 0, 0;
  gmap::RowMatrix<Scalar> F2(2, 1);
  F2 << 7, 9;
  auto G = gmap::feature_propagation(gmap::RowMatrix<Scalar>(S2.topRows(1)), S2, F2, 2);
  EXPECT_EQ(G(0, 0), Scalar(7));
  // Off the sources, duplicates are ordinary: equal weights average them.
  gmap::RowMatrix<Scalar> q(1, 3);
  q << 1, 0, 0;
  auto H = gmap::feature_propagation(q, S2, F2, 2);
  EXPECT_NEAR(H(0, 0), Scalar(8), Scalar(8) * gmap::tol<Scalar>::eps());
}

TYPED_TEST(Propagation, RigidAndPermutationInvariance) {
  using Scalar = TypeParam;
  auto S = oracle::random_cloud<Scalar>(300, 6);
  auto Q = oracle::random_cloud<Scalar>(200, 7);
  auto Fs = features<Scalar>(300, 8, 8);
  auto F = gmap::feature_propagation(Q, S, Fs);
  gmap::RowMatrix<Scalar> both(500, 3);
  both << S, Q;
  auto m = oracle::rigid(both, 9);
  auto Fm = gmap::feature_propagation(gmap::RowMatrix<Scalar>(m.bottomRows(200)),
                                      gmap::RowMatrix<Scalar>(m.topRows(300)), Fs);
  // Weights move with the rounding of d² (relative eps·|d²|⁻¹ sensitivity): eps_12 is ample.
  EXPECT_LT((F - Fm).cwiseAbs().maxCoeff(), gmap::tol<Scalar>::eps_12());
  // Permuting the queries permutes the rows.
  gmap::RowMatrix<Scalar> Qr = Q.colwise().reverse();
  auto Fr = gmap::feature_propagation(Qr, S, Fs);
  EXPECT_TRUE(Fr == F.colwise().reverse().eval());
}

TYPED_TEST(Propagation, ThreadsAndReuse) {
  using Scalar = TypeParam;
  auto S = oracle::random_cloud<Scalar>(512, 10);
  auto Q = oracle::random_cloud<Scalar>(4000, 11);
  auto Fs = features<Scalar>(512, 64, 12);
  gmap::FeaturePropagationWorkspace<Scalar> ws;
  gmap::RowMatrix<Scalar> F1, F2;
  gmap::feature_propagation(Q, S, Fs, F1, 3, ws, {Scalar(1e-8), 1});
  gmap::feature_propagation(Q, S, Fs, F2, 3, ws, {Scalar(1e-8), 2});
  EXPECT_TRUE(F1 == F2);
  const Scalar* before = F2.data();
  gmap::feature_propagation(Q, S, Fs, F2, 3, ws, {Scalar(1e-8), 2});
  EXPECT_EQ(F2.data(), before);
}

TYPED_TEST(Propagation, ErrorPaths) {
  using Scalar = TypeParam;
  auto S = oracle::random_cloud<Scalar>(10, 13);
  auto Q = oracle::random_cloud<Scalar>(4, 14);
  auto Fs = features<Scalar>(10, 3, 15);
  auto expect_error = [](auto&& call, const char* what) {
    try {
      call();
      ADD_FAILURE() << "no throw: " << what;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] feature_propagation: "), std::string::npos)
          << e.what();
    }
  };
  gmap::RowMatrix<Scalar> Fbad = Fs.topRows(9);
  expect_error([&] { gmap::feature_propagation(Q, S, Fbad); }, "feature rows");
  expect_error([&] { gmap::feature_propagation(Q, S, gmap::RowMatrix<Scalar>(10, 0)); }, "C = 0");
  expect_error([&] { gmap::feature_propagation(Q, S, Fs, 11); }, "K > #S");
  expect_error([&] { gmap::feature_propagation(Q, S, Fs, 0); }, "K < 1");
  expect_error([&] { gmap::feature_propagation(gmap::RowMatrix<Scalar>(0, 3), S, Fs); }, "empty Q");
  expect_error([&] { gmap::feature_propagation(Q, gmap::RowMatrix<Scalar>::Zero(10, 2), Fs); },
               "S columns");
  auto Qn = Q;
  Qn(0, 0) = std::numeric_limits<Scalar>::quiet_NaN();
  expect_error([&] { gmap::feature_propagation(Qn, S, Fs); }, "NaN Q");
  auto Fn = Fs;
  Fn(2, 1) = std::numeric_limits<Scalar>::infinity();
  expect_error([&] { gmap::feature_propagation(Q, S, Fn); }, "inf feature");
}
