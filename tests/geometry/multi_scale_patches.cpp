// Tests for gmap/geometry/multi_scale_patches.hpp (eq. 2): every level rebuilt from the plain
// FPS and KNN oracles, the relative patch points, steady-state reuse and the error paths.
#include "gmap/geometry/multi_scale_patches.hpp"

#include <gtest/gtest.h>

#include "geometry/oracle.hpp"

namespace {
template <class Scalar>
class Patches : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Patches, Scalars);
}  // namespace

template struct gmap::PatchLevel<float>;
template struct gmap::PatchLevel<double>;
template struct gmap::MultiScalePatches<double>;
template struct gmap::PatchWorkspace<float>;

TYPED_TEST(Patches, PaperScalesMatchOracles) {
  using Scalar = TypeParam;
  auto P = oracle::box_surface<Scalar>(2048, 1);
  auto ms = gmap::multi_scale_patches(P, {{512, 32}, {256, 8}, {64, 8}});
  ASSERT_EQ(ms.scales.size(), 3u);
  gmap::RowMatrix<Scalar> prev = P;
  const Eigen::Index m[3] = {512, 256, 64}, k[3] = {32, 8, 8};
  for (int i = 0; i < 3; ++i) {
    const auto& L = ms.scales[i];
    auto idx = oracle::fps(prev, m[i], 0);
    ASSERT_EQ(L.center_indices.size(), m[i]);
    gmap::RowMatrix<Scalar> C(m[i], 3);
    for (Eigen::Index j = 0; j < m[i]; ++j) {
      EXPECT_EQ(L.center_indices(j), idx[j]);
      C.row(j) = prev.row(idx[j]);
    }
    EXPECT_TRUE(L.centers == C);
    std::vector<std::vector<Eigen::Index>> I;
    std::vector<std::vector<Scalar>> D;
    oracle::knn(prev, C, k[i], I, D);
    ASSERT_EQ(L.neighbors.rows(), m[i]);
    ASSERT_EQ(L.neighbors.cols(), k[i]);
    ASSERT_EQ(L.relative.rows(), m[i] * k[i]);
    for (Eigen::Index j = 0; j < m[i]; ++j) {
      EXPECT_EQ(L.neighbors(j, 0), idx[j]);  // a centre is its own nearest neighbour
      for (Eigen::Index t = 0; t < k[i]; ++t) {
        EXPECT_EQ(L.neighbors(j, t), I[j][t]);
        EXPECT_EQ(L.squared_distances(j, t), D[j][t]);
        for (int c = 0; c < 3; ++c)
          EXPECT_EQ(L.relative(j * k[i] + t, c), prev(I[j][t], c) - C(j, c));
      }
    }
    prev = C;
  }
}

TYPED_TEST(Patches, ReuseAllocatesNothingNew) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(1024, 2);
  gmap::MultiScalePatches<Scalar> out;
  gmap::PatchWorkspace<Scalar> ws;
  gmap::multi_scale_patches(P, {{128, 16}, {32, 8}}, out, ws);
  const Scalar* c0 = out.scales[0].centers.data();
  const Scalar* r1 = out.scales[1].relative.data();
  auto copy = out.scales[1].neighbors;
  gmap::multi_scale_patches(P, {{128, 16}, {32, 8}}, out, ws);
  EXPECT_EQ(out.scales[0].centers.data(), c0);
  EXPECT_EQ(out.scales[1].relative.data(), r1);
  EXPECT_TRUE(out.scales[1].neighbors == copy);
}

TYPED_TEST(Patches, ThreadCountDoesNotChangeTheResult) {
  using Scalar = TypeParam;
  auto P = oracle::box_surface<Scalar>(8192, 4);
  const std::vector<gmap::PatchScale> scales{{512, 32}, {256, 8}, {64, 8}};
  gmap::MultiScalePatches<Scalar> one, two;
  gmap::PatchWorkspace<Scalar> ws;
  gmap::multi_scale_patches(P, scales, one, ws, 0, 1);
  gmap::multi_scale_patches(P, scales, two, ws, 0, 2);
  for (std::size_t i = 0; i < scales.size(); ++i) {
    EXPECT_TRUE(one.scales[i].center_indices == two.scales[i].center_indices) << i;
    EXPECT_TRUE(one.scales[i].neighbors == two.scales[i].neighbors) << i;
    EXPECT_TRUE(one.scales[i].relative == two.scales[i].relative) << i;
  }
}

TYPED_TEST(Patches, SmallAndDegenerateClouds) {
  using Scalar = TypeParam;
  // m = #P and k = #P at every level.
  auto P = oracle::random_cloud<Scalar>(16, 3);
  auto ms = gmap::multi_scale_patches(P, {{16, 16}, {4, 16}});
  EXPECT_EQ(ms.scales[1].neighbors.cols(), 16);
  // All-identical: centres are indices 0.., neighbours the lowest indices, relative points 0.
  gmap::RowMatrix<Scalar> same = gmap::RowMatrix<Scalar>::Constant(20, 3, Scalar(1));
  auto ss = gmap::multi_scale_patches(same, {{5, 4}});
  EXPECT_TRUE(ss.scales[0].relative.isZero());
  for (Eigen::Index t = 0; t < 4; ++t) EXPECT_EQ(ss.scales[0].neighbors(3, t), t);
}

TYPED_TEST(Patches, ErrorPaths) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(100, 4);
  auto expect_error = [&](std::vector<gmap::PatchScale> s, Eigen::Index seed, const char* what) {
    try {
      gmap::multi_scale_patches(P, s, seed);
      ADD_FAILURE() << "no throw: " << what;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] multi_scale_patches: "), std::string::npos)
          << e.what();
    }
  };
  expect_error({}, 0, "no scales");
  expect_error({{101, 8}}, 0, "m > #P");
  expect_error({{50, 8}, {60, 8}}, 0, "m growing");
  expect_error({{0, 8}}, 0, "m = 0");
  expect_error({{50, 0}}, 0, "k = 0");
  expect_error({{50, 8}, {10, 51}}, 0, "k > previous m");
  expect_error({{50, 8}, {10, 8}}, 50, "seed beyond a later level");
  EXPECT_THROW(gmap::multi_scale_patches(gmap::RowMatrix<Scalar>::Zero(10, 2), {{2, 2}}),
               gmap::invalid_argument);
}
