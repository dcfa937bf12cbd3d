#include "gmap/collision/static_scene.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <set>

#include "fixtures.hpp"

template class gmap::StaticScene<float>;
template class gmap::StaticScene<double>;

template <class S>
class StaticSceneTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(StaticSceneTest, Scalars);

namespace {

template <class S>
gmap_test::Points<S> random_cloud(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  gmap_test::Points<S> P(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) P(i, c) = S(u(rng));
  return P;
}

// Naive oracle: the set of integer cells floor(p / r) of the kept points.
template <class S>
std::set<std::array<long, 3>> naive_cells(const gmap_test::Points<S>& P,
                                          const std::vector<bool>& keep, double r) {
  std::set<std::array<long, 3>> cells;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (keep[std::size_t(i)])
      cells.insert({long(std::floor(double(P(i, 0)) / r)), long(std::floor(double(P(i, 1)) / r)),
                    long(std::floor(double(P(i, 2)) / r))});
  return cells;
}

template <class S>
std::set<std::array<long, 3>> scene_cells(const gmap::StaticScene<S>& scene) {
  std::set<std::array<long, 3>> cells;
  const double r = double(scene.resolution());
  for (Eigen::Index v = 0; v < scene.voxels().rows(); ++v)
    cells.insert({long(std::floor(double(scene.voxels()(v, 0)) / r)),
                  long(std::floor(double(scene.voxels()(v, 1)) / r)),
                  long(std::floor(double(scene.voxels()(v, 2)) / r))});
  return cells;
}

}  // namespace

TYPED_TEST(StaticSceneTest, VoxelsMatchNaiveCellsForEveryInputForm) {
  using S = TypeParam;
  const auto P = random_cloud<S>(3000, 7);
  std::vector<bool> keep(3000), all(3000, true);
  std::vector<Eigen::Index> moving;
  Eigen::Matrix<unsigned char, Eigen::Dynamic, 1> mask(3000);
  for (int i = 0; i < 3000; ++i) {
    const bool m = P(i, 0) > S(0.1);  // the "moving part": x > 0.1
    keep[std::size_t(i)] = !m;
    mask(i) = m;
    if (m) moving.push_back(i);
  }
  for (auto rep : {gmap::SceneRepresentation::octree, gmap::SceneRepresentation::box_bvh}) {
    gmap::StaticSceneOptions<S> o;
    o.resolution = S(0.02);
    o.representation = rep;
    const gmap::StaticScene<S> whole(P, o), by_mask(P, mask, o), by_index(P, moving, o);
    EXPECT_EQ(scene_cells(whole), naive_cells(P, all, 0.02));
    EXPECT_EQ(scene_cells(by_mask), naive_cells(P, keep, 0.02));
    EXPECT_EQ(scene_cells(by_index), naive_cells(P, keep, 0.02));
    EXPECT_LT(by_mask.voxels().rows(), whole.voxels().rows());
    EXPECT_EQ(by_mask.object().getObjectType(),
              rep == gmap::SceneRepresentation::octree ? fcl::OT_OCTREE : fcl::OT_BVH);
  }
}

TYPED_TEST(StaticSceneTest, OctreeHoldsExactlyTheVoxels) {
  using S = TypeParam;
  const auto P = random_cloud<S>(500, 3);
  gmap::StaticSceneOptions<S> o;
  o.resolution = S(0.05);
  const gmap::StaticScene<S> scene(P, o);
  const auto* tree = dynamic_cast<const fcl::OcTree<S>*>(scene.object().collisionGeometry().get());
  ASSERT_NE(tree, nullptr);
  const auto cells = naive_cells(P, std::vector<bool>(500, true), 0.05);
  // The occupied leaves (FCL's own listing) are exactly the naive cells, each of edge r.
  std::set<std::array<long, 3>> leaves;
  for (const auto& box : tree->toBoxes()) {
    EXPECT_NEAR(double(box[3]), 0.05, 1e-6);
    leaves.insert({long(std::floor(double(box[0]) / 0.05)), long(std::floor(double(box[1]) / 0.05)),
                   long(std::floor(double(box[2]) / 0.05))});
  }
  EXPECT_EQ(tree->toBoxes().size(), cells.size());
  EXPECT_EQ(leaves, cells);
}

TYPED_TEST(StaticSceneTest, BadInputThrows) {
  using S = TypeParam;
  using M = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  auto expect_throw = [](auto&& make, const char* what) {
    try {
      make();
      ADD_FAILURE() << "no throw: " << what;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] StaticScene:"), std::string::npos) << e.what();
    }
  };
  const auto P = random_cloud<S>(10, 1);
  expect_throw([] { gmap::StaticScene<S> s(gmap_test::Points<S>(0, 3)); }, "empty cloud");
  expect_throw([] { gmap::StaticScene<S> s(M::Zero(4, 2)); }, "4 by 2");
  expect_throw(
      [&] {
        auto Q = P;
        Q(3, 1) = nan;
        gmap::StaticScene<S> s(Q);
      },
      "NaN point");
  expect_throw(
      [&] {
        Eigen::VectorXi mask = Eigen::VectorXi::Zero(9);
        gmap::StaticScene<S> s(P, mask);
      },
      "mask size");
  expect_throw(
      [&] {
        Eigen::VectorXi mask = Eigen::VectorXi::Ones(10);
        gmap::StaticScene<S> s(P, mask);
      },
      "every point moving (empty scene)");
  expect_throw(
      [&] {
        std::vector<Eigen::Index> all{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 3};
        gmap::StaticScene<S> s(P, all);
      },
      "every point moving by index");
  expect_throw([&] { gmap::StaticScene<S> s(P, std::vector<Eigen::Index>{10}); }, "index 10");
  expect_throw([&] { gmap::StaticScene<S> s(P, std::vector<Eigen::Index>{-1}); }, "index -1");
  for (S r : {S(0), S(-0.01), nan}) {
    gmap::StaticSceneOptions<S> o;
    o.resolution = r;
    expect_throw([&] { gmap::StaticScene<S> s(P, o); }, "bad resolution");
  }
  expect_throw(
      [&] {
        auto Q = P;
        Q(0, 0) = S(400);  // > 32767 · 0.01 m
        gmap::StaticScene<S> s(Q);
      },
      "point out of the octree's range");
}
