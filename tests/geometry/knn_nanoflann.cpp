// gmap::knn against nanoflann (an independent exact KD-tree) and the nanoflann policy itself
// against the brute-force oracle. Distances are compared; indices wherever the K-th distance
// is not tied with the (K+1)-th, since nanoflann does not promise which tied point it keeps.
#include "gmap/geometry/knn_nanoflann.hpp"

#include <gtest/gtest.h>

#include "geometry/oracle.hpp"

namespace {
template <class Scalar>
class KnnNanoflann : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(KnnNanoflann, Scalars);
}  // namespace

template class gmap::NanoflannKnn<float>;
template class gmap::NanoflannKnn<double>;

TYPED_TEST(KnnNanoflann, AgreesWithGmapKnn) {
  using Scalar = TypeParam;
  for (unsigned trial = 0; trial < 3; ++trial) {
    auto P = trial == 1 ? oracle::random_cloud<Scalar>(5000, 300 + trial)
                        : oracle::box_surface<Scalar>(5000 + 3000 * trial, 300 + trial);
    auto Q = oracle::random_cloud<Scalar>(300, 400 + trial);
    for (Eigen::Index K : {Eigen::Index(1), Eigen::Index(16), Eigen::Index(32)}) {
      auto a = gmap::knn_nanoflann(P, Q, K);
      for (auto policy : {gmap::KnnPolicy::brute_force, gmap::KnnPolicy::grid}) {
        auto b = gmap::knn(P, Q, K, gmap::KnnOptions{policy});
        for (Eigen::Index q = 0; q < Q.rows(); ++q)
          for (Eigen::Index k = 0; k < K; ++k) {
            ASSERT_EQ(a.squared_distances(q, k), b.squared_distances(q, k)) << q << " " << k;
            // Entries tied with the K-th distance may hold any of the tied points.
            if (a.squared_distances(q, k) != a.squared_distances(q, K - 1)) {
              EXPECT_EQ(a.indices(q, k), b.indices(q, k)) << q << " " << k;
            }
          }
      }
    }
  }
}

TYPED_TEST(KnnNanoflann, ErrorPaths) {
  using Scalar = TypeParam;
  EXPECT_THROW(gmap::NanoflannKnn<Scalar>(gmap::RowMatrix<Scalar>(0, 3)), gmap::invalid_argument);
  auto P = oracle::random_cloud<Scalar>(10, 1);
  gmap::NanoflannKnn<Scalar> tree(P);
  gmap::IndexMatrix I;
  gmap::RowMatrix<Scalar> D;
  EXPECT_THROW(tree.query(P, 11, I, D), gmap::invalid_argument);
  EXPECT_THROW(tree.query(gmap::RowMatrix<Scalar>::Zero(2, 2), 1, I, D), gmap::invalid_argument);
}
