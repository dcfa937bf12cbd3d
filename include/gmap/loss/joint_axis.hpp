/// @file
/// Para-Net's joint-parameter losses (eq. 11–13): the axis position loss (distance from the
/// predicted point to the true axis line), the axis orientation loss (angle between predicted and
/// true directions), the L1 state loss and their sum with the joint-type BCE.
///
/// All take a batch of B predictions as rows and return the mean over the batch; each
/// `*_backward` adds dloss · ∂L/∂(prediction) to its gradient argument (an empty gradient is sized
/// and zeroed first). Targets are never differentiated.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/loss/classification.hpp"
#include "gmap/loss/detail/checks.hpp"

namespace gmap::detail {

/// Row b of a B×3 matrix as a 3-vector.
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> row3(const Eigen::MatrixBase<Derived>& m,
                                                   Eigen::Index b) {
  return Eigen::Matrix<typename Derived::Scalar, 3, 1>(m(b, 0), m(b, 1), m(b, 2));
}

/// Unit vector of row b of `m`; throws if that row has zero length.
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> unit_row3(const char* fn, const char* name,
                                                        const Eigen::MatrixBase<Derived>& m,
                                                        Eigen::Index b) {
  using std::sqrt;
  auto v = row3(m, b);
  const auto n2 = v.squaredNorm();
  if (!(n2 > typename Derived::Scalar(0)))
    raise<invalid_argument>(fn, name, " row ", b,
                            " has zero length; an axis direction must be a non-zero vector");
  return v / sqrt(n2);
}

/// Refuses a zero-length row of the direction matrix `m` (B×3), before any gradient is touched.
template <class Derived>
void check_nonzero_rows(const char* fn, const char* name, const Eigen::MatrixBase<Derived>& m) {
  for (Eigen::Index b = 0; b < m.rows(); ++b)
    if (!(row3(m, b).squaredNorm() > typename Derived::Scalar(0)))
      raise<invalid_argument>(fn, name, " row ", b,
                              " has zero length; an axis direction must be a non-zero vector");
}

/// The eq. 11 residual of row b: p = w − (w·ô)ô with w = u − û, the component of u − û
/// perpendicular to the true axis (ô normalized here).
template <class DU, class DUH, class DOH>
Eigen::Matrix<typename DU::Scalar, 3, 1> axis_position_residual(const char* fn,
                                                                const Eigen::MatrixBase<DU>& u,
                                                                const Eigen::MatrixBase<DUH>& u_hat,
                                                                const Eigen::MatrixBase<DOH>& o_hat,
                                                                Eigen::Index b) {
  const auto e = unit_row3(fn, "o_hat", o_hat, b);
  const auto w = (row3(u, b) - row3(u_hat, b)).eval();
  return w - w.dot(e) * e;
}

template <class DU, class DUH, class DOH>
void check_axis_position(const char* fn, const Eigen::MatrixBase<DU>& u,
                         const Eigen::MatrixBase<DUH>& u_hat, const Eigen::MatrixBase<DOH>& o_hat) {
  if (u.rows() < 1) raise<invalid_argument>(fn, "empty batch; pass at least one row");
  check_loss_shape(fn, "u", u, -1, 3);
  check_loss_shape(fn, "u_hat", u_hat, u.rows(), 3);
  check_loss_shape(fn, "o_hat", o_hat, u.rows(), 3);
  check_loss_finite(fn, "u", u);
  check_loss_finite(fn, "u_hat", u_hat);
  check_loss_finite(fn, "o_hat", o_hat);
  check_nonzero_rows(fn, "o_hat", o_hat);
}

template <class DO, class DOH>
void check_axis_orientation(const char* fn, const Eigen::MatrixBase<DO>& o,
                            const Eigen::MatrixBase<DOH>& o_hat) {
  if (o.rows() < 1) raise<invalid_argument>(fn, "empty batch; pass at least one row");
  check_loss_shape(fn, "o", o, -1, 3);
  check_loss_shape(fn, "o_hat", o_hat, o.rows(), 3);
  check_loss_finite(fn, "o", o);
  check_loss_finite(fn, "o_hat", o_hat);
  check_nonzero_rows(fn, "o", o);
  check_nonzero_rows(fn, "o_hat", o_hat);
}

}  // namespace gmap::detail

namespace gmap::loss {

/// Axis position loss (eq. 11), the distance from the predicted axis point u to the true axis
/// line {û + λô}, averaged over the batch:
///   L = (1/B) Σ_b ‖w_b − (w_b·ô_b) ô_b‖,   w_b = u_b − û_b.
/// Eq. 11 as printed projects the unit vector of w onto ô; the text defines the loss as "the
/// projection distance between the estimated position and the true joint axis", which is this
/// perpendicular distance (it is invariant to sliding u along the axis, as a point on a hinge
/// line should be). ô is normalized here, so it need not be unit.
/// @param[in] u      #B by 3 predicted axis points
/// @param[in] u_hat  #B by 3 true axis points
/// @param[in] o_hat  #B by 3 true axis directions (non-zero)
template <class DU, class DUH, class DOH>
typename DU::Scalar axis_position_loss(const Eigen::MatrixBase<DU>& u,
                                       const Eigen::MatrixBase<DUH>& u_hat,
                                       const Eigen::MatrixBase<DOH>& o_hat) {
  using Scalar = typename DU::Scalar;
  using std::sqrt;
  constexpr const char* fn = "axis_position_loss";
  detail::check_axis_position(fn, u, u_hat, o_hat);
  Scalar sum(0);
  for (Eigen::Index b = 0; b < u.rows(); ++b)
    sum += sqrt(detail::axis_position_residual(fn, u, u_hat, o_hat, b).squaredNorm());
  return sum / Scalar(u.rows());
}

/// Backward of axis_position_loss: du_b += dloss · p_b / (B ‖p_b‖), with p_b the perpendicular
/// residual (∂‖Pw‖/∂w = Pw/‖Pw‖ since P = I − ôôᵀ is a symmetric projector). On the axis
/// (‖p_b‖ below eps^(7/8) of the residual's scale) the subgradient 0 is used.
/// @param[in,out] du  #B by 3, accumulated (empty: sized and zeroed)
template <class DU, class DUH, class DOH, class DG>
void axis_position_loss_backward(const Eigen::MatrixBase<DU>& u,
                                 const Eigen::MatrixBase<DUH>& u_hat,
                                 const Eigen::MatrixBase<DOH>& o_hat, typename DU::Scalar dloss,
                                 Eigen::PlainObjectBase<DG>& du) {
  using Scalar = typename DU::Scalar;
  using std::sqrt;
  constexpr const char* fn = "axis_position_loss_backward";
  detail::check_axis_position(fn, u, u_hat, o_hat);
  detail::prepare_loss_gradient(fn, "du", du, u.rows(), 3);
  const Scalar scale = dloss / Scalar(u.rows());
  for (Eigen::Index b = 0; b < u.rows(); ++b) {
    // forward was: L_b = ‖p_b‖, p_b = P_b (u_b − û_b)
    const auto p = detail::axis_position_residual(fn, u, u_hat, o_hat, b);
    const Scalar d = sqrt(p.squaredNorm());
    const Scalar size =
        Scalar(1) + sqrt((detail::row3(u, b) - detail::row3(u_hat, b)).squaredNorm());
    if (!(d > tol<Scalar>::eps_78() * size)) continue;
    for (int j = 0; j < 3; ++j) du(b, j) += scale * p(j) / d;
  }
}

/// Axis orientation loss (eq. 12), the angle in radians between predicted and true directions,
/// averaged over the batch:  L = (1/B) Σ_b ∠(o_b, ô_b) ∈ [0, π].
/// The angle is atan2(‖n × ê‖, n · ê) with n, ê the unit directions: accurate at every angle,
/// where arccos(n · ê) loses half the digits near 0 and π. Neither input need be unit.
/// @param[in] o      #B by 3 predicted directions (non-zero)
/// @param[in] o_hat  #B by 3 true directions (non-zero)
template <class DO, class DOH>
typename DO::Scalar axis_orientation_loss(const Eigen::MatrixBase<DO>& o,
                                          const Eigen::MatrixBase<DOH>& o_hat) {
  using Scalar = typename DO::Scalar;
  using std::atan2;
  using std::sqrt;
  constexpr const char* fn = "axis_orientation_loss";
  detail::check_axis_orientation(fn, o, o_hat);
  Scalar sum(0);
  for (Eigen::Index b = 0; b < o.rows(); ++b) {
    const auto n = detail::unit_row3(fn, "o", o, b);
    const auto e = detail::unit_row3(fn, "o_hat", o_hat, b);
    sum += atan2(sqrt(n.cross(e).squaredNorm()), n.dot(e));
  }
  return sum / Scalar(o.rows());
}

/// Backward of axis_orientation_loss: with n = o/‖o‖, c = n·ê and w = ê − c n (so ‖w‖ = sin θ),
///   ∂θ/∂o = −w / (‖w‖ ‖o‖),
/// a vector of length 1/‖o‖ perpendicular to o. At θ = 0 (‖w‖ ≤ 64 eps) the subgradient 0 is
/// used; at θ = π, where every perpendicular direction descends equally, a fixed perpendicular
/// (n × the coordinate axis least aligned with n) is used so that training still moves away.
/// @param[in,out] dout  #B by 3, accumulated (empty: sized and zeroed)
template <class DO, class DOH, class DG>
void axis_orientation_loss_backward(const Eigen::MatrixBase<DO>& o,
                                    const Eigen::MatrixBase<DOH>& o_hat, typename DO::Scalar dloss,
                                    Eigen::PlainObjectBase<DG>& dout) {
  using Scalar = typename DO::Scalar;
  using std::abs;
  using std::sqrt;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  constexpr const char* fn = "axis_orientation_loss_backward";
  detail::check_axis_orientation(fn, o, o_hat);
  detail::prepare_loss_gradient(fn, "dout", dout, o.rows(), 3);
  const Scalar scale = dloss / Scalar(o.rows());
  for (Eigen::Index b = 0; b < o.rows(); ++b) {
    // forward was: θ_b = atan2(‖n × ê‖, n · ê), n = o_b/‖o_b‖
    const Scalar norm_o = sqrt(detail::row3(o, b).squaredNorm());
    const Vec3 n = detail::unit_row3(fn, "o", o, b);
    const Vec3 e = detail::unit_row3(fn, "o_hat", o_hat, b);
    const Scalar c = n.dot(e);
    const Vec3 w = e - c * n;
    const Scalar s = sqrt(w.squaredNorm());
    Vec3 g;
    if (s > Scalar(64) * tol<Scalar>::eps()) {
      g = -w / (s * norm_o);
    } else if (c > Scalar(0)) {
      continue;  // aligned: the minimum
    } else {
      int k = 0;  // the axis least aligned with n
      for (int j = 1; j < 3; ++j) k = abs(n(j)) < abs(n(k)) ? j : k;
      const Vec3 t = n.cross(Vec3::Unit(k)).normalized();
      g = -t / norm_o;
    }
    for (int j = 0; j < 3; ++j) dout(b, j) += scale * g(j);
  }
}

/// Joint state loss (L_state of eq. 13): the mean L1 distance (1/B) Σ_b |s_b − ŝ_b| between
/// predicted and true normalized states (s ∈ [0, 1], as in CART).
/// @param[in] s, s_hat  #B by 1
template <class DS, class DSH>
typename DS::Scalar state_loss(const Eigen::MatrixBase<DS>& s,
                               const Eigen::MatrixBase<DSH>& s_hat) {
  using Scalar = typename DS::Scalar;
  using std::abs;
  constexpr const char* fn = "state_loss";
  if (s.rows() < 1) detail::raise<invalid_argument>(fn, "empty batch; pass at least one row");
  detail::check_loss_shape(fn, "s", s, -1, 1);
  detail::check_loss_shape(fn, "s_hat", s_hat, s.rows(), 1);
  detail::check_loss_finite(fn, "s", s);
  detail::check_loss_finite(fn, "s_hat", s_hat);
  Scalar sum(0);
  for (Eigen::Index b = 0; b < s.rows(); ++b) sum += abs(s(b, 0) - s_hat(b, 0));
  return sum / Scalar(s.rows());
}

/// Backward of state_loss: ds_b += dloss · sign(s_b − ŝ_b) / B (subgradient 0 at equality).
/// @param[in,out] ds  #B by 1, accumulated (empty: sized and zeroed)
template <class DS, class DSH, class DG>
void state_loss_backward(const Eigen::MatrixBase<DS>& s, const Eigen::MatrixBase<DSH>& s_hat,
                         typename DS::Scalar dloss, Eigen::PlainObjectBase<DG>& ds) {
  using Scalar = typename DS::Scalar;
  constexpr const char* fn = "state_loss_backward";
  if (s.rows() < 1) detail::raise<invalid_argument>(fn, "empty batch; pass at least one row");
  detail::check_loss_shape(fn, "s", s, -1, 1);
  detail::check_loss_shape(fn, "s_hat", s_hat, s.rows(), 1);
  detail::check_loss_finite(fn, "s", s);
  detail::check_loss_finite(fn, "s_hat", s_hat);
  detail::prepare_loss_gradient(fn, "ds", ds, s.rows(), 1);
  const Scalar scale = dloss / Scalar(s.rows());
  for (Eigen::Index b = 0; b < s.rows(); ++b) {
    const Scalar r = s(b, 0) - s_hat(b, 0);
    ds(b, 0) += r > Scalar(0) ? scale : (r < Scalar(0) ? -scale : Scalar(0));
  }
}

/// Para-Net's outputs for a batch of B selected parts (eq. 10), or their gradients.
template <class Scalar>
struct JointParameters {
  RowMatrix<Scalar> type_logit;  ///< #B by 1, logit of ρ (ρ = 1: prismatic)
  RowMatrix<Scalar> direction;   ///< #B by 3, o
  RowMatrix<Scalar> position;    ///< #B by 3, u (a point on the axis)
  RowMatrix<Scalar> state;       ///< #B by 1, s ∈ [0, 1]
};

/// Ground truth for the same batch.
template <class Scalar>
struct JointTargets {
  RowMatrix<Scalar> type;       ///< #B by 1, ρ̂: 0 revolute, 1 prismatic
  RowMatrix<Scalar> direction;  ///< #B by 3, ô (non-zero)
  RowMatrix<Scalar> position;   ///< #B by 3, û
  RowMatrix<Scalar> state;      ///< #B by 1, ŝ
};

/// The terms of eq. 13, each a batch mean, and their sum.
template <class Scalar>
struct JointLoss {
  Scalar type, position, orientation, state, total;
};

}  // namespace gmap::loss

namespace gmap::detail::loss_joint {
/// Rows whose true joint is revolute (ρ̂ = 0) keep their eq. 11 term, prismatic rows drop it
/// ((1 − ρ̂) in eq. 13): the position of a prismatic axis does not change its motion.
template <class Scalar>
RowMatrix<Scalar> revolute_rows(const char* fn, const loss::JointTargets<Scalar>& t,
                                Eigen::Index& count) {
  gmap::detail::check_loss_shape(fn, "target.type", t.type, -1, 1);
  RowMatrix<Scalar> mask(t.type.rows(), 1);
  count = 0;
  for (Eigen::Index b = 0; b < t.type.rows(); ++b) {
    const Scalar r = t.type(b, 0);
    if (!(r == Scalar(0) || r == Scalar(1)))
      gmap::detail::raise<invalid_argument>(fn, "target.type(", b, ") is ", double(r),
                                            "; use 0 for revolute and 1 for prismatic");
    mask(b, 0) = Scalar(1) - r;
    count += r == Scalar(0);
  }
  return mask;
}
/// The rows of `m` where mask is 1, as a new matrix.
template <class Scalar>
RowMatrix<Scalar> select_rows(const RowMatrix<Scalar>& m, const RowMatrix<Scalar>& mask,
                              Eigen::Index count) {
  RowMatrix<Scalar> out(count, m.cols());
  for (Eigen::Index b = 0, r = 0; b < m.rows(); ++b)
    if (mask(b, 0) != Scalar(0)) out.row(r++) = m.row(b);
  return out;
}
}  // namespace gmap::detail::loss_joint

namespace gmap::loss {

/// Para-Net's objective (eq. 13) over a batch:
///   L = L_type + (1/B) Σ_b (1 − ρ̂_b) L_pos,b + L_ori + L_state,
/// with L_type the BCE on the type logit, L_pos (eq. 11) counted on revolute rows only and
/// averaged over the whole batch, L_ori (eq. 12) and L_state (L1) batch means. The (1 − ρ) of
/// eq. 13 uses the true type: the predicted ρ is a probability, not a switch.
template <class Scalar>
JointLoss<Scalar> joint_parameter_loss(const JointParameters<Scalar>& pred,
                                       const loss::JointTargets<Scalar>& target) {
  constexpr const char* fn = "joint_parameter_loss";
  const Eigen::Index B = pred.type_logit.rows();
  detail::check_loss_shape(fn, "target.type", target.type, B, 1);
  Eigen::Index revolute = 0;
  const auto mask = detail::loss_joint::revolute_rows(fn, target, revolute);
  JointLoss<Scalar> l;
  l.type = binary_cross_entropy_with_logits(pred.type_logit, target.type);
  l.orientation = axis_orientation_loss(pred.direction, target.direction);
  l.state = state_loss(pred.state, target.state);
  detail::check_loss_shape(fn, "pred.position", pred.position, B, 3);
  l.position = Scalar(0);
  if (revolute > 0)
    l.position =
        axis_position_loss(detail::loss_joint::select_rows(pred.position, mask, revolute),
                           detail::loss_joint::select_rows(target.position, mask, revolute),
                           detail::loss_joint::select_rows(target.direction, mask, revolute)) *
        Scalar(revolute) / Scalar(B);
  l.total = l.type + l.position + l.orientation + l.state;
  return l;
}

/// Backward of joint_parameter_loss: adds dloss · ∂L/∂(each prediction) to the members of
/// `grad` (each member follows the accumulator convention: empty is sized and zeroed).
template <class Scalar>
void joint_parameter_loss_backward(const JointParameters<Scalar>& pred,
                                   const loss::JointTargets<Scalar>& target, Scalar dloss,
                                   JointParameters<Scalar>& grad) {
  constexpr const char* fn = "joint_parameter_loss_backward";
  const Eigen::Index B = pred.type_logit.rows();
  detail::check_loss_shape(fn, "target.type", target.type, B, 1);
  Eigen::Index revolute = 0;
  const auto mask = detail::loss_joint::revolute_rows(fn, target, revolute);
  binary_cross_entropy_with_logits_backward(pred.type_logit, target.type, dloss, grad.type_logit);
  axis_orientation_loss_backward(pred.direction, target.direction, dloss, grad.direction);
  state_loss_backward(pred.state, target.state, dloss, grad.state);
  detail::check_loss_shape(fn, "pred.position", pred.position, B, 3);
  detail::prepare_loss_gradient(fn, "grad.position", grad.position, B, 3);
  if (revolute == 0) return;
  // forward was: L_pos = (R/B) · mean over the R revolute rows of eq. 11
  RowMatrix<Scalar> g;
  axis_position_loss_backward(detail::loss_joint::select_rows(pred.position, mask, revolute),
                              detail::loss_joint::select_rows(target.position, mask, revolute),
                              detail::loss_joint::select_rows(target.direction, mask, revolute),
                              dloss * Scalar(revolute) / Scalar(B), g);
  for (Eigen::Index b = 0, r = 0; b < B; ++b)
    if (mask(b, 0) != Scalar(0)) grad.position.row(b) += g.row(r++);
}

}  // namespace gmap::loss
