/// @file
/// gmap::model::group_instances: Seg-Net's per-point outputs (movability, part class, offset to
/// the part centroid) to part instances, by grouping the movable points shifted by their offsets
/// (PointGroup, Jiang et al. 2020); see seg_net.hpp for why instances are found this way.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"

namespace gmap::model {

/// What group_instances found.
struct InstanceGroups {
  std::vector<int> labels;          ///< N' labels: 0 static, k ≥ 1 instance k (largest first)
  std::vector<int> classes;         ///< per instance k − 1: its majority part class γ (≥ 1)
  std::vector<Eigen::Index> sizes;  ///< per instance: its number of points
};

/// Groups movable points into instances: a point is movable when its movability logit is > 0;
/// movable points are moved by their predicted offsets (onto their part's centroid) and linked
/// when closer than `radius`; connected groups of at least `min_points` points become instances
/// (largest first), smaller ones are labelled static. Each instance's class is the most frequent
/// argmax of the non-static classes of γ among its points.
/// @param[in] Y        N' × 3 points (normalized frame)
/// @param[in] movable  N' × 1 movability logits τ
/// @param[in] part     N' × C class logits γ (C ≥ 2, class 0 static)
/// @param[in] offset   N' × 3 predicted offsets to the part centroid
/// @param[in] radius   linking distance, > 0 (normalized units)
/// @param[in] min_points smallest instance kept, ≥ 1
/// @throws gmap::invalid_argument for mismatched shapes or bad parameters
template <class DY, class DM, class DP, class DO>
InstanceGroups group_instances(const Eigen::MatrixBase<DY>& Y, const Eigen::MatrixBase<DM>& movable,
                               const Eigen::MatrixBase<DP>& part,
                               const Eigen::MatrixBase<DO>& offset, double radius,
                               Eigen::Index min_points) {
  constexpr const char* fn = "group_instances";
  const Eigen::Index n = Y.rows();
  if (Y.cols() != 3 || movable.rows() != n || movable.cols() != 1 || part.rows() != n ||
      part.cols() < 2 || offset.rows() != n || offset.cols() != 3)
    detail::raise<invalid_argument>(
        fn, "shapes do not agree: Y ", n, "x", Y.cols(), ", movable ", movable.rows(), "x",
        movable.cols(), ", part ", part.rows(), "x", part.cols(), ", offset ", offset.rows(), "x",
        offset.cols(), "; pass N' × 3, N' × 1, N' × C (C ≥ 2) and N' × 3");
  if (!(radius > 0) || min_points < 1)
    detail::raise<invalid_argument>(fn, "need radius > 0 and min_points ≥ 1");
  InstanceGroups out;
  out.labels.assign(std::size_t(n), 0);
  std::vector<Eigen::Index> idx;
  std::vector<Eigen::Vector3d> q;
  for (Eigen::Index i = 0; i < n; ++i)
    if (double(movable(i, 0)) > 0.0) {
      idx.push_back(i);
      q.push_back(Eigen::Vector3d(double(Y(i, 0) + offset(i, 0)), double(Y(i, 1) + offset(i, 1)),
                                  double(Y(i, 2) + offset(i, 2))));
      if (!q.back().allFinite())
        detail::raise<invalid_argument>(fn, "point ", i, " has a non-finite shifted position");
    }
  // Uniform hash grid of cell = radius: neighbours lie in the 27 surrounding cells.
  auto key = [&](const Eigen::Vector3d& p, int dx, int dy, int dz) {
    const auto c = [&](double v, int d) {
      return std::int64_t(std::floor(v / radius)) + d + (std::int64_t(1) << 20);
    };
    return (c(p.x(), dx) << 42) ^ (c(p.y(), dy) << 21) ^ c(p.z(), dz);
  };
  std::unordered_map<std::int64_t, std::vector<std::size_t>> grid;
  for (std::size_t j = 0; j < q.size(); ++j) grid[key(q[j], 0, 0, 0)].push_back(j);
  std::vector<int> comp(q.size(), -1);
  std::vector<std::vector<std::size_t>> groups;
  const double r2 = radius * radius;
  for (std::size_t s = 0; s < q.size(); ++s) {
    if (comp[s] >= 0) continue;
    const int id = int(groups.size());
    groups.emplace_back();
    std::vector<std::size_t> stack{s};
    comp[s] = id;
    while (!stack.empty()) {
      const std::size_t a = stack.back();
      stack.pop_back();
      groups.back().push_back(a);
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            auto it = grid.find(key(q[a], dx, dy, dz));
            if (it == grid.end()) continue;
            for (std::size_t b : it->second)
              if (comp[b] < 0 && (q[a] - q[b]).squaredNorm() <= r2) {
                comp[b] = id;
                stack.push_back(b);
              }
          }
    }
  }
  std::stable_sort(groups.begin(), groups.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  for (const auto& g : groups) {
    if (Eigen::Index(g.size()) < min_points) break;
    const int label = int(out.sizes.size()) + 1;
    std::vector<Eigen::Index> votes(std::size_t(part.cols()), 0);
    for (std::size_t j : g) {
      const Eigen::Index i = idx[j];
      out.labels[std::size_t(i)] = label;
      Eigen::Index best = 1;
      for (Eigen::Index c = 2; c < part.cols(); ++c)
        if (part(i, c) > part(i, best)) best = c;
      ++votes[std::size_t(best)];
    }
    out.classes.push_back(int(std::max_element(votes.begin() + 1, votes.end()) - votes.begin()));
    out.sizes.push_back(Eigen::Index(g.size()));
  }
  return out;
}

}  // namespace gmap::model
