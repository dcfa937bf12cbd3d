// The steady-state rule for the geometry kernels: once the workspace and the outputs
// have seen a problem size, calling again at that size allocates nothing. Every heap allocation
// of the process (std::vector, Eigen, the thread pool) goes through malloc and its relatives,
// which this test replaces with counting versions (glibc exports the __libc_* originals).
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>
#include <cstdlib>

#include "geometry/oracle.hpp"
#include "gmap/geometry.hpp"
#include "malloc_counter.hpp"

namespace {
template <class Scalar>
class SteadyState : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(SteadyState, Scalars);

}  // namespace

TYPED_TEST(SteadyState, TheCounterSeesAllocations) {
  // The oracle of this test: a fresh Eigen matrix and a fresh vector must be counted.
  const long n = gmap::test::allocations_of([] {
    gmap::RowMatrix<TypeParam> M(100, 3);
    std::vector<int> v(10);
    M.setZero();
    EXPECT_EQ(M(0, 0), TypeParam(0));
    EXPECT_EQ(v[0], 0);
  });
  EXPECT_GE(n, 2);
}

TYPED_TEST(SteadyState, KernelsAllocateNothingOnReuse) {
  using Scalar = TypeParam;
  const auto P = oracle::box_surface<Scalar>(8192, 1);
  const auto Q = oracle::box_surface<Scalar>(3000, 2);
  const gmap::RowMatrix<Scalar> Fs = oracle::random_cloud<Scalar>(512, 3).leftCols(3);
  for (unsigned threads : {1u, 2u}) {
    gmap::FpsWorkspace<Scalar> fps_ws;
    gmap::IndexVector I;
    gmap::KnnWorkspace<Scalar> knn_ws;
    gmap::IndexMatrix N;
    gmap::RowMatrix<Scalar> D;
    gmap::FeaturePropagationWorkspace<Scalar> fp_ws;
    gmap::RowMatrix<Scalar> F;
    gmap::FeaturePropagationOptions<Scalar> fp_opt;
    fp_opt.threads = threads;
    gmap::MultiScalePatches<Scalar> ms;
    gmap::PatchWorkspace<Scalar> ms_ws;
    const std::vector<gmap::PatchScale> scales{{512, 32}, {256, 8}, {64, 8}};
    const gmap::RowMatrix<Scalar> S = P.topRows(512);
    auto all = [&] {
      gmap::farthest_point_sampling(P, 512, 0, I, fps_ws);
      for (auto policy : {gmap::KnnPolicy::brute_force, gmap::KnnPolicy::grid})
        gmap::knn(P, Q, 16, N, D, knn_ws, {policy, threads});
      gmap::feature_propagation(Q, S, Fs, F, 3, fp_ws, fp_opt);
      gmap::multi_scale_patches(P, scales, ms, ms_ws);
    };
    all();  // sizes the workspaces (and starts the thread pool)
    EXPECT_EQ(gmap::test::allocations_of(all), 0) << "threads " << threads;
    EXPECT_EQ(gmap::test::allocations_of(all), 0) << "threads " << threads;
  }
}
