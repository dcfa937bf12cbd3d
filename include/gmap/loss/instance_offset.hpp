/// @file
/// The instance-offset loss of gmap's Seg-Net (seg_net.hpp): the mean L1 distance between the
/// predicted and the true offset from a point to its part's centroid, over the movable points
/// (PointGroup's offset loss, Jiang et al. 2020).
#pragma once

#include <Eigen/Core>

#include "gmap/backend/backend.hpp"
#include "gmap/loss/detail/checks.hpp"

namespace gmap::loss {

/// L = (1/M) Σ_{i: mask_i = 1} Σ_c |Δ_ic − Δ̂_ic| with M the number of masked rows (L = 0 when
/// M = 0).
/// @param[in] offset  #N by 3 predicted offsets Δ
/// @param[in] target  #N by 3 true offsets Δ̂
/// @param[in] mask    #N by 1, 1 for the rows that count (movable points), else 0
/// @throws gmap::invalid_argument for mismatched shapes
template <class DO, class DT, class DM>
typename DO::Scalar instance_offset_loss(const Eigen::MatrixBase<DO>& offset,
                                         const Eigen::MatrixBase<DT>& target,
                                         const Eigen::MatrixBase<DM>& mask) {
  using Scalar = typename DO::Scalar;
  using std::abs;
  constexpr const char* fn = "instance_offset_loss";
  detail::check_loss_shape(fn, "offset", offset, -1, 3);
  detail::check_loss_shape(fn, "target", target, offset.rows(), 3);
  detail::check_loss_shape(fn, "mask", mask, offset.rows(), 1);
  Scalar s(0);
  Eigen::Index m = 0;
  for (Eigen::Index i = 0; i < offset.rows(); ++i)
    if (mask(i, 0) != 0) {
      ++m;
      for (int c = 0; c < 3; ++c) s += abs(offset(i, c) - Scalar(target(i, c)));
    }
  return m ? s / Scalar(m) : Scalar(0);
}

/// Backward of instance_offset_loss: doffset_ic += dloss · sign(Δ_ic − Δ̂_ic) / M on masked rows
/// (subgradient 0 at equality).
/// @param[in,out] doffset  #N by 3, accumulated (empty: sized and zeroed)
template <class DO, class DT, class DM, class DG>
void instance_offset_loss_backward(const Eigen::MatrixBase<DO>& offset,
                                   const Eigen::MatrixBase<DT>& target,
                                   const Eigen::MatrixBase<DM>& mask, typename DO::Scalar dloss,
                                   Eigen::PlainObjectBase<DG>& doffset) {
  using Scalar = typename DO::Scalar;
  constexpr const char* fn = "instance_offset_loss_backward";
  detail::check_loss_shape(fn, "offset", offset, -1, 3);
  detail::check_loss_shape(fn, "target", target, offset.rows(), 3);
  detail::check_loss_shape(fn, "mask", mask, offset.rows(), 1);
  detail::prepare_loss_gradient(fn, "doffset", doffset, offset.rows(), 3);
  Eigen::Index m = 0;
  for (Eigen::Index i = 0; i < offset.rows(); ++i) m += mask(i, 0) != 0;
  if (m == 0) return;
  const Scalar scale = dloss / Scalar(m);
  for (Eigen::Index i = 0; i < offset.rows(); ++i)
    if (mask(i, 0) != 0)
      for (int c = 0; c < 3; ++c) {
        // forward was: L += |Δ − Δ̂| / M
        const Scalar r = offset(i, c) - Scalar(target(i, c));
        doffset(i, c) += r > Scalar(0) ? scale : (r < Scalar(0) ? -scale : Scalar(0));
      }
}

}  // namespace gmap::loss
