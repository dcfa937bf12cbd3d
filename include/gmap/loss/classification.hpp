/// @file
/// Classification losses of GMAP: binary cross-entropy on logits (movability τ and joint type ρ,
/// eq. 8 and 13; action scoring, eq. 17) and softmax cross-entropy (part segmentation γ, eq. 8).
///
/// Each loss is a pair: `f(...)` returns the mean loss, `f_backward(..., dloss, dlogits)` adds
/// dloss · ∂loss/∂logits to `dlogits` (an empty `dlogits` is sized and zeroed first). Both take
/// logits, never probabilities, so that no log of 0 or 1 is ever evaluated.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "gmap/core/error.hpp"
#include "gmap/loss/detail/checks.hpp"

namespace gmap::loss {

/// Mean binary cross-entropy on logits (eq. 8's L_bce, eq. 13's L_type, eq. 17's L_AS):
///   L = (1/N) Σ_i −[t_i log σ(z_i) + (1 − t_i) log(1 − σ(z_i))]
///     = (1/N) Σ_i max(z_i, 0) − z_i t_i + log(1 + exp(−|z_i|))     (the overflow-free form).
/// @param[in] z  #N by 1 logits (N ≥ 1)
/// @param[in] t  #N by 1 targets in [0, 1] (1: movable / prismatic / successful action)
/// @return L
template <class DerivedZ, class DerivedT>
typename DerivedZ::Scalar binary_cross_entropy_with_logits(const Eigen::MatrixBase<DerivedZ>& z,
                                                           const Eigen::MatrixBase<DerivedT>& t) {
  using Scalar = typename DerivedZ::Scalar;
  using std::abs;
  using std::exp;
  using std::log1p;
  constexpr const char* fn = "binary_cross_entropy_with_logits";
  if (z.rows() < 1) detail::raise<invalid_argument>(fn, "no logits; pass at least one row");
  detail::check_loss_shape(fn, "z", z, -1, 1);
  detail::check_loss_shape(fn, "t", t, z.rows(), 1);
  detail::check_loss_finite(fn, "z", z);
  for (Eigen::Index i = 0; i < t.rows(); ++i)
    if (!(t(i, 0) >= Scalar(0) && t(i, 0) <= Scalar(1)))
      detail::raise<invalid_argument>(fn, "t(", i, ") is ", double(t(i, 0)),
                                      "; targets must lie in [0, 1]");
  Scalar sum(0);
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    const Scalar zi = z(i, 0);
    sum += (zi > Scalar(0) ? zi : Scalar(0)) - zi * Scalar(t(i, 0)) + log1p(exp(-abs(zi)));
  }
  return sum / Scalar(z.rows());
}

/// Backward of binary_cross_entropy_with_logits: dz_i += dloss · (σ(z_i) − t_i) / N.
/// @param[in]     z, t    as in the forward
/// @param[in]     dloss   ∂(total)/∂L (1 for a loss used alone)
/// @param[in,out] dz      #N by 1, accumulated (empty: sized and zeroed)
template <class DerivedZ, class DerivedT, class DerivedG>
void binary_cross_entropy_with_logits_backward(const Eigen::MatrixBase<DerivedZ>& z,
                                               const Eigen::MatrixBase<DerivedT>& t,
                                               typename DerivedZ::Scalar dloss,
                                               Eigen::PlainObjectBase<DerivedG>& dz) {
  using Scalar = typename DerivedZ::Scalar;
  using std::exp;
  constexpr const char* fn = "binary_cross_entropy_with_logits_backward";
  if (z.rows() < 1) detail::raise<invalid_argument>(fn, "no logits; pass at least one row");
  detail::check_loss_shape(fn, "z", z, -1, 1);
  detail::check_loss_shape(fn, "t", t, z.rows(), 1);
  detail::prepare_loss_gradient(fn, "dz", dz, z.rows(), 1);
  const Scalar scale = dloss / Scalar(z.rows());
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    // forward was: ℓ_i = max(z_i, 0) − z_i t_i + log(1 + exp(−|z_i|)), so ∂ℓ_i/∂z_i = σ(z_i) − t_i
    const Scalar zi = z(i, 0);
    const Scalar e = exp(zi > Scalar(0) ? -zi : zi);  // ≤ 1: no overflow
    const Scalar sigma = zi > Scalar(0) ? Scalar(1) / (Scalar(1) + e) : e / (Scalar(1) + e);
    dz(i, 0) += scale * (sigma - Scalar(t(i, 0)));
  }
}

}  // namespace gmap::loss

namespace gmap::detail::loss_ce {
/// Checks the arguments of cross_entropy[_backward] and returns the number of labelled rows.
template <class DerivedZ, class DerivedY>
Eigen::Index check(const char* fn, const Eigen::MatrixBase<DerivedZ>& z,
                   const Eigen::MatrixBase<DerivedY>& y) {
  static_assert(
      std::is_integral_v<typename DerivedY::Scalar>,
      "gmap::loss::cross_entropy: labels must be an integer vector (e.g. Eigen::VectorXi)");
  if (z.cols() < 1)
    gmap::detail::raise<invalid_argument>(fn, "z has no columns; pass K ≥ 1 classes");
  if (y.size() != z.rows())
    gmap::detail::raise<invalid_argument>(fn, "y has ", y.size(), " labels for ", z.rows(),
                                          " rows of logits; pass one label per row");
  gmap::detail::check_loss_finite(fn, "z", z);
  Eigen::Index m = 0;
  for (Eigen::Index i = 0; i < y.size(); ++i) {
    const auto label = y.derived().coeff(i);
    if (label >= static_cast<decltype(label)>(z.cols()))
      gmap::detail::raise<invalid_argument>(fn, "y(", i, ") = ", label, " but there are only ",
                                            z.cols(),
                                            " classes; labels must be < K (or < 0 to ignore)");
    if (label >= 0) ++m;
  }
  return m;
}
/// log Σ_k exp(z_ik) with the row maximum subtracted first.
template <class Derived>
typename Derived::Scalar log_sum_exp_row(const Eigen::MatrixBase<Derived>& z, Eigen::Index i) {
  using Scalar = typename Derived::Scalar;
  using std::exp;
  using std::log;
  Scalar mx = z(i, 0);
  for (Eigen::Index k = 1; k < z.cols(); ++k) mx = z(i, k) > mx ? Scalar(z(i, k)) : mx;
  Scalar s(0);
  for (Eigen::Index k = 0; k < z.cols(); ++k) s += exp(z(i, k) - mx);
  return mx + log(s);
}
}  // namespace gmap::detail::loss_ce

namespace gmap::loss {

/// Mean softmax cross-entropy over the labelled rows (eq. 8's L_ce for part segmentation):
///   L = (1/M) Σ_{i: y_i ≥ 0} [log Σ_k exp(z_ik) − z_{i,y_i}],   M = #{i : y_i ≥ 0}.
/// Rows whose label is negative are ignored (unlabelled points); L = 0 when every row is.
/// @param[in] z  #N by K logits (K ≥ 1)
/// @param[in] y  #N integer labels in [0, K), or negative to ignore the row (any integer vector)
/// @return L
template <class DerivedZ, class DerivedY>
typename DerivedZ::Scalar cross_entropy(const Eigen::MatrixBase<DerivedZ>& z,
                                        const Eigen::MatrixBase<DerivedY>& y) {
  using Scalar = typename DerivedZ::Scalar;
  const Eigen::Index m = detail::loss_ce::check("cross_entropy", z, y);
  if (m == 0) return Scalar(0);
  Scalar sum(0);
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    const auto label = y.derived().coeff(i);
    if (label < 0) continue;
    sum += detail::loss_ce::log_sum_exp_row(z, i) - z(i, Eigen::Index(label));
  }
  return sum / Scalar(m);
}

/// Backward of cross_entropy: dz_ik += dloss · (softmax(z_i)_k − [k = y_i]) / M for labelled rows
/// (ignored rows get nothing).
/// @param[in]     z, y    as in the forward
/// @param[in]     dloss   ∂(total)/∂L
/// @param[in,out] dz      #N by K, accumulated (empty: sized and zeroed)
template <class DerivedZ, class DerivedY, class DerivedG>
void cross_entropy_backward(const Eigen::MatrixBase<DerivedZ>& z,
                            const Eigen::MatrixBase<DerivedY>& y, typename DerivedZ::Scalar dloss,
                            Eigen::PlainObjectBase<DerivedG>& dz) {
  using Scalar = typename DerivedZ::Scalar;
  using std::exp;
  constexpr const char* fn = "cross_entropy_backward";
  const Eigen::Index m = detail::loss_ce::check(fn, z, y);
  detail::prepare_loss_gradient(fn, "dz", dz, z.rows(), z.cols());
  if (m == 0) return;
  const Scalar scale = dloss / Scalar(m);
  for (Eigen::Index i = 0; i < z.rows(); ++i) {
    const auto label = y.derived().coeff(i);
    if (label < 0) continue;
    // forward was: ℓ_i = lse(z_i) − z_{i,y_i}, so ∂ℓ_i/∂z_ik = softmax(z_i)_k − [k = y_i]
    const Scalar lse = detail::loss_ce::log_sum_exp_row(z, i);
    for (Eigen::Index k = 0; k < z.cols(); ++k)
      dz(i, k) += scale * (exp(z(i, k) - lse) - (k == Eigen::Index(label) ? Scalar(1) : Scalar(0)));
  }
}

}  // namespace gmap::loss
