// Tests for gmap/geometry/farthest_point_sampling.hpp against the plain O(N·S) loop in
// oracle.hpp, with invariances, threads, workspace reuse, edge cases and every error path.
#include "gmap/geometry/farthest_point_sampling.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <set>
#include <vector>

#include "geometry/oracle.hpp"
#include "gmap/core/tolerance.hpp"

namespace {
template <class Scalar>
class Fps : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Fps, Scalars);

template <class Scalar>
std::vector<Eigen::Index> as_vec(const gmap::IndexVector& I) {
  return std::vector<Eigen::Index>(I.data(), I.data() + I.size());
}
}  // namespace

template struct gmap::FpsWorkspace<float>;
template struct gmap::FpsWorkspace<double>;

TYPED_TEST(Fps, MatchesClassicLoop) {
  using Scalar = TypeParam;
  for (unsigned trial = 0; trial < 5; ++trial) {
    const Eigen::Index n = 100 + 397 * trial;
    auto P = trial % 2 ? oracle::random_cloud<Scalar>(n, 11 + trial)
                       : oracle::box_surface<Scalar>(n, 11 + trial);
    const Eigen::Index S = std::min<Eigen::Index>(n, 64 + 50 * trial);
    const Eigen::Index seed = (7 * trial) % n;
    auto I = gmap::farthest_point_sampling(P, S, seed);
    ASSERT_EQ(I.size(), S);
    EXPECT_EQ(as_vec<Scalar>(I), oracle::fps(P, S, seed)) << "trial " << trial;
  }
}

TYPED_TEST(Fps, PruningNeverChangesTheResult) {
  using Scalar = TypeParam;
  // Large clouds of several shapes (surface, volume, a flat sheet with a far cluster), long
  // sample runs so the pruning is active, and the plain loop as the cross-check.
  auto P = oracle::box_surface<Scalar>(20000, 3);
  auto plain = gmap::farthest_point_sampling(P, 600, 5, gmap::FpsOptions{false});
  EXPECT_EQ(as_vec<Scalar>(plain), oracle::fps(P, 600, 5));
  auto pruned = gmap::farthest_point_sampling(P, 600, 5, gmap::FpsOptions{true});
  EXPECT_TRUE(pruned == plain);
  auto V = oracle::random_cloud<Scalar>(9000, 4);
  EXPECT_EQ(as_vec<Scalar>(gmap::farthest_point_sampling(V, 2000, 8999)),
            oracle::fps(V, 2000, 8999));
  auto F = oracle::random_cloud<Scalar>(5000, 5);
  F.col(2).setZero();
  F.topRows(100) =
      oracle::random_cloud<Scalar>(100, 6, 1e-3).rowwise() + Eigen::Matrix<Scalar, 1, 3>(50, 0, 0);
  EXPECT_EQ(as_vec<Scalar>(gmap::farthest_point_sampling(F, 1500, 0)), oracle::fps(F, 1500, 0));
  // A lattice: a great many exact ties, resolved by the lowest index across blocks.
  gmap::RowMatrix<Scalar> L(1000, 3);
  for (int i = 0; i < 1000; ++i) L.row(i) << Scalar(i % 10), Scalar((i / 10) % 10), Scalar(i / 100);
  EXPECT_EQ(as_vec<Scalar>(gmap::farthest_point_sampling(L, 1000, 555)), oracle::fps(L, 1000, 555));
}

TYPED_TEST(Fps, RigidMotionAndPermutationInvariance) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(700, 21);
  auto I = gmap::farthest_point_sampling(P, 50, 3);
  // Rigid motion: distances change by rounding only; random points have no near-ties, so the
  // indices stay (distance gaps between candidates are far above eps_12 here).
  auto I_moved = gmap::farthest_point_sampling(oracle::rigid(P, 5), 50, 3);
  EXPECT_TRUE(I == I_moved);
  // Permutation: the same points are chosen, as permuted indices.
  std::vector<Eigen::Index> perm(700);
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937 rng(8);
  std::shuffle(perm.begin(), perm.end(), rng);
  gmap::RowMatrix<Scalar> Pp(700, 3);
  for (Eigen::Index i = 0; i < 700; ++i) Pp.row(i) = P.row(perm[i]);
  Eigen::Index seed_p = std::find(perm.begin(), perm.end(), 3) - perm.begin();
  auto Ip = gmap::farthest_point_sampling(Pp, 50, seed_p);
  for (Eigen::Index s = 0; s < 50; ++s) EXPECT_EQ(perm[Ip(s)], I(s));
}

TYPED_TEST(Fps, FloatAndDoubleAgree) {
  auto Pd = oracle::random_cloud<double>(1000, 31);
  gmap::RowMatrix<float> Pf = Pd.cast<float>();
  auto Id = gmap::farthest_point_sampling(Pd, 100, 0);
  auto If = gmap::farthest_point_sampling(Pf, 100, 0);
  // Every float choice is an ε-argmax of its own prefix: its squared distance to the samples
  // before it (in double, on the double cloud) is the largest over the unselected points within
  // the relative rounding of a float squared distance (16 eps). This holds whatever the seed.
  std::vector<double> d(1000, 1e300);
  std::vector<bool> taken(1000, false);
  for (Eigen::Index s = 0; s < If.size(); ++s) {
    if (s > 0) {
      double best = 0;
      for (Eigen::Index j = 0; j < 1000; ++j)
        if (!taken[std::size_t(j)]) best = std::max(best, d[std::size_t(j)]);
      EXPECT_GE(d[std::size_t(If(s))], (1 - 16 * double(gmap::tol<float>::eps())) * best) << s;
    }
    taken[std::size_t(If(s))] = true;
    for (Eigen::Index j = 0; j < 1000; ++j)
      d[std::size_t(j)] = std::min(d[std::size_t(j)], oracle::sq(Pd, j, Pd, If(s)));
  }
  // For this cloud the smallest relative gap between the best and the runner-up candidate over
  // the 99 steps is 7.4e-5, about 100 times a float squared distance's relative rounding, so the
  // float run cannot diverge from the double one: the indices are equal.
  EXPECT_EQ(std::vector<Eigen::Index>(If.data(), If.data() + If.size()),
            std::vector<Eigen::Index>(Id.data(), Id.data() + Id.size()));
}

TYPED_TEST(Fps, EdgeCases) {
  using Scalar = TypeParam;
  // One point.
  gmap::RowMatrix<Scalar> one(1, 3);
  one << 1, 2, 3;
  auto I1 = gmap::farthest_point_sampling(one, 1, 0);
  ASSERT_EQ(I1.size(), 1);
  EXPECT_EQ(I1(0), 0);
  // S = #P: a permutation of all points.
  auto P = oracle::random_cloud<Scalar>(64, 41);
  auto I = gmap::farthest_point_sampling(P, 64, 10);
  std::set<Eigen::Index> all(I.data(), I.data() + 64);
  EXPECT_EQ(all.size(), 64u);
  EXPECT_EQ(as_vec<Scalar>(I), oracle::fps(P, 64, 10));
  // All identical: seed first, then the lowest unselected indices.
  gmap::RowMatrix<Scalar> same = gmap::RowMatrix<Scalar>::Constant(6, 3, Scalar(0.5));
  auto Is = gmap::farthest_point_sampling(same, 6, 2);
  std::vector<Eigen::Index> expect{2, 0, 1, 3, 4, 5};
  EXPECT_EQ(as_vec<Scalar>(Is), expect);
  // Duplicates: each duplicate pair contributes at most one sample while distinct points
  // remain at positive distance.
  gmap::RowMatrix<Scalar> dup(8, 3);
  dup.topRows(4) = oracle::random_cloud<Scalar>(4, 42);
  dup.bottomRows(4) = dup.topRows(4);
  auto Id = gmap::farthest_point_sampling(dup, 8, 0);
  EXPECT_EQ(as_vec<Scalar>(Id), oracle::fps(dup, 8, 0));
  std::set<Eigen::Index> first4;
  for (int s = 0; s < 4; ++s) first4.insert(Id(s) % 4);
  EXPECT_EQ(first4.size(), 4u);
}

TYPED_TEST(Fps, WorkspaceReuseAndOutParameter) {
  using Scalar = TypeParam;
  gmap::FpsWorkspace<Scalar> ws;
  Eigen::Matrix<int, Eigen::Dynamic, 1> I;  // any integer index type works for the output
  auto big = oracle::random_cloud<Scalar>(3000, 51);
  auto small = oracle::random_cloud<Scalar>(500, 52);
  gmap::farthest_point_sampling(big, 100, 0, I, ws);
  const Scalar* before = ws.x.data();
  gmap::farthest_point_sampling(small, 60, 1, I, ws);
  EXPECT_EQ(ws.x.data(), before);  // smaller problem: no reallocation
  auto ref = oracle::fps(small, 60, 1);
  for (int s = 0; s < 60; ++s) EXPECT_EQ(I(s), ref[s]);
}

TYPED_TEST(Fps, ErrorPaths) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(10, 61);
  auto expect_error = [](auto&& call, const char* what) {
    try {
      call();
      ADD_FAILURE() << "no throw: " << what;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] farthest_point_sampling: "), std::string::npos)
          << e.what();
    }
  };
  expect_error([&] { gmap::farthest_point_sampling(P, 11); }, "S > #P");
  expect_error([&] { gmap::farthest_point_sampling(P, 0); }, "S < 1");
  expect_error([&] { gmap::farthest_point_sampling(P, 3, 10); }, "seed = #P");
  expect_error([&] { gmap::farthest_point_sampling(P, 3, -1); }, "seed < 0");
  expect_error([&] { gmap::farthest_point_sampling(gmap::RowMatrix<Scalar>(0, 3), 1); }, "empty");
  expect_error([&] { gmap::farthest_point_sampling(gmap::RowMatrix<Scalar>::Zero(4, 2), 1); },
               "2 columns");
  auto bad = P;
  bad(4, 1) = std::numeric_limits<Scalar>::quiet_NaN();
  expect_error([&] { gmap::farthest_point_sampling(bad, 3); }, "NaN");
  bad(4, 1) = std::numeric_limits<Scalar>::infinity();
  expect_error([&] { gmap::farthest_point_sampling(bad, 3); }, "inf");
}
