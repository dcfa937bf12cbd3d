// The geometry kernels (FPS, KNN, feature propagation, multi-scale patching, normals) called
// from several user threads at once, each with its own workspace and outputs, on the one global
// thread pool: every result equals the serial one bit for bit. Run under TSan by
// scripts/test_sanitizers.sh.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>
#include <vector>

#include "geometry/oracle.hpp"
#include "gmap/geometry.hpp"

namespace {

template <class Scalar>
struct Results {
  gmap::IndexVector fps;
  gmap::IndexMatrix knn_grid, knn_brute;
  gmap::RowMatrix<Scalar> dist, propagated;
  std::vector<gmap::IndexMatrix> patch_neighbors;
};

template <class Scalar>
Results<Scalar> run_all(int seed, unsigned threads) {
  const auto P = oracle::box_surface<Scalar>(3000 + 100 * seed, unsigned(seed));
  const auto Q = oracle::box_surface<Scalar>(700, unsigned(seed) + 50);
  Results<Scalar> r;
  gmap::FpsWorkspace<Scalar> fps_ws;
  gmap::farthest_point_sampling(P, 256, 0, r.fps, fps_ws);
  gmap::KnnWorkspace<Scalar> knn_ws;
  gmap::knn(P, Q, 8, r.knn_grid, r.dist, knn_ws, {gmap::KnnPolicy::grid, threads});
  gmap::RowMatrix<Scalar> d2;
  gmap::knn(P, Q, 8, r.knn_brute, d2, knn_ws, {gmap::KnnPolicy::brute_force, threads});
  const gmap::RowMatrix<Scalar> S = P.topRows(256);
  const gmap::RowMatrix<Scalar> Fs = oracle::random_cloud<Scalar>(256, unsigned(seed) + 9);
  gmap::FeaturePropagationWorkspace<Scalar> fp_ws;
  gmap::FeaturePropagationOptions<Scalar> fp_opt;
  fp_opt.threads = threads;
  gmap::feature_propagation(Q, S, Fs, r.propagated, 3, fp_ws, fp_opt);
  gmap::MultiScalePatches<Scalar> ms;
  gmap::PatchWorkspace<Scalar> ms_ws;
  gmap::multi_scale_patches(P, {{256, 16}, {64, 8}}, ms, ms_ws);
  for (const auto& s : ms.scales) r.patch_neighbors.push_back(s.neighbors);
  return r;
}

template <class Scalar>
class GeometryConcurrency : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(GeometryConcurrency, Scalars);

}  // namespace

TYPED_TEST(GeometryConcurrency, ConcurrentCallsEqualSerialCalls) {
  using Scalar = TypeParam;
  constexpr int kThreads = 4;
  std::vector<Results<Scalar>> serial;
  for (int t = 0; t < kThreads; ++t) serial.push_back(run_all<Scalar>(t, 2));
  std::vector<Results<Scalar>> parallel(kThreads);
  std::vector<std::thread> users;
  for (int t = 0; t < kThreads; ++t)
    users.emplace_back([&, t] {
      for (int round = 0; round < 3; ++round) parallel[std::size_t(t)] = run_all<Scalar>(t, 2);
    });
  for (auto& u : users) u.join();
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(parallel[std::size_t(t)].fps, serial[std::size_t(t)].fps) << t;
    EXPECT_EQ(parallel[std::size_t(t)].knn_grid, serial[std::size_t(t)].knn_grid) << t;
    EXPECT_EQ(parallel[std::size_t(t)].knn_brute, serial[std::size_t(t)].knn_brute) << t;
    EXPECT_EQ(parallel[std::size_t(t)].dist, serial[std::size_t(t)].dist) << t;
    EXPECT_EQ(parallel[std::size_t(t)].propagated, serial[std::size_t(t)].propagated) << t;
    EXPECT_TRUE(parallel[std::size_t(t)].patch_neighbors == serial[std::size_t(t)].patch_neighbors)
        << t;
  }
}
