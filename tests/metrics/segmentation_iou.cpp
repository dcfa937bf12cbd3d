// Tests of gmap/metrics/segmentation_iou.hpp: per-class IoU and mIoU against an oracle that
// counts explicit std::set intersections and unions, the dataset accumulator against the oracle
// on the concatenated dataset and on each sample, binary accuracy against a plain count, and the
// error messages.
#include "gmap/metrics/segmentation_iou.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "error_check.hpp"

template class gmap::metrics::SegmentationIoUStats<float>;  // compile every member (STYLE R10)
template class gmap::metrics::SegmentationIoUStats<double>;

namespace {

template <class T>
class SegmentationIoUTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(SegmentationIoUTest, Scalars);

using Labels = std::vector<int>;

Eigen::VectorXi to_eigen(const Labels& v) {
  Eigen::VectorXi r(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) r(static_cast<Eigen::Index>(i)) = v[i];
  return r;
}

// Oracle: IoU_k = |P_k ∩ T_k| / |P_k ∪ T_k| with P_k = {i : truth_i >= 0, pred_i = k} and
// T_k = {i : truth_i = k}, from explicit index sets; NaN for an empty union. long double.
std::vector<long double> oracle_iou(const Labels& pred, const Labels& truth, int K) {
  std::vector<long double> iou(static_cast<std::size_t>(K));
  for (int k = 0; k < K; ++k) {
    std::set<std::size_t> P, T, I, U;
    for (std::size_t i = 0; i < pred.size(); ++i) {
      if (truth[i] >= 0 && pred[i] == k) P.insert(i);
      if (truth[i] == k) T.insert(i);
    }
    std::set_intersection(P.begin(), P.end(), T.begin(), T.end(), std::inserter(I, I.end()));
    std::set_union(P.begin(), P.end(), T.begin(), T.end(), std::inserter(U, U.end()));
    iou[static_cast<std::size_t>(k)] =
        U.empty() ? std::numeric_limits<long double>::quiet_NaN()
                  : static_cast<long double>(I.size()) / static_cast<long double>(U.size());
  }
  return iou;
}

long double oracle_mean(const std::vector<long double>& iou) {
  long double sum = 0;
  int present = 0;
  for (long double v : iou)
    if (!std::isnan(v)) sum += v, ++present;
  return present == 0 ? std::numeric_limits<long double>::quiet_NaN() : sum / present;
}

// A random labelling: N points, K classes, a fraction of ignored truths (-1) and of missing
// predictions (-1 or -7), and labels drawn from a random subset of the classes so that some
// classes are absent.
void random_labels(std::mt19937& rng, int N, int K, Labels& pred, Labels& truth) {
  std::uniform_real_distribution<double> u(0, 1);
  std::uniform_int_distribution<int> cls(0, K - 1);
  std::vector<int> used;
  for (int k = 0; k < K; ++k)
    if (u(rng) < 0.7) used.push_back(k);
  if (used.empty()) used.push_back(cls(rng));
  std::uniform_int_distribution<std::size_t> pick(0, used.size() - 1);
  pred.resize(static_cast<std::size_t>(N));
  truth.resize(static_cast<std::size_t>(N));
  for (int i = 0; i < N; ++i) {
    const int t = used[pick(rng)];
    truth[static_cast<std::size_t>(i)] = u(rng) < 0.1 ? -1 : t;
    const double r = u(rng);
    pred[static_cast<std::size_t>(i)] = r < 0.6 ? t : (r < 0.95 ? cls(rng) : (r < 0.98 ? -1 : -7));
  }
}

using gmap::test::expect_error;

TYPED_TEST(SegmentationIoUTest, HandExample) {
  using S = TypeParam;
  // class 0: P = {0, 1}, T = {0} -> 1/2; class 1: P = {2, 3}, T = {1, 2, 3} -> 2/3;
  // class 2: its only prediction (point 4) has an ignored truth -> absent; class 3 absent.
  const Eigen::VectorXi pred = to_eigen({0, 0, 1, 1, 2});
  const Eigen::VectorXi truth = to_eigen({0, 1, 1, 1, -1});
  Eigen::Matrix<S, Eigen::Dynamic, 1> iou;
  EXPECT_EQ(gmap::metrics::segmentation_iou(pred, truth, 4, iou), 2);
  ASSERT_EQ(iou.size(), 4);
  EXPECT_NEAR(iou(0), S(0.5), gmap::tol<S>::eps());
  EXPECT_NEAR(iou(1), S(2) / S(3), gmap::tol<S>::eps());
  EXPECT_TRUE(std::isnan(iou(2)));
  EXPECT_TRUE(std::isnan(iou(3)));
  EXPECT_NEAR((gmap::metrics::mean_segmentation_iou<S>(pred, truth, 4)), S(7) / S(12),
              S(2) * gmap::tol<S>::eps());
  // A negative prediction on an evaluated point is a miss, not an ignored point.
  EXPECT_NEAR((gmap::metrics::segmentation_iou<S>(to_eigen({-1, 0}), to_eigen({0, 0}), 1)(0)),
              S(0.5), gmap::tol<S>::eps());
  // Nothing evaluated: every class absent, the mean is NaN.
  EXPECT_TRUE(std::isnan(
      (gmap::metrics::mean_segmentation_iou<S>(to_eigen({0, 1}), to_eigen({-1, -1}), 2))));
  EXPECT_TRUE(std::isnan(
      (gmap::metrics::mean_segmentation_iou<S>(Eigen::VectorXi(), Eigen::VectorXi(), 3))));
}

TYPED_TEST(SegmentationIoUTest, RandomAgainstSetOracle) {
  using S = TypeParam;
  std::mt19937 rng(101);
  std::uniform_int_distribution<int> Ndist(0, 150), Kdist(1, 8);
  for (int trial = 0; trial < 300; ++trial) {
    const int N = Ndist(rng), K = Kdist(rng);
    Labels pred, truth;
    random_labels(rng, N, K, pred, truth);
    const auto ref = oracle_iou(pred, truth, K);
    const auto iou = gmap::metrics::segmentation_iou<S>(to_eigen(pred), to_eigen(truth), K);
    ASSERT_EQ(iou.size(), K);
    for (int k = 0; k < K; ++k) {
      if (std::isnan(ref[static_cast<std::size_t>(k)])) {
        EXPECT_TRUE(std::isnan(iou(k))) << "trial " << trial << " class " << k;
      } else {
        // One division in double then one rounding to S: 2 ulps of S.
        EXPECT_NEAR(static_cast<long double>(iou(k)), ref[static_cast<std::size_t>(k)],
                    2 * gmap::tol<S>::eps())
            << "trial " << trial << " class " << k;
      }
    }
    const long double mref = oracle_mean(ref);
    const S m = gmap::metrics::mean_segmentation_iou<S>(to_eigen(pred), to_eigen(truth), K);
    if (std::isnan(mref)) {
      EXPECT_TRUE(std::isnan(m));
    } else {
      // A sum of at most 8 values in [0, 1] and a division: 16 ulps.
      EXPECT_NEAR(static_cast<long double>(m), mref, 16 * gmap::tol<S>::eps());
    }
  }
}

TYPED_TEST(SegmentationIoUTest, PerfectAndPermutedAndOtherLabelTypes) {
  using S = TypeParam;
  std::mt19937 rng(102);
  Labels pred, truth;
  random_labels(rng, 120, 6, pred, truth);
  // Perfect prediction: IoU 1 for every class present in the truth, exactly.
  const auto perfect = gmap::metrics::segmentation_iou<S>(to_eigen(truth), to_eigen(truth), 6);
  const auto ref = oracle_iou(truth, truth, 6);
  for (int k = 0; k < 6; ++k) {
    if (std::isnan(ref[static_cast<std::size_t>(k)])) continue;
    EXPECT_EQ(perfect(k), S(1));
  }
  // Permuting the points permutes nothing in the result.
  std::vector<std::size_t> perm(pred.size());
  for (std::size_t i = 0; i < perm.size(); ++i) perm[i] = i;
  std::shuffle(perm.begin(), perm.end(), rng);
  Labels pp(pred.size()), tp(truth.size());
  for (std::size_t i = 0; i < perm.size(); ++i) pp[i] = pred[perm[i]], tp[i] = truth[perm[i]];
  const auto a = gmap::metrics::segmentation_iou<S>(to_eigen(pred), to_eigen(truth), 6);
  const auto b = gmap::metrics::segmentation_iou<S>(to_eigen(pp), to_eigen(tp), 6);
  for (int k = 0; k < 6; ++k) EXPECT_TRUE(a(k) == b(k) || (std::isnan(a(k)) && std::isnan(b(k))));
  // 64-bit labels in a row vector and 8-bit unsigned labels give the same numbers.
  const Eigen::Matrix<std::int64_t, 1, Eigen::Dynamic> p64 =
      to_eigen(pred).cast<std::int64_t>().transpose();
  const Eigen::Matrix<std::int64_t, 1, Eigen::Dynamic> t64 =
      to_eigen(truth).cast<std::int64_t>().transpose();
  const auto c = gmap::metrics::segmentation_iou<S>(p64, t64, 6);
  for (int k = 0; k < 6; ++k) EXPECT_TRUE(a(k) == c(k) || (std::isnan(a(k)) && std::isnan(c(k))));
  Labels pu = pred, tu = truth;
  for (auto& v : pu) v = v < 0 ? 0 : v;  // unsigned labels cannot be negative
  for (auto& v : tu) v = v < 0 ? 0 : v;
  const auto ru = oracle_iou(pu, tu, 6);
  const auto d = gmap::metrics::segmentation_iou<S>(to_eigen(pu).cast<std::uint8_t>().eval(),
                                                    to_eigen(tu).cast<std::uint8_t>().eval(), 6);
  for (int k = 0; k < 6; ++k) {
    if (std::isnan(ru[static_cast<std::size_t>(k)])) continue;
    EXPECT_NEAR(static_cast<long double>(d(k)), ru[static_cast<std::size_t>(k)],
                2 * gmap::tol<S>::eps());
  }
}

TYPED_TEST(SegmentationIoUTest, AccumulatorAgainstOracle) {
  using S = TypeParam;
  std::mt19937 rng(103);
  const int K = 5;
  std::uniform_int_distribution<int> Ndist(0, 80);
  gmap::metrics::SegmentationIoUStats<S> all(K), first(K), second(K);
  Labels cat_pred, cat_truth;                // the concatenated dataset
  std::vector<long double> class_sum(K, 0);  // per-sample oracle sums
  std::vector<int> class_n(K, 0);
  long double miou_sum = 0;
  int scored = 0;
  std::int64_t evaluated = 0, correct = 0;
  std::vector<std::vector<std::int64_t>> confusion(K, std::vector<std::int64_t>(K, 0));
  const int samples = 60;
  for (int s = 0; s < samples; ++s) {
    Labels pred, truth;
    random_labels(rng, s == 7 ? 0 : Ndist(rng), K, pred, truth);  // sample 7 is empty
    all.add(to_eigen(pred), to_eigen(truth));
    (s % 2 == 0 ? first : second).add(to_eigen(pred), to_eigen(truth));
    cat_pred.insert(cat_pred.end(), pred.begin(), pred.end());
    cat_truth.insert(cat_truth.end(), truth.begin(), truth.end());
    const auto ref = oracle_iou(pred, truth, K);
    for (int k = 0; k < K; ++k)
      if (!std::isnan(ref[static_cast<std::size_t>(k)]))
        class_sum[static_cast<std::size_t>(k)] += ref[static_cast<std::size_t>(k)],
            ++class_n[static_cast<std::size_t>(k)];
    const long double m = oracle_mean(ref);
    if (!std::isnan(m)) miou_sum += m, ++scored;
    for (std::size_t i = 0; i < pred.size(); ++i) {
      if (truth[i] < 0) continue;
      ++evaluated;
      if (pred[i] == truth[i]) ++correct;
      if (pred[i] >= 0)
        ++confusion[static_cast<std::size_t>(truth[i])][static_cast<std::size_t>(pred[i])];
    }
  }
  gmap::metrics::SegmentationIoUStats<S> merged(K);
  merged.merge(first);
  merged.merge(second);
  for (const auto* st : {&all, &merged}) {
    EXPECT_EQ(st->num_classes(), K);
    EXPECT_EQ(st->num_samples(), samples);
    EXPECT_EQ(st->num_scored_samples(), scored);
    EXPECT_EQ(st->num_points(), evaluated);
    for (int t = 0; t < K; ++t)
      for (int p = 0; p < K; ++p)
        EXPECT_EQ(st->confusion()(t, p),
                  confusion[static_cast<std::size_t>(t)][static_cast<std::size_t>(p)]);
    // Dataset-accumulated: the oracle on the concatenation of all samples.
    const auto ref = oracle_iou(cat_pred, cat_truth, K);
    const auto iou = st->iou();
    for (int k = 0; k < K; ++k) {
      EXPECT_EQ(st->present(k), !std::isnan(ref[static_cast<std::size_t>(k)]));
      if (std::isnan(ref[static_cast<std::size_t>(k)]))
        EXPECT_TRUE(std::isnan(iou(k)));
      else
        EXPECT_NEAR(static_cast<long double>(iou(k)), ref[static_cast<std::size_t>(k)],
                    2 * gmap::tol<S>::eps());
    }
    EXPECT_NEAR(static_cast<long double>(st->mean_iou()), oracle_mean(ref),
                4 * gmap::tol<S>::eps());  // 5 terms summed in double, one rounding to S
    // Per-sample-averaged.
    EXPECT_NEAR(static_cast<long double>(st->sample_mean_iou()), miou_sum / scored,
                4 * gmap::tol<S>::eps());
    const auto sc = st->sample_class_iou();
    for (int k = 0; k < K; ++k) {
      const std::size_t kk = static_cast<std::size_t>(k);
      if (class_n[kk] == 0)
        EXPECT_TRUE(std::isnan(sc(k)));
      else
        EXPECT_NEAR(static_cast<long double>(sc(k)), class_sum[kk] / class_n[kk],
                    4 * gmap::tol<S>::eps());
    }
    EXPECT_NEAR(static_cast<long double>(st->accuracy()),
                static_cast<long double>(correct) / evaluated, 2 * gmap::tol<S>::eps());
  }
  // The two conventions really differ on this data (so neither test above is vacuous).
  EXPECT_GT(std::abs(all.mean_iou() - all.sample_mean_iou()), S(1e-3));

  all.reset();
  EXPECT_EQ(all.num_classes(), K);
  EXPECT_EQ(all.num_samples(), 0);
  EXPECT_EQ(all.num_points(), 0);
  EXPECT_TRUE(std::isnan(all.mean_iou()));
  EXPECT_TRUE(std::isnan(all.sample_mean_iou()));
  EXPECT_TRUE(std::isnan(all.accuracy()));
  EXPECT_FALSE(all.present(0));
  EXPECT_THROW(all.present(K), gmap::testing::assertion_failure);
}

TYPED_TEST(SegmentationIoUTest, AccumulatorCountsUnpredictedPoints) {
  using S = TypeParam;
  gmap::metrics::SegmentationIoUStats<S> st(3);
  st.add(to_eigen({-1, 0, 2, 2, -5}), to_eigen({0, 0, 1, 2, -1}));
  EXPECT_EQ(st.num_points(), 4);
  EXPECT_EQ(st.unpredicted()(0), 1);
  EXPECT_EQ(st.unpredicted()(1), 0);
  EXPECT_EQ(st.confusion()(1, 2), 1);
  const auto iou = st.iou();
  EXPECT_NEAR(iou(0), S(0.5), gmap::tol<S>::eps());  // P = {1}, T = {0, 1}
  EXPECT_EQ(iou(1), S(0));                           // P = {}, T = {2}
  EXPECT_NEAR(iou(2), S(0.5), gmap::tol<S>::eps());  // P = {2, 3}, T = {3}
  EXPECT_NEAR(st.accuracy(), S(0.5), gmap::tol<S>::eps());
}

TYPED_TEST(SegmentationIoUTest, BinaryAccuracy) {
  using S = TypeParam;
  std::mt19937 rng(104);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 50; ++trial) {
    const int N = 1 + trial * 7;
    Labels pred(static_cast<std::size_t>(N)), truth(static_cast<std::size_t>(N));
    std::int64_t evaluated = 0, correct = 0;
    gmap::metrics::SegmentationIoUStats<S> st(2);
    for (std::size_t i = 0; i < pred.size(); ++i) {
      truth[i] = u(rng) < 0.15 ? -1 : (u(rng) < 0.3 ? 1 : 0);
      pred[i] = u(rng) < 0.05 ? -1 : (u(rng) < 0.8 ? truth[i] : 1 - truth[i]);
      if (pred[i] < -1 || pred[i] > 1) pred[i] = 0;  // 1 - (-1) = 2: keep flags in range
      if (truth[i] < 0) continue;
      ++evaluated;
      if (pred[i] == truth[i]) ++correct;
    }
    st.add(to_eigen(pred), to_eigen(truth));
    const S acc = gmap::metrics::binary_accuracy<S>(to_eigen(pred), to_eigen(truth));
    if (evaluated == 0) {
      EXPECT_TRUE(std::isnan(acc));
      continue;
    }
    const long double ref = static_cast<long double>(correct) / evaluated;
    EXPECT_NEAR(static_cast<long double>(acc), ref, 2 * gmap::tol<S>::eps());
    EXPECT_NEAR(static_cast<long double>(st.accuracy()), ref, 2 * gmap::tol<S>::eps());
  }
  // bool masks work too.
  Eigen::Matrix<bool, Eigen::Dynamic, 1> bp(4), bt(4);
  bp << true, false, true, true;
  bt << true, true, true, false;
  EXPECT_NEAR((gmap::metrics::binary_accuracy<S>(bp, bt)), S(0.5), gmap::tol<S>::eps());
  EXPECT_TRUE(std::isnan((gmap::metrics::binary_accuracy<S>(to_eigen({1}), to_eigen({-1})))));
}

TYPED_TEST(SegmentationIoUTest, ErrorMessages) {
  using S = TypeParam;
  using gmap::metrics::segmentation_iou;
  const Eigen::VectorXi a = to_eigen({0, 1, 2}), b = to_eigen({0, 1});
  expect_error([&] { segmentation_iou<S>(a, b, 3); }, "segmentation_iou", "one predicted");
  expect_error([&] { segmentation_iou<S>(a, a, 2); }, "segmentation_iou", "truth(2) = 2");
  expect_error(
      [&] {
        segmentation_iou<S>(a, to_eigen({0, 1, 0}), 2);
      },
      "segmentation_iou", "pred(2) = 2");
  expect_error([&] { segmentation_iou<S>(a, a, 0); }, "segmentation_iou", "K >= 1");
  expect_error([&] { segmentation_iou<S>(a, a, -3); }, "segmentation_iou", "K = -3");
  const Eigen::MatrixXi m = Eigen::MatrixXi::Zero(2, 3);
  expect_error([&] { segmentation_iou<S>(m, m, 2); }, "segmentation_iou", "#N label vector");
  expect_error([&] { gmap::metrics::mean_segmentation_iou<S>(a, b, 3); }, "segmentation_iou",
               "one predicted");
  expect_error([&] { gmap::metrics::binary_accuracy<S>(a, a); }, "binary_accuracy", "K = 2");
  expect_error([&] { gmap::metrics::binary_accuracy<S>(b, a); }, "binary_accuracy",
               "one predicted");
  expect_error([] { gmap::metrics::SegmentationIoUStats<S> st(0); }, "SegmentationIoUStats",
               "K >= 1");
  gmap::metrics::SegmentationIoUStats<S> st(2);
  expect_error([&] { st.add(a, a); }, "SegmentationIoUStats::add", ">= K = 2");
  EXPECT_EQ(st.num_samples(), 0);  // unchanged after a throw
  EXPECT_EQ(st.num_points(), 0);
  gmap::metrics::SegmentationIoUStats<S> other(3);
  expect_error([&] { st.merge(other); }, "SegmentationIoUStats::merge", "same K");
  // Errors derive from the std type.
  EXPECT_THROW(segmentation_iou<S>(a, b, 3), std::invalid_argument);
}

}  // namespace
