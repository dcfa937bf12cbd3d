// Tests for gmap/geometry/normal_estimation.hpp: planes and spheres with known normals as the
// oracle, orientation toward the viewpoint, degenerate neighbourhoods and the error paths.
#include "gmap/geometry/normal_estimation.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "error_check.hpp"
#include "geometry/oracle.hpp"

namespace {
template <class Scalar>
class Normals : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Normals, Scalars);
}  // namespace

template struct gmap::NormalWorkspace<float>;
template struct gmap::NormalWorkspace<double>;

TYPED_TEST(Normals, PlaneGivesItsNormalFacingTheViewpoint) {
  using Scalar = TypeParam;
  // Points on a tilted plane through o with unit normal n.
  Eigen::Vector3d n(1, 2, 2);
  n.normalize();
  Eigen::Vector3d u = n.unitOrthogonal(), w = n.cross(u), o(0.3, -0.2, 0.5);
  auto uv = oracle::random_cloud<double>(400, 1);
  gmap::RowMatrix<Scalar> P(400, 3);
  for (Eigen::Index i = 0; i < 400; ++i)
    P.row(i) = (o + uv(i, 0) * u + uv(i, 1) * w).transpose().template cast<Scalar>();
  for (double side : {1.0, -1.0}) {
    Eigen::Matrix<Scalar, 3, 1> view = (o + side * 5.0 * n).template cast<Scalar>();
    auto N = gmap::estimate_normals(P, 10, view);
    ASSERT_EQ(N.rows(), 400);
    for (Eigen::Index i = 0; i < 400; ++i) {
      const Eigen::Vector3d ni = N.row(i).transpose().template cast<double>();
      // Only rounding enters (points rounded to Scalar, a 3×3 eigen-solve): measured worst
      // |n·n_true − 1| is 1.3e-7 in float and 2.2e-16 in double, ~60× inside 64 eps.
      EXPECT_NEAR(ni.dot(side * n), 1.0, 64 * gmap::tol<Scalar>::eps()) << i;
    }
    // Single-point form at a location off the cloud's points.
    Eigen::Matrix<Scalar, 3, 1> p = (o + 0.1 * u).template cast<Scalar>();
    auto np = gmap::estimate_normal(P, p, 12, view);
    EXPECT_NEAR(np.template cast<double>().dot(side * n), 1.0, 64 * gmap::tol<Scalar>::eps());
  }
}

TYPED_TEST(Normals, SphereNormalsAreRadialOutward) {
  using Scalar = TypeParam;
  auto G = oracle::random_cloud<double>(3000, 2);
  gmap::RowMatrix<Scalar> P(3000, 3);
  for (Eigen::Index i = 0; i < 3000; ++i) P.row(i) = G.row(i).normalized().template cast<Scalar>();
  // Viewpoint far away along each point's own radius is not a single point; use the centre and
  // check the normals point inward, then flip.
  Eigen::Matrix<Scalar, 3, 1> centre = Eigen::Matrix<Scalar, 3, 1>::Zero();
  auto N = gmap::estimate_normals(P, 12, centre);
  std::vector<double> cosines(3000);
  for (Eigen::Index i = 0; i < 3000; ++i) cosines[std::size_t(i)] = -double(N.row(i).dot(P.row(i)));
  std::sort(cosines.begin(), cosines.end());
  // The 12th neighbour lies ≈ 0.11 away (median; 0.22 at most) and a k-NN neighbourhood of random
  // points is one-sided, so the PCA normal follows the radius through the neighbourhood's
  // centroid, not through the point: the tilt is O(r). Measured on this cloud in both types: worst
  // 5.28° (cos 0.99576), median 0.89° (cos 0.99988). Bounds: worst < 6.8°, median < 1.5° (a
  // systematic error that the worst-case bound alone would let through).
  EXPECT_GT(cosines.front(), 0.993);
  EXPECT_GT(cosines[1500], 0.99966);
}

TYPED_TEST(Normals, DegenerateNeighbourhoods) {
  using Scalar = TypeParam;
  gmap::RowMatrix<Scalar> same = gmap::RowMatrix<Scalar>::Constant(5, 3, Scalar(1));
  Eigen::Matrix<Scalar, 3, 1> view(1, 1, 4);
  auto N = gmap::estimate_normals(same, 3, view);
  for (Eigen::Index i = 0; i < 5; ++i) EXPECT_NEAR(N(i, 2), Scalar(1), gmap::tol<Scalar>::eps_34());
  Eigen::Matrix<Scalar, 3, 1> at(1, 1, 1);
  auto n = gmap::estimate_normal(same, at, 2, at);  // viewpoint on the point: +z by definition
  EXPECT_EQ(n, (Eigen::Matrix<Scalar, 3, 1>::UnitZ()));
}

TYPED_TEST(Normals, ErrorPaths) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(10, 3);
  Eigen::Matrix<Scalar, 3, 1> v(0, 0, 1);
  EXPECT_THROW(gmap::estimate_normals(P, 11, v), gmap::invalid_argument);
  EXPECT_THROW(gmap::estimate_normals(P, 0, v), gmap::invalid_argument);
  EXPECT_THROW(gmap::estimate_normals(gmap::RowMatrix<Scalar>(0, 3), 1, v), gmap::invalid_argument);
  Eigen::Matrix<Scalar, 3, 1> vn(0, std::numeric_limits<Scalar>::quiet_NaN(), 1);
  EXPECT_THROW(gmap::estimate_normals(P, 3, vn), gmap::invalid_argument);
  EXPECT_THROW(gmap::estimate_normal(P, vn, 3, v), gmap::invalid_argument);
  EXPECT_THROW(gmap::estimate_normal(P, v, 3, vn), gmap::invalid_argument);
  EXPECT_THROW(gmap::estimate_normal(P, v, 11, v), gmap::invalid_argument);
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> v2 = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>::Zero(2);
  try {
    gmap::estimate_normal(P, v2, 3, v);
    ADD_FAILURE();
  } catch (const gmap::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[gmap] estimate_normal: "), std::string::npos);
  }
}

// A dynamic-size viewpoint must have exactly 3 entries, for both entry points.
TYPED_TEST(Normals, ViewpointOfAnotherSizeIsRefused) {
  using Scalar = TypeParam;
  using gmap::test::expect_error;
  auto P = oracle::random_cloud<Scalar>(10, 3);
  const Eigen::Matrix<Scalar, 3, 1> p(0, 0, 0);
  for (Eigen::Index n : {0, 2, 4}) {
    const Eigen::Matrix<Scalar, Eigen::Dynamic, 1> v =
        Eigen::Matrix<Scalar, Eigen::Dynamic, 1>::Ones(n);
    const std::string what = "viewpoint has " + std::to_string(n) + " entries; pass a 3-vector";
    expect_error([&] { gmap::estimate_normals(P, 3, v); }, "estimate_normals", what);
    expect_error([&] { gmap::estimate_normal(P, p, 3, v); }, "estimate_normal", what);
  }
}
