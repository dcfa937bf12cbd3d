// instance_miou against a brute-force oracle: the best assignment over all permutations of
// predicted labels (small label counts), which equals the greedy one when IoUs exceed 0.5, and
// hand-checked cases (relabelled perfect prediction, a split part, a missed part).
#include "gmap/metrics/instance_iou.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include "error_check.hpp"

namespace {

// Max over injective maps of true movable labels to predicted movable labels of the mean IoU.
double brute_force_miou(const std::vector<int>& pred, const std::vector<int>& truth) {
  const int P = *std::max_element(pred.begin(), pred.end());
  const int T = *std::max_element(truth.begin(), truth.end());
  auto iou = [&](int t, int p) {
    long i = 0, u = 0;
    for (std::size_t k = 0; k < pred.size(); ++k) {
      const bool a = truth[k] == t, b = pred[k] == p;
      i += a && b;
      u += a || b;
    }
    return u ? double(i) / double(u) : 0.0;
  };
  std::vector<int> cand(std::size_t(std::max(P, T)));
  std::iota(cand.begin(), cand.end(), 1);  // predicted labels 1..max (absent ones give IoU 0)
  double best = 0;
  std::vector<bool> present(std::size_t(T) + 1, false);
  for (int t : truth) present[std::size_t(t)] = true;
  do {
    double s = present[0] ? iou(0, 0) : 0;
    int n = present[0];
    for (int t = 1; t <= T; ++t)
      if (present[std::size_t(t)]) s += iou(t, cand[std::size_t(t - 1)]), ++n;
    best = std::max(best, s / n);
  } while (std::next_permutation(cand.begin(), cand.end()));
  return best;
}

}  // namespace

TEST(InstanceMiou, RelabelledPerfectPredictionIsOne) {
  const std::vector<int> truth{0, 0, 1, 1, 2, 2, 2};
  const std::vector<int> pred{0, 0, 2, 2, 1, 1, 1};
  const auto m = gmap::metrics::instance_miou(pred, truth);
  EXPECT_DOUBLE_EQ(m.miou, 1.0);
  EXPECT_EQ(m.matched[1], 2);
  EXPECT_EQ(m.matched[2], 1);
}

TEST(InstanceMiou, SplitAndMissedParts) {
  // Part 1 split in two predictions (IoU 2/4 for the larger half), part 2 missed (labelled 0).
  const std::vector<int> truth{0, 0, 1, 1, 1, 1, 2, 2};
  const std::vector<int> pred{0, 0, 1, 1, 3, 3, 0, 0};
  const auto m = gmap::metrics::instance_miou(pred, truth);
  EXPECT_DOUBLE_EQ(m.iou[0], 2.0 / 4.0);  // static: 2 right, 2 predicted static are part 2
  EXPECT_DOUBLE_EQ(m.iou[1], 2.0 / 4.0);
  EXPECT_DOUBLE_EQ(m.iou[2], 0.0);
  EXPECT_DOUBLE_EQ(m.miou, (0.5 + 0.5 + 0.0) / 3.0);
}

TEST(InstanceMiou, MatchesBruteForceWhenPredictionsAreGood) {
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    const int T = 1 + int(rng() % 4);
    std::vector<int> truth(200), pred(200);
    std::vector<int> perm(static_cast<std::size_t>(T));
    std::iota(perm.begin(), perm.end(), 1);
    std::shuffle(perm.begin(), perm.end(), rng);
    for (std::size_t i = 0; i < truth.size(); ++i) {
      truth[i] = int(rng() % std::uint64_t(T + 1));
      pred[i] = truth[i] ? perm[std::size_t(truth[i] - 1)] : 0;
      if (rng() % 10 == 0) pred[i] = int(rng() % std::uint64_t(T + 1));  // 10% noise
    }
    EXPECT_NEAR(gmap::metrics::instance_miou(pred, truth).miou, brute_force_miou(pred, truth),
                1e-12)
        << "trial " << trial;
  }
}

TEST(InstanceMiou, BadInput) {
  const std::vector<int> a{0, 1}, b{0}, neg{0, -1};
  gmap::test::expect_error([&] { gmap::metrics::instance_miou(a, b); }, "instance_miou",
                           "one of each per point");
  gmap::test::expect_error([&] { gmap::metrics::instance_miou(neg, a); }, "instance_miou",
                           "negative label");
}
