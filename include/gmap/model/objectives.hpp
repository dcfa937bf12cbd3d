/// @file
/// GMAP's training objectives on the networks' outputs, with their gradients: Seg-Net's eq. 8
/// (movability BCE + part-class CE) plus the instance-offset L1, and Para-Net's eq. 13 plus the
/// range L1; the targets are built from a sample's instance labels and joints (in the cloud's
/// frame) and the normalization the network ran in.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "gmap/geometry/normalize.hpp"
#include "gmap/kinematics/joint.hpp"
#include "gmap/loss/classification.hpp"
#include "gmap/loss/instance_offset.hpp"
#include "gmap/loss/joint_axis.hpp"
#include "gmap/model/config.hpp"
#include "gmap/model/para_net.hpp"
#include "gmap/model/seg_net.hpp"

namespace gmap::model {

/// Seg-Net's per-point targets for N' points.
template <class Scalar>
struct SegTargets {
  RowMatrix<Scalar> movable;  ///< N' × 1, τ̂ ∈ {0, 1}
  Eigen::VectorXi part;       ///< N' classes γ̂: 0 static, 1 revolute part, 2 prismatic part
  RowMatrix<Scalar> offset;   ///< N' × 3, point → centroid of its part (normalized frame)
};

/// The class γ̂ of a movable part of joint type `t` (1 revolute, 2 prismatic).
inline int part_class(JointType t) { return t == JointType::prismatic ? 2 : 1; }

/// Seg-Net targets from instance labels.
/// @param[in] Y       N' × 3 points in the normalized frame (what the network sees)
/// @param[in] labels  N' instance labels (0 static, k ≥ 1 part k)
/// @param[in] types   the joint type of each part k − 1
/// @throws gmap::invalid_argument for Y not N' × 3, a label outside [0, types.size()] or a count
///   mismatch
template <class DerivedY>
SegTargets<typename DerivedY::Scalar> seg_targets(const Eigen::MatrixBase<DerivedY>& Y,
                                                  std::span<const int> labels,
                                                  std::span<const JointType> types) {
  using Scalar = typename DerivedY::Scalar;
  constexpr const char* fn = "seg_targets";
  const Eigen::Index n = Y.rows();
  if (Y.cols() != 3)
    detail::raise<invalid_argument>(fn, "Y is ", n, "x", Y.cols(), "; pass N' × 3 points");
  if (Eigen::Index(labels.size()) != n)
    detail::raise<invalid_argument>(fn, labels.size(), " labels for ", n, " points");
  const std::size_t k = types.size();
  RowMatrix<Scalar> sum = RowMatrix<Scalar>::Zero(Eigen::Index(k) + 1, 3);
  std::vector<Eigen::Index> count(k + 1, 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int l = labels[std::size_t(i)];
    if (l < 0 || std::size_t(l) > k)
      detail::raise<invalid_argument>(fn, "label ", l, " at point ", i, " but there are ", k,
                                      " parts");
    sum.row(l) += Y.row(i);
    ++count[std::size_t(l)];
  }
  SegTargets<Scalar> t;
  t.movable.resize(n, 1);
  t.part.resize(n);
  t.offset.setZero(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int l = labels[std::size_t(i)];
    t.movable(i, 0) = Scalar(l > 0);
    t.part(i) = l > 0 ? part_class(types[std::size_t(l - 1)]) : 0;
    if (l > 0) t.offset.row(i) = sum.row(l) / Scalar(count[std::size_t(l)]) - Y.row(i);
  }
  return t;
}

/// The terms of Seg-Net's objective and the gradients of their sum w.r.t. the outputs.
template <class Scalar>
struct SegLoss {
  Scalar movable = 0, part = 0, offset = 0, total = 0;
  RowMatrix<Scalar> dmovable, dpart, doffset;
};

/// L = BCE(τ, τ̂) + CE(γ, γ̂) (eq. 8) + w·L1(offset) over movable points.
template <class Scalar>
SegLoss<Scalar> seg_loss(const SegOutputs<Scalar>& out, const SegTargets<Scalar>& t,
                         Scalar offset_weight = Scalar(1)) {
  SegLoss<Scalar> l;
  l.movable = loss::binary_cross_entropy_with_logits(*out.movable, t.movable);
  l.part = loss::cross_entropy(*out.part, t.part);
  l.offset = loss::instance_offset_loss(*out.offset, t.offset, t.movable);
  l.total = l.movable + l.part + offset_weight * l.offset;
  loss::binary_cross_entropy_with_logits_backward(*out.movable, t.movable, Scalar(1), l.dmovable);
  loss::cross_entropy_backward(*out.part, t.part, Scalar(1), l.dpart);
  loss::instance_offset_loss_backward(*out.offset, t.offset, t.movable, offset_weight, l.doffset);
  return l;
}

/// Para-Net's targets for B parts, in the normalized frame of the network's input.
template <class Scalar>
struct ParaTargets {
  loss::JointTargets<Scalar> joint;  ///< ρ̂, ô, û (normalized frame), ŝ
  RowMatrix<Scalar> range;           ///< B × 1, L̂ / L_max
};

/// Targets from joints in the cloud's frame.
/// @param[in] joints  B joints (unit axes; origins and prismatic ranges in the cloud's units)
/// @param[in] frame   the normalization of the cloud (eq. 1)
template <class Scalar>
ParaTargets<Scalar> para_targets(std::span<const Joint<Scalar>> joints,
                                 const NormalizeResult<Scalar>& frame, const Config& config) {
  const Eigen::Index b = Eigen::Index(joints.size());
  ParaTargets<Scalar> t;
  t.joint.type.resize(b, 1);
  t.joint.direction.resize(b, 3);
  t.joint.position.resize(b, 3);
  t.joint.state.resize(b, 1);
  t.range.resize(b, 1);
  for (Eigen::Index i = 0; i < b; ++i) {
    const Joint<Scalar>& j = joints[std::size_t(i)];
    const bool prismatic = j.type == JointType::prismatic;
    t.joint.type(i, 0) = Scalar(prismatic);
    t.joint.direction.row(i) = j.axis.normalized().transpose();
    t.joint.position.row(i) = ((j.origin - frame.center) / frame.scale).transpose();
    t.joint.state(i, 0) = j.state;
    const Scalar lmax = prismatic ? Scalar(config.max_prismatic_range) * frame.scale
                                  : Scalar(config.max_revolute_range);
    t.range(i, 0) = std::min(j.range / lmax, Scalar(1));
  }
  return t;
}

/// The terms of Para-Net's objective and the gradients of their sum w.r.t. the outputs.
template <class Scalar>
struct ParaLoss {
  loss::JointLoss<Scalar> joint;
  Scalar range = 0, total = 0;
  ParaGrads<Scalar> grad;
};

/// L = L_type + (1 − ρ̂) L_pos + L_ori + L_state (eq. 13) + L1(range).
template <class Scalar>
ParaLoss<Scalar> para_loss(const ParaOutputs<Scalar>& out, const ParaTargets<Scalar>& t) {
  ParaLoss<Scalar> l;
  loss::JointParameters<Scalar> pred{*out.type_logit, *out.direction, *out.position, *out.state};
  l.joint = loss::joint_parameter_loss(pred, t.joint);
  l.range = loss::state_loss(*out.range, t.range);
  l.total = l.joint.total + l.range;
  loss::JointParameters<Scalar> g;
  loss::joint_parameter_loss_backward(pred, t.joint, Scalar(1), g);
  loss::state_loss_backward(*out.range, t.range, Scalar(1), l.grad.range);
  l.grad.type_logit = std::move(g.type_logit);
  l.grad.direction = std::move(g.direction);
  l.grad.position = std::move(g.position);
  l.grad.state = std::move(g.state);
  return l;
}

}  // namespace gmap::model
