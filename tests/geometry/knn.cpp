// Tests for gmap/geometry/knn.hpp: both policies against the brute-force sort in oracle.hpp
// (distances compared, indices compared where no tie makes them ambiguous), ties, duplicates,
// invariances, threads, workspace reuse and every error path.
#include "gmap/geometry/knn.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <random>
#include <vector>

#include "geometry/oracle.hpp"
#include "gmap/core/tolerance.hpp"

namespace {
template <class Scalar>
class Knn : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Knn, Scalars);

const gmap::KnnPolicy kPolicies[] = {gmap::KnnPolicy::automatic, gmap::KnnPolicy::brute_force,
                                     gmap::KnnPolicy::grid};

/// Exact comparison with the oracle: same distances; the same indices (the oracle sorts by
/// (distance, index), which is the contract).
template <class Scalar>
void expect_matches_oracle(const gmap::RowMatrix<Scalar>& P, const gmap::RowMatrix<Scalar>& Q,
                           Eigen::Index K, const gmap::KnnResult<Scalar>& nn, const char* what) {
  std::vector<std::vector<Eigen::Index>> I;
  std::vector<std::vector<Scalar>> D;
  oracle::knn(P, Q, K, I, D);
  ASSERT_EQ(nn.indices.rows(), Q.rows());
  ASSERT_EQ(nn.indices.cols(), K);
  int bad = 0;
  for (Eigen::Index q = 0; q < Q.rows() && bad < 5; ++q)
    for (Eigen::Index k = 0; k < K; ++k)
      if (nn.indices(q, k) != I[q][k] || nn.squared_distances(q, k) != D[q][k]) {
        ADD_FAILURE() << what << ": query " << q << " k " << k << " got (" << nn.indices(q, k)
                      << ", " << nn.squared_distances(q, k) << ") want (" << I[q][k] << ", "
                      << D[q][k] << ")";
        ++bad;
        break;
      }
}
}  // namespace

template struct gmap::KnnWorkspace<float>;
template struct gmap::KnnWorkspace<double>;
template struct gmap::KnnResult<float>;
template struct gmap::KnnResult<double>;

TYPED_TEST(Knn, MatchesOracleOnRandomAndSurfaceClouds) {
  using Scalar = TypeParam;
  for (unsigned trial = 0; trial < 4; ++trial) {
    const Eigen::Index n = 300 + 900 * trial;
    auto P = trial % 2 ? oracle::random_cloud<Scalar>(n, 100 + trial)
                       : oracle::box_surface<Scalar>(n, 100 + trial);
    // Queries: some inside the cloud, some far outside its box.
    auto Q = oracle::random_cloud<Scalar>(97, 200 + trial, trial == 3 ? 5.0 : 1.2);
    // 1–4: the exact small selection; 8–128: the threshold selection (list lengths 1–16); 200:
    // beyond the SIMD selection.
    for (Eigen::Index K : {1, 2, 3, 4, 5, 8, 32, 33, 64, 100, 128, 200})
      for (auto policy : kPolicies) {
        auto nn = gmap::knn(P, Q, K, gmap::KnnOptions{policy});
        expect_matches_oracle(P, Q, K, nn, "random");
      }
  }
}

TYPED_TEST(Knn, TiesGoToTheLowerIndex) {
  using Scalar = TypeParam;
  // A 6×6×6 integer lattice shuffled, plus duplicates: many exactly equal distances.
  gmap::RowMatrix<Scalar> P(216 + 50, 3);
  Eigen::Index r = 0;
  for (int x = 0; x < 6; ++x)
    for (int y = 0; y < 6; ++y)
      for (int z = 0; z < 6; ++z, ++r) P.row(r) << Scalar(x), Scalar(y), Scalar(z);
  std::mt19937 rng(3);
  for (Eigen::Index i = 0; i < 50; ++i)
    P.row(216 + i) = P.row(std::uniform_int_distribution<int>(0, 215)(rng));
  std::vector<Eigen::Index> perm(P.rows());
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  gmap::RowMatrix<Scalar> Pp(P.rows(), 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) Pp.row(i) = P.row(perm[i]);
  gmap::RowMatrix<Scalar> Q = Pp.topRows(40);
  Q.row(0) << Scalar(2.5), Scalar(2.5), Scalar(2.5);  // 8 equidistant lattice points
  for (Eigen::Index K : {Eigen::Index(4), Eigen::Index(7), Eigen::Index(27), Pp.rows()})
    for (auto policy : kPolicies)
      expect_matches_oracle(Pp, Q, K, gmap::knn(Pp, Q, K, gmap::KnnOptions{policy}), "ties");
}

TYPED_TEST(Knn, EdgeCases) {
  using Scalar = TypeParam;
  gmap::RowMatrix<Scalar> one(1, 3);
  one << 1, 2, 3;
  auto Q = oracle::random_cloud<Scalar>(5, 7);
  for (auto policy : kPolicies) {
    auto nn = gmap::knn(one, Q, 1, gmap::KnnOptions{policy});
    for (int q = 0; q < 5; ++q) EXPECT_EQ(nn.indices(q, 0), 0);
    expect_matches_oracle(one, Q, 1, nn, "one point");
  }
  // All identical: distances equal, indices 0..K-1.
  gmap::RowMatrix<Scalar> same = gmap::RowMatrix<Scalar>::Constant(300, 3, Scalar(-0.25));
  for (auto policy : kPolicies) {
    auto nn = gmap::knn(same, Q, 10, gmap::KnnOptions{policy});
    for (int k = 0; k < 10; ++k) EXPECT_EQ(nn.indices(2, k), k);
  }
  // K = #P, and a flat (2-D) cloud, and a line (1-D): the grid degenerates gracefully.
  auto flat = oracle::random_cloud<Scalar>(500, 8);
  flat.col(2).setConstant(Scalar(0.1));
  auto line = oracle::random_cloud<Scalar>(500, 9);
  line.col(1).setZero();
  line.col(2).setZero();
  for (auto policy : kPolicies) {
    expect_matches_oracle(flat, Q, 500, gmap::knn(flat, Q, 500, gmap::KnnOptions{policy}), "K=#P");
    expect_matches_oracle(flat, Q, 9, gmap::knn(flat, Q, 9, gmap::KnnOptions{policy}), "flat");
    expect_matches_oracle(line, Q, 9, gmap::knn(line, Q, 9, gmap::KnnOptions{policy}), "line");
  }
  // A query on a point of P finds it at distance 0.
  auto P = oracle::random_cloud<Scalar>(1000, 10);
  auto nn = gmap::knn(P, P, 1);
  for (Eigen::Index i = 0; i < 1000; ++i) {
    EXPECT_EQ(nn.indices(i, 0), i);
    EXPECT_EQ(nn.squared_distances(i, 0), Scalar(0));
  }
  // A clustered cloud with a far outlier (worst case for a uniform grid).
  auto cl = oracle::random_cloud<Scalar>(2000, 11, 1e-3);
  cl.row(0) << Scalar(100), Scalar(-50), Scalar(20);
  for (auto policy : kPolicies)
    expect_matches_oracle(cl, Q, 16, gmap::knn(cl, Q, 16, gmap::KnnOptions{policy}), "cluster");
}

TYPED_TEST(Knn, RigidMotionAndPermutationInvariance) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(3000, 12);
  auto Q = oracle::random_cloud<Scalar>(50, 13);
  auto nn = gmap::knn(P, Q, 16);
  // Rigid motion: the distances agree to rounding and the neighbour sets agree wherever the
  // K-th and (K+1)-th distances are separated by more than the rounding (checked per query).
  gmap::RowMatrix<Scalar> both(3050, 3);
  both << P, Q;
  auto moved = oracle::rigid(both, 4);
  auto nn_m = gmap::knn(gmap::RowMatrix<Scalar>(moved.topRows(3000)),
                        gmap::RowMatrix<Scalar>(moved.bottomRows(50)), 16);
  const Scalar tol = Scalar(64) * gmap::tol<Scalar>::eps();
  for (Eigen::Index q = 0; q < 50; ++q)
    for (Eigen::Index k = 0; k < 16; ++k) {
      EXPECT_NEAR(nn_m.squared_distances(q, k), nn.squared_distances(q, k), tol);
      EXPECT_EQ(nn_m.indices(q, k), nn.indices(q, k));
    }
  // Permutation of P: the same points, as permuted indices.
  std::vector<Eigen::Index> perm(3000);
  std::iota(perm.begin(), perm.end(), 0);
  std::mt19937 rng(14);
  std::shuffle(perm.begin(), perm.end(), rng);
  gmap::RowMatrix<Scalar> Pp(3000, 3);
  for (Eigen::Index i = 0; i < 3000; ++i) Pp.row(i) = P.row(perm[i]);
  auto nn_p = gmap::knn(Pp, Q, 16);
  for (Eigen::Index q = 0; q < 50; ++q)
    for (Eigen::Index k = 0; k < 16; ++k) {
      EXPECT_EQ(perm[nn_p.indices(q, k)], nn.indices(q, k));
      EXPECT_EQ(nn_p.squared_distances(q, k), nn.squared_distances(q, k));
    }
}

TYPED_TEST(Knn, FloatAndDoubleAgree) {
  auto Pd = oracle::random_cloud<double>(2000, 15);
  auto Qd = oracle::random_cloud<double>(40, 16);
  gmap::RowMatrix<float> Pf = Pd.cast<float>(), Qf = Qd.cast<float>();
  auto a = gmap::knn(Pd, Qd, 12);
  auto b = gmap::knn(Pf, Qf, 12);
  for (Eigen::Index q = 0; q < 40; ++q)
    for (Eigen::Index k = 0; k < 12; ++k)
      EXPECT_NEAR(double(b.squared_distances(q, k)), a.squared_distances(q, k),
                  16 * gmap::tol<float>::eps());
}

TYPED_TEST(Knn, ThreadsWorkspaceAndOutParameters) {
  using Scalar = TypeParam;
  auto P = oracle::box_surface<Scalar>(20000, 17);
  auto Q = oracle::random_cloud<Scalar>(600, 18);
  gmap::KnnWorkspace<Scalar> ws;
  gmap::IndexMatrix I1, I2;
  gmap::RowMatrix<Scalar> D1, D2;
  for (auto policy : {gmap::KnnPolicy::brute_force, gmap::KnnPolicy::grid}) {
    gmap::knn(P, Q, 24, I1, D1, ws, gmap::KnnOptions{policy, 1});
    gmap::knn(P, Q, 24, I2, D2, ws, gmap::KnnOptions{policy, 2});
    EXPECT_TRUE(I1 == I2);
    EXPECT_TRUE(D1 == D2);
    const Scalar* before = ws.x.data();
    const Eigen::Index* out_before = I2.data();
    gmap::knn(P, Q, 24, I2, D2, ws, gmap::KnnOptions{policy, 2});
    EXPECT_EQ(ws.x.data(), before);
    EXPECT_EQ(I2.data(), out_before);
  }
  // int indices work too.
  Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Ii;
  gmap::knn(P, Q, 24, Ii, D2, ws);
  EXPECT_TRUE(Ii.template cast<Eigen::Index>() == I1);
}

TYPED_TEST(Knn, ErrorPaths) {
  using Scalar = TypeParam;
  auto P = oracle::random_cloud<Scalar>(10, 19);
  auto expect_error = [](auto&& call, const char* what) {
    try {
      call();
      ADD_FAILURE() << "no throw: " << what;
    } catch (const gmap::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("[gmap] knn: "), std::string::npos) << e.what();
    }
  };
  expect_error([&] { gmap::knn(P, P, 11); }, "K > #P");
  expect_error([&] { gmap::knn(P, P, 0); }, "K < 1");
  expect_error([&] { gmap::knn(gmap::RowMatrix<Scalar>(0, 3), P, 1); }, "empty P");
  expect_error([&] { gmap::knn(P, gmap::RowMatrix<Scalar>(0, 3), 1); }, "empty Q");
  expect_error([&] { gmap::knn(gmap::RowMatrix<Scalar>::Zero(10, 4), P, 1); }, "4 columns");
  expect_error([&] { gmap::knn(P, gmap::RowMatrix<Scalar>::Zero(3, 2), 1); }, "Q 2 columns");
  auto bad = P;
  bad(2, 2) = std::numeric_limits<Scalar>::quiet_NaN();
  expect_error([&] { gmap::knn(bad, P, 1); }, "NaN in P");
  expect_error([&] { gmap::knn(P, bad, 1); }, "NaN in Q");
  bad(2, 2) = -std::numeric_limits<Scalar>::infinity();
  expect_error([&] { gmap::knn(P, bad, 1); }, "inf in Q");
}

#ifdef GMAP_KNN_HAS_AVX512
// The AVX-512 selection (native build only) against std::sort of the same keys, for every path:
// the exact small lists (K ≤ 4), the lane extraction (5 ≤ K ≤ 64) and its fallback when one
// lane holds most of the K best (every 8th candidate nearest), and the threshold path (K > 64).
TEST(KnnAvx512, BlockSelectionMatchesSort) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  for (Eigen::Index n : {1, 7, 8, 9, 64, 230, 1000})
    for (Eigen::Index K : {1, 3, 4, 5, 8, 16, 32, 33, 64, 65, 128})
      for (int layout = 0; layout < 3; ++layout) {
        if (K > n) continue;
        std::vector<float> d(static_cast<std::size_t>(n));
        std::vector<Eigen::Index> ids(static_cast<std::size_t>(n));
        for (Eigen::Index j = 0; j < n; ++j) {
          ids[std::size_t(j)] = (j * 7919) % 100003;  // unique, not sorted
          d[std::size_t(j)] = layout == 0   ? u(rng)
                              : layout == 1 ? float(int(u(rng) * 4))  // many equal distances
                                            : (j % 8 == 0 ? 0.f : 1.f) + u(rng) * 0.5f;
        }
        std::vector<std::uint64_t> want(static_cast<std::size_t>(n)),
            got(static_cast<std::size_t>(K)), scratch(static_cast<std::size_t>(n) + 8);
        for (Eigen::Index j = 0; j < n; ++j)
          want[std::size_t(j)] =
              gmap::detail::KnnKey<float>::make(d[std::size_t(j)], ids[std::size_t(j)]);
        std::sort(want.begin(), want.end());
        gmap::detail::knn_select_block_avx512(d.data(), ids.data(), n, K, scratch.data(),
                                              got.data());
        for (Eigen::Index k = 0; k < K; ++k)
          ASSERT_EQ(got[std::size_t(k)], want[std::size_t(k)])
              << "n " << n << " K " << K << " layout " << layout << " k " << k;
      }
}
#endif
