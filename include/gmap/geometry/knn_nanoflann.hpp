/// @file
/// Opt-in KD-tree KNN policy on nanoflann (Debian's libnanoflann-dev): link gmap::nanoflann,
/// which defines GMAP_HAS_NANOFLANN. The core knn (gmap/geometry/knn.hpp) needs no dependency;
/// this header is the anchor the benchmarks and tests compare against.
/// Thread safety: no shared state; calls from several threads at once are safe when each passes
/// its own workspace and outputs (their parallel loops share the global pool, which runs one at
/// a time; tests/concurrency/geometry.cpp).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <memory>
#include <nanoflann.hpp>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/geometry/detail/check.hpp"
#include "gmap/geometry/knn.hpp"

namespace gmap {

namespace detail {
/// nanoflann dataset adaptor over a row-major #P by 3 buffer. Holds a pointer: the buffer
/// must outlive the index.
template <class Scalar>
struct NanoflannCloud {
  const Scalar* data = nullptr;
  std::size_t n = 0;
  std::size_t kdtree_get_point_count() const { return n; }
  Scalar kdtree_get_pt(std::size_t i, std::size_t dim) const { return data[3 * i + dim]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};
}  // namespace detail

/// A nanoflann KD-tree over a copy of P (built once, queried many times).
/// @tparam Scalar float or double
template <class Scalar>
class NanoflannKnn {
 public:
  using Tree = nanoflann::KDTreeSingleIndexAdaptor<
      nanoflann::L2_Simple_Adaptor<Scalar, detail::NanoflannCloud<Scalar>>,
      detail::NanoflannCloud<Scalar>, 3, std::size_t>;

  /// Builds the tree (leaf size 10, nanoflann's default).
  /// @param[in] P  #P by 3 points, finite, #P ≥ 1
  /// @throws gmap::invalid_argument for an empty or non-finite cloud or a column count ≠ 3
  template <class DerivedP>
  explicit NanoflannKnn(const Eigen::MatrixBase<DerivedP>& P, std::size_t leaf_size = 10)
      : points_(P.template cast<Scalar>()) {
    detail::check_cloud("NanoflannKnn", "P", P);
    cloud_.data = points_.data();
    cloud_.n = std::size_t(points_.rows());
    tree_ = std::make_unique<Tree>(3, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(leaf_size));
    tree_->buildIndex();
  }

  /// K nearest points of every query row, ascending; equal distances are reordered by index
  /// (nanoflann itself does not promise which of several equidistant points at the K-th place
  /// it keeps).
  /// @param[in]  Q  #Q by 3 queries
  /// @param[in]  K  1 ≤ K ≤ #P
  /// @param[out] indices, squared_distances  #Q by K
  /// @throws gmap::invalid_argument for bad Q or K
  template <class DerivedQ, class DerivedI, class DerivedD>
  void query(const Eigen::MatrixBase<DerivedQ>& Q, Eigen::Index K,
             Eigen::PlainObjectBase<DerivedI>& indices,
             Eigen::PlainObjectBase<DerivedD>& squared_distances) const {
    detail::knn_check("NanoflannKnn::query", points_, Q, K);
    detail::geo_resize(indices, Q.rows(), K);
    detail::geo_resize(squared_distances, Q.rows(), K);
    idx_.resize(std::size_t(K));
    dist_.resize(std::size_t(K));
    order_.resize(std::size_t(K));
    for (Eigen::Index q = 0; q < Q.rows(); ++q) {
      const Scalar qp[3] = {Scalar(Q(q, 0)), Scalar(Q(q, 1)), Scalar(Q(q, 2))};
      tree_->knnSearch(qp, std::size_t(K), idx_.data(), dist_.data());
      for (std::size_t k = 0; k < std::size_t(K); ++k) order_[k] = k;
      std::sort(order_.begin(), order_.end(), [&](std::size_t a, std::size_t b) {
        return dist_[a] < dist_[b] || (dist_[a] == dist_[b] && idx_[a] < idx_[b]);
      });
      for (Eigen::Index k = 0; k < K; ++k) {
        indices(q, k) = typename DerivedI::Scalar(idx_[order_[std::size_t(k)]]);
        squared_distances(q, k) = typename DerivedD::Scalar(dist_[order_[std::size_t(k)]]);
      }
    }
  }

 private:
  RowMatrix<Scalar> points_;
  detail::NanoflannCloud<Scalar> cloud_;
  std::unique_ptr<Tree> tree_;
  mutable std::vector<std::size_t> idx_, order_;
  mutable std::vector<Scalar> dist_;
};

/// One-shot KNN through nanoflann (build + query), same contract as gmap::knn except at ties
/// across the K-th place (see NanoflannKnn::query).
/// @param[in] P  #P by 3 points
/// @param[in] Q  #Q by 3 queries
/// @param[in] K  1 ≤ K ≤ #P
/// @return #Q by K indices and squared distances
/// @throws gmap::invalid_argument for bad input
template <class DerivedP, class DerivedQ>
KnnResult<typename DerivedP::Scalar> knn_nanoflann(const Eigen::MatrixBase<DerivedP>& P,
                                                   const Eigen::MatrixBase<DerivedQ>& Q,
                                                   Eigen::Index K) {
  NanoflannKnn<typename DerivedP::Scalar> tree(P);
  KnnResult<typename DerivedP::Scalar> r;
  tree.query(Q, K, r.indices, r.squared_distances);
  return r;
}

}  // namespace gmap
