/// @file
/// gmap::nn::CosineSchedule: linear warm-up then cosine annealing of the learning rate
/// (Loshchilov & Hutter, "SGDR", ICLR 2017; the schedule Point-MAE fine-tunes with).
#pragma once

#include <cmath>
#include <cstdint>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"

namespace gmap::nn {

/// Settings of a CosineSchedule.
struct CosineScheduleOptions {
  double base_lr = 1e-3;          ///< peak learning rate, reached at the end of warm-up
  double min_lr = 0.0;            ///< floor of the cosine, 0 ≤ min_lr ≤ base_lr
  std::int64_t total_steps = 1;   ///< steps (or epochs) of the whole schedule, ≥ 1
  std::int64_t warmup_steps = 0;  ///< linear warm-up steps, 0 ≤ warmup_steps ≤ total_steps
  double warmup_start_lr = 0.0;   ///< learning rate at step 0 of the warm-up, ≥ 0
  /// true: the cosine starts after warm-up (HuggingFace's get_cosine_schedule_with_warmup;
  /// timm with warmup_prefix=True). false: the cosine runs over all steps from 0 and warm-up
  /// only overrides its start (timm's CosineLRScheduler default, used by Point-MAE).
  bool warmup_prefix = true;
};

/// Learning rate as a function of the step t = 0, 1, 2, …:
/// \code
///   t < W:  lr = lr_w + (lr_max − lr_w) · t / W
///   else:   lr = lr_min + ½ (lr_max − lr_min) (1 + cos(π · τ / T))   while τ < T, lr_min after
///           with τ = t − W, T = total − W (warmup_prefix) or τ = t, T = total (otherwise)
/// \endcode
class CosineSchedule {
 public:
  /// @throws gmap::invalid_argument for negative or non-finite rates, min_lr > base_lr,
  ///   total_steps < 1, or warmup_steps outside [0, total_steps]
  explicit CosineSchedule(CosineScheduleOptions options) : o_(options) {
    auto bad = [](double x) { return !(x >= 0.0) || !std::isfinite(x); };
    if (bad(o_.base_lr) || bad(o_.min_lr) || bad(o_.warmup_start_lr))
      gmap::detail::raise<invalid_argument>("CosineSchedule",
                                            "learning rates must be finite and >= 0");
    if (o_.min_lr > o_.base_lr)
      gmap::detail::raise<invalid_argument>("CosineSchedule", "min_lr = ", o_.min_lr,
                                            " exceeds base_lr = ", o_.base_lr);
    if (o_.total_steps < 1)
      gmap::detail::raise<invalid_argument>("CosineSchedule", "total_steps = ", o_.total_steps,
                                            " must be >= 1");
    if (o_.warmup_steps < 0 || o_.warmup_steps > o_.total_steps)
      gmap::detail::raise<invalid_argument>("CosineSchedule", "warmup_steps = ", o_.warmup_steps,
                                            " must lie in [0, total_steps = ", o_.total_steps, "]");
  }

  /// The learning rate for step t (t ≥ 0; t ≥ total_steps gives min_lr).
  /// @throws gmap::invalid_argument if t < 0
  double operator()(std::int64_t t) const {
    if (t < 0) gmap::detail::raise<invalid_argument>("CosineSchedule", "step ", t, " < 0");
    if (t < o_.warmup_steps)
      return o_.warmup_start_lr +
             (o_.base_lr - o_.warmup_start_lr) * double(t) / double(o_.warmup_steps);
    const std::int64_t tau = o_.warmup_prefix ? t - o_.warmup_steps : t;
    const std::int64_t span = o_.warmup_prefix ? o_.total_steps - o_.warmup_steps : o_.total_steps;
    if (tau >= span) return o_.min_lr;
    return o_.min_lr + 0.5 * (o_.base_lr - o_.min_lr) *
                           (1.0 + std::cos(constants<double>::pi() * double(tau) / double(span)));
  }

  /// Sets the learning rate of `optimizer` (anything with set_lr(double), e.g. AdamW) for step t.
  template <class Optimizer>
  void apply(Optimizer& optimizer, std::int64_t t) const {
    optimizer.set_lr((*this)(t));
  }

  /// The settings this schedule was built with.
  const CosineScheduleOptions& options() const { return o_; }

 private:
  CosineScheduleOptions o_;
};

}  // namespace gmap::nn
