// Test-only helpers for the geometry tests: seeded random clouds, rigid motions, and the plain
// O(N·S) / O(N·Q) oracles the kernels are checked against (written as directly as possible).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "gmap/backend/backend.hpp"

namespace oracle {

template <class Scalar>
gmap::RowMatrix<Scalar> random_cloud(Eigen::Index n, unsigned seed, double extent = 1.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-extent, extent);
  gmap::RowMatrix<Scalar> P(n, 3);
  for (Eigen::Index i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) P(i, c) = Scalar(u(rng));
  return P;
}

/// Points on the surface of a box (a "cabinet"): a 2-D manifold, the shape real scans have.
template <class Scalar>
gmap::RowMatrix<Scalar> box_surface(Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_int_distribution<int> face(0, 5);
  const double half[3] = {0.4, 0.3, 0.8};
  gmap::RowMatrix<Scalar> P(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    int f = face(rng);
    int a = f / 2;
    for (int c = 0; c < 3; ++c) P(i, c) = Scalar(u(rng) * half[c]);
    P(i, a) = Scalar((f % 2 ? 1 : -1) * half[a]);
  }
  return P;
}

/// A random proper rigid motion applied to every row.
template <class Scalar>
gmap::RowMatrix<Scalar> rigid(const gmap::RowMatrix<Scalar>& P, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  q.normalize();
  Eigen::Vector3d t(g(rng), g(rng), g(rng));
  gmap::RowMatrix<Scalar> out(P.rows(), 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    out.row(i) =
        (q * P.row(i).transpose().template cast<double>() + t).transpose().template cast<Scalar>();
  return out;
}

/// dx·dx + dy·dy + dz·dz, evaluated in this order.
template <class Scalar>
Scalar sq(const gmap::RowMatrix<Scalar>& A, Eigen::Index i, const gmap::RowMatrix<Scalar>& B,
          Eigen::Index j) {
  Scalar dx = A(i, 0) - B(j, 0), dy = A(i, 1) - B(j, 1), dz = A(i, 2) - B(j, 2);
  return dx * dx + dy * dy + dz * dz;
}

/// Classic FPS: min-distance array, argmax with the lowest index on ties, selected points
/// excluded (identical to the classic loop whenever the max distance is positive).
template <class Scalar>
std::vector<Eigen::Index> fps(const gmap::RowMatrix<Scalar>& P, Eigen::Index S, Eigen::Index seed) {
  const Eigen::Index n = P.rows();
  std::vector<Scalar> d(n, std::numeric_limits<Scalar>::infinity());
  std::vector<bool> taken(n, false);
  std::vector<Eigen::Index> out{seed};
  taken[seed] = true;
  while (Eigen::Index(out.size()) < S) {
    Eigen::Index last = out.back(), arg = -1;
    for (Eigen::Index i = 0; i < n; ++i) {
      d[i] = std::min(d[i], sq(P, i, P, last));
      if (!taken[i] && (arg < 0 || d[i] > d[arg])) arg = i;
    }
    taken[arg] = true;
    out.push_back(arg);
  }
  return out;
}

/// Brute-force KNN: sort all (distance, index) pairs of each query, keep the first K.
template <class Scalar>
void knn(const gmap::RowMatrix<Scalar>& P, const gmap::RowMatrix<Scalar>& Q, Eigen::Index K,
         std::vector<std::vector<Eigen::Index>>& I, std::vector<std::vector<Scalar>>& D) {
  I.assign(Q.rows(), {});
  D.assign(Q.rows(), {});
  std::vector<std::pair<Scalar, Eigen::Index>> all(P.rows());
  for (Eigen::Index q = 0; q < Q.rows(); ++q) {
    for (Eigen::Index j = 0; j < P.rows(); ++j) all[j] = {sq(Q, q, P, j), j};
    std::sort(all.begin(), all.end());
    for (Eigen::Index k = 0; k < K; ++k) {
      I[q].push_back(all[k].second);
      D[q].push_back(all[k].first);
    }
  }
}

}  // namespace oracle
