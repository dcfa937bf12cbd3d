// Tests for gmap/geometry/normalize.hpp (eq. 1): the definition computed plainly in double,
// the inverse maps, invariances, degenerate clouds and every error path.
#include "gmap/geometry/normalize.hpp"

#include <gtest/gtest.h>

#include "geometry/oracle.hpp"
#include "gmap/core/tolerance.hpp"

namespace {
template <class Scalar>
class Normalize : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Normalize, Scalars);
}  // namespace

template struct gmap::NormalizeResult<float>;
template struct gmap::NormalizeResult<double>;

TYPED_TEST(Normalize, MatchesEquationOne) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(777, 1, 4.0);
  P.col(0).array() += Scalar(10);
  // Oracle in double: mean, max distance to the mean.
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (Eigen::Index i = 0; i < P.rows(); ++i) c += P.row(i).transpose().template cast<double>();
  c /= double(P.rows());
  double r = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    r = std::max(r, (P.row(i).transpose().template cast<double>() - c).norm());
  auto n = gmap::normalize(P);
  const double tol = 64 * gmap::tol<Scalar>::eps();  // relative to coordinates of size ~14
  EXPECT_NEAR(double(n.scale), r, tol * r);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(double(n.center(a)), c(a), tol * 14);
  double max_norm = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    Eigen::Vector3d want = (P.row(i).transpose().template cast<double>() - c) / r;
    EXPECT_LT((n.points.row(i).transpose().template cast<double>() - want).norm(), tol * 14);
    max_norm = std::max(max_norm, double(n.points.row(i).norm()));
  }
  EXPECT_NEAR(max_norm, 1.0, tol);
}

TYPED_TEST(Normalize, InverseMapsRoundTrip) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(100, 2, 3.0);
  auto n = gmap::normalize(P);
  const Scalar tol = Scalar(16) * gmap::tol<Scalar>::eps() * Scalar(3);
  EXPECT_LT((n.to_input(n.points) - P).cwiseAbs().maxCoeff(), tol);
  EXPECT_LT((n.to_normalized(P) - n.points).cwiseAbs().maxCoeff(), tol);
  // A displacement between two points maps like their difference.
  gmap::RowMatrix<Scalar> v = n.points.row(3) - n.points.row(7);
  gmap::RowMatrix<Scalar> vin = P.row(3) - P.row(7);
  EXPECT_LT((n.vector_to_input(v) - vin).cwiseAbs().maxCoeff(), tol);
  EXPECT_LT((n.vector_to_normalized(vin) - v).cwiseAbs().maxCoeff(), tol);
  EXPECT_NEAR(n.length_to_input(v.norm()), vin.norm(), tol);
  EXPECT_NEAR(n.length_to_normalized(vin.norm()), v.norm(), tol);
  // Directions: unchanged (unit) by translation + uniform scale.
  gmap::RowMatrix<Scalar> d(2, 3);
  d << 0, 0, 2, 0, 0, 0;
  auto din = n.direction_to_input(d);
  EXPECT_EQ(din(0, 2), Scalar(1));
  EXPECT_EQ(din.row(1).norm(), Scalar(0));
  EXPECT_TRUE(n.direction_to_normalized(d) == din);
}

TYPED_TEST(Normalize, TranslationAndScaleInvariance) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(300, 3);
  auto a = gmap::normalize(P);
  gmap::RowMatrix<Scalar> P2 = (P * Scalar(8)).rowwise() + Eigen::Matrix<Scalar, 1, 3>(5, -3, 2);
  auto b = gmap::normalize(P2);
  EXPECT_LT((a.points - b.points).cwiseAbs().maxCoeff(), Scalar(64) * gmap::tol<Scalar>::eps());
  EXPECT_NEAR(b.scale, Scalar(8) * a.scale, Scalar(64) * gmap::tol<Scalar>::eps() * b.scale);
}

TYPED_TEST(Normalize, DegenerateClouds) {
  using Scalar = TypeParam;
  gmap::RowMatrix<Scalar> one(1, 3);
  one << 1, 2, 3;
  auto n1 = gmap::normalize(one);
  EXPECT_EQ(n1.scale, Scalar(1));
  EXPECT_TRUE(n1.points.isZero());
  EXPECT_EQ(n1.center(1), Scalar(2));
  gmap::RowMatrix<Scalar> same = gmap::RowMatrix<Scalar>::Constant(5, 3, Scalar(-4));
  auto ns = gmap::normalize(same);
  EXPECT_EQ(ns.scale, Scalar(1));
  EXPECT_TRUE(ns.points.isZero());
  EXPECT_TRUE(ns.to_input(ns.points) == same);
}

TYPED_TEST(Normalize, OutParameterReusesStorage) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(50, 4);
  gmap::NormalizeResult<Scalar> r;
  gmap::normalize(P, r);
  const Scalar* before = r.points.data();
  gmap::normalize(P, r);
  EXPECT_EQ(r.points.data(), before);
}

TYPED_TEST(Normalize, ErrorPaths) {
  using Scalar = TypeParam;
  auto expect_error = [](const gmap::RowMatrix<Scalar>& P, const char* what) {
    try {
      gmap::normalize(P);
      ADD_FAILURE() << "no throw: " << what;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] normalize: "), std::string::npos) << e.what();
    }
  };
  expect_error(gmap::RowMatrix<Scalar>(0, 3), "empty");
  expect_error(gmap::RowMatrix<Scalar>::Zero(3, 4), "4 columns");
  auto P = oracle::random_cloud<Scalar>(5, 5);
  P(1, 0) = std::numeric_limits<Scalar>::quiet_NaN();
  expect_error(P, "NaN");
  P(1, 0) = std::numeric_limits<Scalar>::infinity();
  expect_error(P, "inf");
}
