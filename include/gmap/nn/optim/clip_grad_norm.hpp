/// @file
/// gmap::nn::clip_grad_norm: rescale all gradients together so that their global norm is at
/// most max_norm (Pascanu et al., ICML 2013), as torch.nn.utils.clip_grad_norm_.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/nn/parameter.hpp"

namespace gmap::nn {

/// Global-norm gradient clipping over every trainable parameter.
///
/// total = ‖(‖g_1‖_p, …, ‖g_n‖_p)‖_p (p = ∞: the largest |g|); every gradient is multiplied by
/// min(1, max_norm / (total + 1e-6)), the 1e-6 guarding against division by zero as in PyTorch.
/// Parameters with `trainable == false` are ignored.
/// @tparam Scalar float or double
/// @param[in,out] parameters          the parameters whose `grad` is rescaled in place
/// @param[in]     max_norm            the largest allowed global norm, ≥ 0
/// @param[in]     norm_type           p ≥ 1, or +infinity for the max norm (default 2)
/// @param[in]     error_if_nonfinite  throw instead of scaling when total is NaN or ±inf
/// @return the global norm before clipping
/// @throws gmap::invalid_argument for max_norm < 0 or norm_type < 1 (or NaN);
///   gmap::runtime_error if error_if_nonfinite and the norm is not finite (gradients untouched)
template <class Scalar>
Scalar clip_grad_norm(std::vector<Parameter<Scalar>>& parameters, double max_norm,
                      double norm_type = 2.0, bool error_if_nonfinite = false) {
  using std::abs;
  using std::pow;
  using std::sqrt;
  if (!(max_norm >= 0.0))
    gmap::detail::raise<invalid_argument>("clip_grad_norm", "max_norm = ", max_norm,
                                          " must be >= 0");
  if (!(norm_type >= 1.0))
    gmap::detail::raise<invalid_argument>("clip_grad_norm", "norm_type = ", norm_type,
                                          " must be >= 1 (or infinity for the max norm)");
  const bool inf_norm = std::isinf(norm_type);
  const Scalar p = Scalar(norm_type);
  // Pass 1: per-parameter norms combined into the global one (PyTorch stacks them; same maths).
  Scalar total(0);
  bool any = false;
  for (const auto& param : parameters) {
    if (!param.trainable || param.grad.size() == 0) continue;
    any = true;
    if (inf_norm) {
      const Scalar m = param.grad.cwiseAbs().maxCoeff();
      total = (m > total || std::isnan(double(m))) ? m : total;
    } else if (norm_type == 2.0) {
      const Scalar n = param.grad.norm();
      total += n * n;
    } else {
      Scalar s(0);
      for (Eigen::Index k = 0; k < param.grad.size(); ++k) s += pow(abs(param.grad.data()[k]), p);
      const Scalar n = pow(s, Scalar(1) / p);
      total += pow(n, p);
    }
  }
  if (!any) return Scalar(0);
  if (!inf_norm) total = norm_type == 2.0 ? sqrt(total) : pow(total, Scalar(1) / p);
  if (error_if_nonfinite && !std::isfinite(double(total)))
    gmap::detail::raise<runtime_error>(
        "clip_grad_norm", "the total gradient norm is ", double(total),
        "; the gradients contain NaN or inf (lower the learning rate, "
        "or pass error_if_nonfinite = false)");
  // Pass 2: scale by min(1, max_norm / (total + 1e-6)).
  const Scalar coef = Scalar(max_norm) / (total + Scalar(1e-6));
  if (coef < Scalar(1) || std::isnan(double(coef)))
    for (auto& param : parameters)
      if (param.trainable) param.grad *= coef;
  return total;
}

}  // namespace gmap::nn
