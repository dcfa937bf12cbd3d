/// @file
/// Afford-Net's action-proposal loss (eq. 15): Min-of-N over N sampled gripper orientations per
/// point, weighted by whether the interaction succeeded.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/loss/detail/checks.hpp"

namespace gmap::loss {

/// dist(R_z, R) of eq. 15 between two 3×3 matrices.
enum class RotationDistance {
  /// The geodesic angle on SO(3) in radians, θ = 2 asin(‖R_z − R‖_F / (2√2)). For two rotations
  /// this equals arccos((tr(Rᵀ R_z) − 1) / 2) but stays accurate near 0, and its gradient has
  /// length 1/√2 there instead of arccos' 1/sin θ. For a matrix that is not a rotation it is a
  /// monotone function of the Frobenius distance, capped at π.
  angle,
  /// The squared chordal (Frobenius) distance ‖R_z − R‖_F², smooth everywhere (= 8 sin²(θ/2)
  /// for rotations).
  chordal_squared,
};

}  // namespace gmap::loss

namespace gmap::detail::loss_min_of_n {
/// dist(P_row, R_row) between the 9-vectors of rows `i` of P and `b` of R (row-major 3×3), and,
/// when `grad` is non-null, ∂dist/∂P_row added times `scale` into grad row i.
template <class DP, class DR, class G>
typename DP::Scalar distance(const Eigen::MatrixBase<DP>& P, Eigen::Index i,
                             const Eigen::MatrixBase<DR>& R, Eigen::Index b,
                             loss::RotationDistance d, typename DP::Scalar scale, G* grad) {
  using Scalar = typename DP::Scalar;
  using std::asin;
  using std::sqrt;
  Scalar f2(0);
  for (int k = 0; k < 9; ++k) {
    const Scalar e = P(i, k) - Scalar(R(b, k));
    f2 += e * e;
  }
  if (d == loss::RotationDistance::chordal_squared) {
    if (grad)
      for (int k = 0; k < 9; ++k) (*grad)(i, k) += scale * Scalar(2) * (P(i, k) - Scalar(R(b, k)));
    return f2;
  }
  const Scalar f = sqrt(f2);
  const Scalar two_sqrt2 = Scalar(2) * sqrt(Scalar(2));
  const Scalar x = f / two_sqrt2;
  if (!(x < Scalar(1))) return Scalar(2) * asin(Scalar(1));  // capped at π: flat, no gradient
  if (grad && f > Scalar(64) * tol<Scalar>::eps()) {
    // θ = 2 asin(x), x = ‖D‖/(2√2): ∂θ/∂D = 2/√(1 − x²) · D / (2√2 ‖D‖)
    const Scalar c = scale * Scalar(2) / (sqrt(Scalar(1) - x * x) * two_sqrt2 * f);
    for (int k = 0; k < 9; ++k) (*grad)(i, k) += c * (P(i, k) - Scalar(R(b, k)));
  }
  return Scalar(2) * asin(x);
}

template <class DP, class DR, class DW>
void check(const char* fn, const Eigen::MatrixBase<DP>& P, const Eigen::MatrixBase<DR>& R,
           const Eigen::MatrixBase<DW>& r, Eigen::Index n) {
  if (n < 1)
    gmap::detail::raise<invalid_argument>(fn, "n = ", n, "; pass n ≥ 1 proposals per sample");
  if (R.rows() < 1) gmap::detail::raise<invalid_argument>(fn, "empty batch; pass at least one row");
  gmap::detail::check_loss_shape(fn, "R", R, -1, 9);
  gmap::detail::check_loss_shape(fn, "proposals", P, R.rows() * n, 9);
  gmap::detail::check_loss_shape(fn, "r", r, R.rows(), 1);
  gmap::detail::check_loss_finite(fn, "proposals", P);
  gmap::detail::check_loss_finite(fn, "R", R);
  for (Eigen::Index b = 0; b < r.rows(); ++b)
    if (!(r(b, 0) >= 0) || !std::isfinite(double(r(b, 0))))
      gmap::detail::raise<invalid_argument>(
          fn, "r(", b, ") is ", double(r(b, 0)),
          "; weights must be finite and ≥ 0 (1: positive sample)");
}
}  // namespace gmap::detail::loss_min_of_n

namespace gmap::loss {

/// Min-of-N action-proposal loss (eq. 15), averaged over the batch:
///   L = (1/B) Σ_b r_b · min_{j < n} dist(R_z(b, j), R_b).
/// Only the closest of the n proposals of each sample is pulled towards the demonstrated
/// orientation, so the proposal head can keep n distinct modes (Fan, Su and Guibas 2017).
/// @param[in]  proposals  #B·n by 9: proposal j of sample b in row b·n + j, a 3×3 matrix
///                        row-major (column 3·r + c holds R(r, c))
/// @param[in]  R          #B by 9 demonstrated end-effector orientations, same layout
/// @param[in]  r          #B by 1 weights: 1 for a successful interaction, 0 for a failed one
/// @param[in]  n          proposals per sample (the paper's 100)
/// @param[in]  d          the distance (default: the geodesic angle)
/// @param[out] best       if non-null, resized to B: the chosen j of each sample (ties: lowest j)
template <class DP, class DR, class DW>
typename DP::Scalar min_of_n_rotation_loss(const Eigen::MatrixBase<DP>& proposals,
                                           const Eigen::MatrixBase<DR>& R,
                                           const Eigen::MatrixBase<DW>& r, Eigen::Index n,
                                           RotationDistance d = RotationDistance::angle,
                                           std::vector<Eigen::Index>* best = nullptr) {
  using Scalar = typename DP::Scalar;
  using Grad = Eigen::Matrix<Scalar, Eigen::Dynamic, 9, Eigen::RowMajor>;
  constexpr const char* fn = "min_of_n_rotation_loss";
  detail::loss_min_of_n::check(fn, proposals, R, r, n);
  if (best) best->assign(std::size_t(R.rows()), 0);
  Scalar sum(0);
  for (Eigen::Index b = 0; b < R.rows(); ++b) {
    Scalar m(0);
    for (Eigen::Index j = 0; j < n; ++j) {
      const Scalar dj = detail::loss_min_of_n::distance<DP, DR, Grad>(proposals, b * n + j, R, b, d,
                                                                      Scalar(0), nullptr);
      if (j == 0 || dj < m) {
        m = dj;
        if (best) (*best)[std::size_t(b)] = j;
      }
    }
    sum += Scalar(r(b, 0)) * m;
  }
  return sum / Scalar(R.rows());
}

/// Backward of min_of_n_rotation_loss: adds dloss · r_b / B · ∂dist/∂R_z to the chosen
/// proposal's row of each sample (the other n − 1 rows get nothing; ties take the lowest j).
/// The angle's gradient is 0 where it is not differentiable: at R_z = R and at the cap π.
/// @param[in,out] dproposals  #B·n by 9, accumulated (empty: sized and zeroed)
template <class DP, class DR, class DW, class DG>
void min_of_n_rotation_loss_backward(const Eigen::MatrixBase<DP>& proposals,
                                     const Eigen::MatrixBase<DR>& R, const Eigen::MatrixBase<DW>& r,
                                     Eigen::Index n, RotationDistance d, typename DP::Scalar dloss,
                                     Eigen::PlainObjectBase<DG>& dproposals) {
  using Scalar = typename DP::Scalar;
  constexpr const char* fn = "min_of_n_rotation_loss_backward";
  detail::loss_min_of_n::check(fn, proposals, R, r, n);
  detail::prepare_loss_gradient(fn, "dproposals", dproposals, proposals.rows(), 9);
  std::vector<Eigen::Index> best;
  min_of_n_rotation_loss(proposals, R, r, n, d, &best);
  for (Eigen::Index b = 0; b < R.rows(); ++b) {
    // forward was: L += r_b/B · dist(R_z(b, best_b), R_b)
    const Scalar scale = dloss * Scalar(r(b, 0)) / Scalar(R.rows());
    detail::loss_min_of_n::distance(proposals, b * n + best[std::size_t(b)], R, b, d, scale,
                                    &dproposals);
  }
}

}  // namespace gmap::loss
