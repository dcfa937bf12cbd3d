/// @file
/// Instance segmentation IoU for GMAP's Seg-Net, whose part labels are instances (0 static,
/// k ≥ 1 the k-th part) with no fixed meaning across clouds: predicted instances are matched to
/// the true ones before the IoU of the paper's Table 1 "Segmentation (mIoU)" is taken.
#pragma once

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "gmap/core/error.hpp"

namespace gmap::metrics {

/// The matching instance_miou used: for each true label t, the predicted label matched to it
/// (−1 if none) and the IoU.
struct InstanceMatch {
  std::vector<int> matched;  ///< per true label 0..T
  std::vector<double> iou;   ///< per true label 0..T (0 when unmatched or absent)
  double miou = 0;           ///< mean IoU over the true labels present in the cloud
};

/// Matches predicted to true instances greedily by IoU (the largest IoU first; each predicted
/// and each true label used once; static 0 matches static 0 only), then averages the IoU over
/// the true labels that have points (static included). Greedy matching equals the optimal
/// (Hungarian) one whenever every IoU > 0.5, the regime of a usable segmentation, since then each
/// true instance has at most one prediction overlapping it by more than half.
/// @param[in] pred   #P predicted labels ≥ 0
/// @param[in] truth  #P true labels ≥ 0
/// @throws gmap::invalid_argument for sizes that differ, no points, or a negative label
inline InstanceMatch instance_miou(std::span<const int> pred, std::span<const int> truth) {
  constexpr const char* fn = "instance_miou";
  if (pred.size() != truth.size() || pred.empty())
    detail::raise<invalid_argument>(fn, "got ", pred.size(), " predicted and ", truth.size(),
                                    " true labels; pass one of each per point (at least one)");
  int P = 0, T = 0;
  for (std::size_t i = 0; i < pred.size(); ++i) {
    if (pred[i] < 0 || truth[i] < 0)
      detail::raise<invalid_argument>(fn, "negative label at point ", i,
                                      "; use 0 for static and k ≥ 1 for instances");
    P = std::max(P, pred[i]);
    T = std::max(T, truth[i]);
  }
  const std::size_t np1 = std::size_t(P) + 1, nt1 = std::size_t(T) + 1;
  std::vector<std::int64_t> inter(nt1 * np1, 0), np(np1, 0), nt(nt1, 0);
  for (std::size_t i = 0; i < pred.size(); ++i) {
    ++inter[std::size_t(truth[i]) * np1 + std::size_t(pred[i])];
    ++np[std::size_t(pred[i])];
    ++nt[std::size_t(truth[i])];
  }
  struct Pair {
    double iou;
    int t, p;
  };
  std::vector<Pair> pairs;
  for (std::size_t t = 0; t < nt1; ++t)
    for (std::size_t p = 0; p < np1; ++p) {
      if ((t == 0) != (p == 0)) continue;
      const std::int64_t i = inter[t * np1 + p], u = nt[t] + np[p] - i;
      if (i > 0) pairs.push_back({double(i) / double(u), int(t), int(p)});
    }
  std::stable_sort(pairs.begin(), pairs.end(),
                   [](const Pair& a, const Pair& b) { return a.iou > b.iou; });
  InstanceMatch m;
  m.matched.assign(nt1, -1);
  m.iou.assign(nt1, 0.0);
  std::vector<bool> used(np1, false);
  for (const auto& q : pairs)
    if (m.matched[std::size_t(q.t)] < 0 && !used[std::size_t(q.p)]) {
      m.matched[std::size_t(q.t)] = q.p;
      used[std::size_t(q.p)] = true;
      m.iou[std::size_t(q.t)] = q.iou;
    }
  int present = 0;
  for (std::size_t t = 0; t < nt1; ++t)
    if (nt[t] > 0) m.miou += m.iou[t], ++present;
  m.miou /= double(present);
  return m;
}

}  // namespace gmap::metrics
