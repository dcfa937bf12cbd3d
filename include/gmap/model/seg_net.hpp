/// @file
/// gmap::model::SegNet: GMAP's segmentation heads (paper Fig. 2(c), eq. 7–8) on the point
/// features F, with the instance method that lets a command name one of several parts of a kind.
///
/// Why instances are found this way. The dataset labels parts per instance (0 static, k the k-th
/// movable part), and k means nothing across objects: "part 2" of a cabinet is no kind of thing.
/// A fixed canonical order (left to right, top to bottom) would have to be learned as a global
/// ranking of parts and breaks whenever a part is hidden. So Seg-Net predicts what does
/// generalise, per point: movability τ (eq. 7's θ_mov), the part class γ (eq. 7's θ_seg over
/// {static, revolute part, prismatic part}) and an offset from the point to the centroid of its
/// part (as PointGroup, Jiang et al. 2020). Movable points shifted by their offsets collapse onto
/// their part's centre, and grouping them by distance separates the instances of one class
/// (group_instances, instance_grouping.hpp). The command's "left"/"top" is then resolved
/// geometrically on the instances (pipeline/part_selection.hpp).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/model/config.hpp"
#include "gmap/nn/detail/common.hpp"
#include "gmap/nn/mlp.hpp"

namespace gmap::model {

/// Seg-Net's per-point outputs for N' points (logits, not probabilities).
template <class Scalar>
struct SegOutputs {
  const RowMatrix<Scalar>* movable = nullptr;  ///< N' × 1, logit of τ (eq. 7)
  const RowMatrix<Scalar>* part = nullptr;     ///< N' × classes, logits of γ (eq. 7)
  const RowMatrix<Scalar>* offset = nullptr;   ///< N' × 3, point → part centroid (normalized)
};

/// Seg-Net heads: τ = θ_mov(F), γ = θ_seg(F) (eq. 7) and the instance offset θ_off(F), each an
/// Mlp (Linear D→h, GELU, Linear h→out). Parameters: `movable.*`, `part.*`, `offset.*`.
template <class Scalar, class Backend = backend::Cpu>
class SegNet {
 public:
  using Matrix = RowMatrix<Scalar>;
  using Head = nn::Mlp<Scalar, Backend>;
  /// The three heads' caches.
  struct Cache {
    typename Head::Cache movable, part, offset;
    Matrix dF;
    bool ready = false;
  };

  explicit SegNet(const Config& c)
      : movable_(c.feature_dim(), c.head_hidden, 1),
        part_(c.feature_dim(), c.head_hidden, c.part_classes),
        offset_(c.feature_dim(), c.head_hidden, 3) {
    set_prefix("");
  }
  void set_prefix(const std::string& prefix) {
    movable_.set_prefix(prefix + "movable.");
    part_.set_prefix(prefix + "part.");
    offset_.set_prefix(prefix + "offset.");
  }

  /// @param[in] F N' × D point features  @return the three outputs (references into the cache)
  template <class DerivedF>
  SegOutputs<Scalar> forward(const Eigen::MatrixBase<DerivedF>& F, Cache& cache) const {
    SegOutputs<Scalar> o;
    o.movable = &movable_.forward(F, cache.movable);  // eq. 7: τ = θ_mov(F)
    o.part = &part_.forward(F, cache.part);           // eq. 7: γ = θ_seg(F)
    o.offset = &offset_.forward(F, cache.offset);
    cache.ready = true;
    return o;
  }

  /// Backward; ACCUMULATES the heads' gradients.
  /// @param[in] dmovable N' × 1, dpart N' × classes, doffset N' × 3 (an empty matrix: zero)
  /// @return dF, N' × D (reference into the cache)
  const Matrix& backward(const Matrix& dmovable, const Matrix& dpart, const Matrix& doffset,
                         Cache& cache) {
    if (!cache.ready)
      detail::raise<invalid_argument>("SegNet::backward", "call forward with this cache first");
    const Eigen::Index n = cache.movable.fc1.x.rows(), d = cache.movable.fc1.x.cols();
    detail::ensure_shape(cache.dF, n, d);
    cache.dF.setZero();
    if (dmovable.size()) cache.dF += movable_.backward(dmovable, cache.movable);
    if (dpart.size()) cache.dF += part_.backward(dpart, cache.part);
    if (doffset.size()) cache.dF += offset_.backward(doffset, cache.offset);
    return cache.dF;
  }

  void zero_grad() {
    movable_.zero_grad();
    part_.zero_grad();
    offset_.zero_grad();
  }
  std::vector<nn::Parameter<Scalar>> parameters() {
    auto p = movable_.parameters();
    detail::append(p, part_.parameters());
    detail::append(p, offset_.parameters());
    return p;
  }

 private:
  Head movable_, part_, offset_;
};

}  // namespace gmap::model
