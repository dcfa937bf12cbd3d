/// @file
/// Chamfer distance between predicted and true point groups: the reconstruction loss of masked
/// point modelling, with which the MSFE encoder is pre-trained (each masked patch's points are
/// predicted and compared with the true ones, as in Point-MAE / Point-MGE).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/loss/detail/checks.hpp"

namespace gmap::loss {

/// How a nearest-neighbour distance enters the Chamfer sum.
enum class ChamferNorm {
  squared,    ///< ‖p − q‖² (the "L2" Chamfer distance of Point-MAE)
  euclidean,  ///< ‖p − q‖ (the "L1" variant: less dominated by outliers)
};

}  // namespace gmap::loss

namespace gmap::detail::loss_chamfer {
template <class DP, class DQ>
typename DP::Scalar sq_dist(const Eigen::MatrixBase<DP>& P, Eigen::Index i,
                            const Eigen::MatrixBase<DQ>& Q, Eigen::Index j) {
  using Scalar = typename DP::Scalar;
  const Scalar x = P(i, 0) - Scalar(Q(j, 0)), y = P(i, 1) - Scalar(Q(j, 1)),
               z = P(i, 2) - Scalar(Q(j, 2));
  return x * x + y * y + z * z;
}
/// Index in [q0, q0 + m) of the row of Q nearest to row i of P (ties: the lowest), and its
/// squared distance.
template <class DP, class DQ>
Eigen::Index nearest(const Eigen::MatrixBase<DP>& P, Eigen::Index i, const Eigen::MatrixBase<DQ>& Q,
                     Eigen::Index q0, Eigen::Index m, typename DP::Scalar& d2) {
  Eigen::Index best = q0;
  d2 = sq_dist(P, i, Q, q0);
  for (Eigen::Index j = q0 + 1; j < q0 + m; ++j) {
    const auto d = sq_dist(P, i, Q, j);
    if (d < d2) {
      d2 = d;
      best = j;
    }
  }
  return best;
}
template <class DP, class DQ>
Eigen::Index check(const char* fn, const Eigen::MatrixBase<DP>& P, Eigen::Index k,
                   const Eigen::MatrixBase<DQ>& Q, Eigen::Index m) {
  if (k < 1 || m < 1)
    gmap::detail::raise<invalid_argument>(fn, "group sizes k = ", k, ", m = ", m,
                                          "; pass at least one point per group");
  gmap::detail::check_loss_shape(fn, "P", P, -1, 3);
  gmap::detail::check_loss_shape(fn, "Q", Q, -1, 3);
  if (P.rows() == 0 || P.rows() % k != 0)
    gmap::detail::raise<invalid_argument>(fn, "P has ", P.rows(),
                                          " rows, not a positive multiple of k = ", k,
                                          "; stack G groups of k points");
  const Eigen::Index groups = P.rows() / k;
  if (Q.rows() != groups * m)
    gmap::detail::raise<invalid_argument>(fn, "Q has ", Q.rows(), " rows for ", groups,
                                          " groups of m = ", m, "; pass G·m rows");
  gmap::detail::check_loss_finite(fn, "P", P);
  gmap::detail::check_loss_finite(fn, "Q", Q);
  return groups;
}
}  // namespace gmap::detail::loss_chamfer

namespace gmap::loss {

/// Chamfer distance between G predicted groups of k points and G true groups of m points,
/// averaged over the groups:
///   L = (1/G) Σ_g [ (1/k) Σ_{p ∈ P_g} min_{q ∈ Q_g} δ(p, q) + (1/m) Σ_{q ∈ Q_g} min_{p ∈ P_g} δ(p,
///   q) ],
/// δ = ‖p − q‖² (ChamferNorm::squared) or ‖p − q‖ (euclidean). Exact (brute force,
/// O(G·k·m)), which at patch sizes (k, m ≤ 64) beats any tree.
/// @param[in] P  #G·k by 3 predicted points, group g in rows [g·k, (g+1)·k)
/// @param[in] k  points per predicted group
/// @param[in] Q  #G·m by 3 true points, group g in rows [g·m, (g+1)·m)
/// @param[in] m  points per true group
template <class DP, class DQ>
typename DP::Scalar chamfer_distance(const Eigen::MatrixBase<DP>& P, Eigen::Index k,
                                     const Eigen::MatrixBase<DQ>& Q, Eigen::Index m,
                                     ChamferNorm norm = ChamferNorm::squared) {
  using Scalar = typename DP::Scalar;
  using std::sqrt;
  const Eigen::Index groups = detail::loss_chamfer::check("chamfer_distance", P, k, Q, m);
  auto delta = [&](Scalar d2) { return norm == ChamferNorm::squared ? d2 : Scalar(sqrt(d2)); };
  Scalar total(0);
  Scalar d2;
  for (Eigen::Index g = 0; g < groups; ++g) {
    Scalar a(0), b(0);
    for (Eigen::Index i = g * k; i < (g + 1) * k; ++i) {
      detail::loss_chamfer::nearest(P, i, Q, g * m, m, d2);
      a += delta(d2);
    }
    for (Eigen::Index j = g * m; j < (g + 1) * m; ++j) {
      detail::loss_chamfer::nearest(Q, j, P, g * k, k, d2);
      b += delta(d2);
    }
    total += a / Scalar(k) + b / Scalar(m);
  }
  return total / Scalar(groups);
}

/// Backward of chamfer_distance with respect to the predicted points (Q is the target): each
/// term δ(p, q*) adds its gradient to p, both for p's own nearest q* and, once per true point q
/// whose nearest prediction is p. squared: ∂δ/∂p = 2(p − q); euclidean: (p − q)/‖p − q‖, with
/// the subgradient 0 at coincident points. Ties pick the lowest index, as the forward.
/// @param[in,out] dP  #G·k by 3, accumulated (empty: sized and zeroed)
template <class DP, class DQ, class DG>
void chamfer_distance_backward(const Eigen::MatrixBase<DP>& P, Eigen::Index k,
                               const Eigen::MatrixBase<DQ>& Q, Eigen::Index m, ChamferNorm norm,
                               typename DP::Scalar dloss, Eigen::PlainObjectBase<DG>& dP) {
  using Scalar = typename DP::Scalar;
  using std::sqrt;
  constexpr const char* fn = "chamfer_distance_backward";
  const Eigen::Index groups = detail::loss_chamfer::check(fn, P, k, Q, m);
  detail::prepare_loss_gradient(fn, "dP", dP, P.rows(), 3);
  // ∂δ/∂p for the pair (p = P_i, q = Q_j), times w
  auto add = [&](Eigen::Index i, Eigen::Index j, Scalar d2, Scalar w) {
    Scalar c;
    if (norm == ChamferNorm::squared) {
      c = Scalar(2) * w;
    } else {
      const Scalar d = sqrt(d2);
      if (!(d > Scalar(64) * tol<Scalar>::eps())) return;
      c = w / d;
    }
    for (int t = 0; t < 3; ++t) dP(i, t) += c * (P(i, t) - Scalar(Q(j, t)));
  };
  const Scalar scale = dloss / Scalar(groups);
  Scalar d2;
  for (Eigen::Index g = 0; g < groups; ++g) {
    // forward was: L_g = (1/k) Σ_p δ(p, nn_Q(p)) + (1/m) Σ_q δ(nn_P(q), q)
    for (Eigen::Index i = g * k; i < (g + 1) * k; ++i) {
      const Eigen::Index j = detail::loss_chamfer::nearest(P, i, Q, g * m, m, d2);
      add(i, j, d2, scale / Scalar(k));
    }
    for (Eigen::Index j = g * m; j < (g + 1) * m; ++j) {
      const Eigen::Index i = detail::loss_chamfer::nearest(Q, j, P, g * k, k, d2);
      add(i, j, d2, scale / Scalar(m));
    }
  }
}

}  // namespace gmap::loss
