// Tests for gmap/geometry/normal_estimation.hpp: planes and spheres with known normals as the
// oracle, orientation toward the viewpoint, degenerate neighbourhoods and the error paths.
#include "gmap/geometry/normal_estimation.hpp"

#include <gtest/gtest.h>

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
      EXPECT_NEAR(ni.dot(side * n), 1.0, 32 * gmap::tol<Scalar>::eps_12()) << i;
    }
    // Single-point form at a location off the cloud's points.
    Eigen::Matrix<Scalar, 3, 1> p = (o + 0.1 * u).template cast<Scalar>();
    auto np = gmap::estimate_normal(P, p, 12, view);
    EXPECT_NEAR(np.template cast<double>().dot(side * n), 1.0, 32 * gmap::tol<Scalar>::eps_12());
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
  double worst = 1;
  for (Eigen::Index i = 0; i < 3000; ++i) worst = std::min(worst, -double(N.row(i).dot(P.row(i))));
  // Neighbourhood radius ~0.06 on a unit sphere: the PCA normal tilts by O(r²).
  EXPECT_GT(worst, 0.99);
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
