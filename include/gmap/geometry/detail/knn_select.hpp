/// @file
/// Buffered top-K selection shared by the knn policies: candidates below a running threshold are
/// appended to a small buffer, which is cut back to the K best (std::nth_element) whenever it
/// fills. Appends are branch-light and the threshold makes later cuts rare, so a query costs
/// far less than a heap offer per candidate.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <bit>
#include <cstdint>
#include <limits>

namespace gmap::detail {

/// A candidate neighbour; ordered by distance, then index (knn's tie rule).
template <class Scalar>
struct KnnPair {
  Scalar d;
  Eigen::Index i;
  bool operator<(const KnnPair& o) const { return d < o.d || (d == o.d && i < o.i); }
};

/// How a candidate is stored: as a KnnPair in general; for float as one 64-bit integer whose high
/// half is the distance's bit pattern (non-negative floats order like their bits) and whose low
/// half is the index, so that (distance, index) compares as a single integer.
template <class Scalar>
struct KnnKey {
  using type = KnnPair<Scalar>;
  static type make(Scalar d, Eigen::Index i) { return type{d, i}; }
  static Scalar dist(const type& k) { return k.d; }
  static Eigen::Index index(const type& k) { return k.i; }
};
template <>
struct KnnKey<float> {
  using type = std::uint64_t;
  static type make(float d, Eigen::Index i) {
    return (std::uint64_t(std::bit_cast<std::uint32_t>(d)) << 32) | std::uint64_t(std::uint32_t(i));
  }
  static float dist(type k) { return std::bit_cast<float>(std::uint32_t(k >> 32)); }
  static Eigen::Index index(type k) { return Eigen::Index(k & 0xffffffffu); }
};

/// The K best (distance, index) candidates of one query.
/// `buf` holds `cap` ≥ K + 1 keys. `tau` is an upper bound on the K-th smallest distance offered
/// so far (infinity until K candidates were cut back), so `d > tau` can never enter the result.
/// Distances are ≥ 0; with Scalar = float indices must be below 2^32.
template <class Scalar>
struct KnnSelect {
  using Key = typename KnnKey<Scalar>::type;
  Key* buf;
  Eigen::Index k, cap, m = 0;
  Scalar tau = std::numeric_limits<Scalar>::infinity();

  /// Forgets every candidate (start of a new query).
  void reset() {
    m = 0;
    tau = std::numeric_limits<Scalar>::infinity();
  }
  /// Offers point `idx` at squared distance `dist`. Equal distances are kept (the index decides).
  void offer(Scalar dist, Eigen::Index idx) {
    if (!(dist <= tau)) return;
    buf[m++] = KnnKey<Scalar>::make(dist, idx);
    if (m == cap) cut();
  }
  /// Keeps only the K best and makes `tau` the exact K-th distance. Requires m ≥ K.
  void cut() {
    std::nth_element(buf, buf + (k - 1), buf + m);
    m = k;
    tau = KnnKey<Scalar>::dist(buf[k - 1]);
  }
  /// The exact K-th smallest distance offered so far, or infinity while fewer than K.
  Scalar kth() {
    if (m < k) return std::numeric_limits<Scalar>::infinity();
    cut();
    return tau;
  }
  /// Leaves the K best sorted ascending by (distance, index) in buf[0, K). Requires m ≥ K.
  void finish() {
    if (m > k) cut();
    std::sort(buf, buf + k);
  }
  /// The j-th result after finish().
  Scalar dist(Eigen::Index j) const { return KnnKey<Scalar>::dist(buf[j]); }
  Eigen::Index index(Eigen::Index j) const { return KnnKey<Scalar>::index(buf[j]); }
};

}  // namespace gmap::detail
