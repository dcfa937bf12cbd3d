/// @file
/// gmap::nn::AdamW: Adam with decoupled weight decay (Loshchilov & Hutter, ICLR 2019), step for
/// step the update of torch.optim.AdamW / torch::optim::AdamW.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/nn/parameter.hpp"

namespace gmap::nn {

/// AdamW hyper-parameters; the defaults are PyTorch's.
///
/// They are double whatever the parameters' Scalar, as in PyTorch: the per-step coefficients
/// (1 − lr·wd, lr / (1 − β1^t), √(1 − β2^t)) are computed in double and rounded to Scalar once,
/// which is what makes a float run match libtorch's float run to the last few ulps.
struct AdamWOptions {
  double lr = 1e-3;            ///< learning rate ≥ 0 (a schedule may change it between steps)
  double beta1 = 0.9;          ///< first-moment decay, 0 ≤ β1 < 1
  double beta2 = 0.999;        ///< second-moment decay, 0 ≤ β2 < 1
  double eps = 1e-8;           ///< added to √v̂ (not inside the root), ≥ 0
  double weight_decay = 1e-2;  ///< decoupled decay λ ≥ 0
  bool amsgrad = false;        ///< use the running maximum of v (Reddi et al., ICLR 2018)
};

/// AdamW over a set of parameters (the views returned by layers' `parameters()`).
///
/// One step(), for every trainable parameter p with gradient g, t = steps() after increment:
/// \code
///   p ← p · (1 − lr·λ)                                  (decoupled weight decay, first)
///   m ← β1·m + (1 − β1)·g
///   v ← β2·v + (1 − β2)·g²
///   v_max ← max(v_max, v)                               (amsgrad only; v_max replaces v below)
///   p ← p − lr/(1 − β1^t) · m / (√v / √(1 − β2^t) + eps)
/// \endcode
/// exactly as PyTorch orders it (torch/optim/adamw.py, single-tensor path). Parameters with
/// `trainable == false` (BatchNorm buffers) are left alone. step() allocates nothing.
///
/// The optimizer keeps copies of the Parameter views, so the layers owning them must outlive it
/// and must not be moved.
/// @tparam Scalar float or double
template <class Scalar>
class AdamW {
 public:
  /// Row-major matrix holding one moment of one parameter.
  using Matrix = RowMatrix<Scalar>;

  /// Optimizer state of one parameter (each rows×cols like the parameter; empty for a
  /// non-trainable one; max_exp_avg_sq is empty unless amsgrad).
  struct State {
    Matrix exp_avg;         ///< m, first moment
    Matrix exp_avg_sq;      ///< v, second moment
    Matrix max_exp_avg_sq;  ///< running max of v (amsgrad)
  };

  /// @param[in] parameters  the parameters to optimize (views; see the class note on lifetime)
  /// @param[in] options     hyper-parameters
  /// @throws gmap::invalid_argument for an out-of-range hyper-parameter, or a trainable
  ///   parameter whose grad does not have its value's shape
  explicit AdamW(std::vector<Parameter<Scalar>> parameters, AdamWOptions options = {})
      : parameters_(std::move(parameters)), options_(options) {
    validate(options_, "AdamW");
    state_.resize(parameters_.size());
    for (std::size_t i = 0; i < parameters_.size(); ++i) {
      const auto& p = parameters_[i];
      if (!p.trainable) continue;
      if (p.grad.rows() != p.value.rows() || p.grad.cols() != p.value.cols())
        gmap::detail::raise<invalid_argument>("AdamW", "parameter '", p.name, "' has a ",
                                              p.grad.rows(), "x", p.grad.cols(), " gradient for a ",
                                              p.value.rows(), "x", p.value.cols(),
                                              " value; pass the layer's parameters()");
      state_[i].exp_avg = Matrix::Zero(p.value.rows(), p.value.cols());
      state_[i].exp_avg_sq = Matrix::Zero(p.value.rows(), p.value.cols());
      if (options_.amsgrad) state_[i].max_exp_avg_sq = Matrix::Zero(p.value.rows(), p.value.cols());
    }
    decay_.assign(parameters_.size(), 1);
  }

  /// Turns weight decay off for every parameter where `exclude(parameter)` is true (the others
  /// keep options().weight_decay), like PyTorch's second param group with weight_decay = 0.
  /// Point-MAE and timm exclude biases, 1-D parameters and tokens: pass point_mae_no_weight_decay.
  /// @param[in] exclude  callable `bool(const Parameter<Scalar>&)`
  template <class Predicate>
  void exclude_from_weight_decay(Predicate exclude) {
    for (std::size_t i = 0; i < parameters_.size(); ++i)
      if (exclude(parameters_[i])) decay_[i] = 0;
  }

  /// Whether parameter i (index into parameters()) receives weight decay.
  bool decays(std::size_t i) const { return decay_.at(i) != 0; }

  /// One AdamW update of every trainable parameter from its current gradient (see the class
  /// documentation for the formula). Gradients are not cleared; call zero_grad().
  void step() {
    using std::sqrt;
    ++steps_;
    const AdamWOptions& o = options_;
    const double bias_correction1 = 1.0 - std::pow(o.beta1, double(steps_));
    const double bias_correction2 = 1.0 - std::pow(o.beta2, double(steps_));
    const Scalar decay = Scalar(1.0 - o.lr * o.weight_decay);
    const Scalar beta1 = Scalar(o.beta1), one_minus_beta1 = Scalar(1.0 - o.beta1);
    const Scalar beta2 = Scalar(o.beta2), one_minus_beta2 = Scalar(1.0 - o.beta2);
    const Scalar bc2_sqrt = Scalar(std::sqrt(bias_correction2));
    const Scalar eps = Scalar(o.eps);
    const Scalar neg_step_size = Scalar(-(o.lr / bias_correction1));
    for (std::size_t i = 0; i < parameters_.size(); ++i) {
      auto& p = parameters_[i];
      if (!p.trainable || p.value.size() == 0) continue;
      auto value = p.value.array();
      const auto grad = p.grad.array();
      auto m = state_[i].exp_avg.array();
      auto v = state_[i].exp_avg_sq.array();
      // PyTorch: param.mul_(1 - lr * weight_decay)
      if (o.weight_decay != 0.0 && decay_[i]) value *= decay;
      // exp_avg.mul_(beta1).add_(grad, alpha=1 - beta1)
      m = m * beta1 + one_minus_beta1 * grad;
      // exp_avg_sq.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
      v = v * beta2 + one_minus_beta2 * grad * grad;
      if (o.amsgrad) {
        auto vmax = state_[i].max_exp_avg_sq.array();
        vmax = vmax.max(v);
        // denom = (max_exp_avg_sq.sqrt() / bias_correction2_sqrt).add_(eps)
        // param.addcdiv_(exp_avg, denom, value=-step_size)
        value = value + neg_step_size * m / (vmax.sqrt() / bc2_sqrt + eps);
      } else {
        value = value + neg_step_size * m / (v.sqrt() / bc2_sqrt + eps);
      }
    }
  }

  /// Sets every trainable parameter's gradient to zero.
  void zero_grad() {
    for (auto& p : parameters_)
      if (p.trainable) p.grad.setZero();
  }

  /// Current hyper-parameters (mutable: a schedule sets `lr` between steps).
  AdamWOptions& options() { return options_; }
  const AdamWOptions& options() const { return options_; }

  /// Sets the learning rate used by the next step().
  /// @throws gmap::invalid_argument if lr < 0 or not finite
  void set_lr(double lr) {
    if (!(lr >= 0.0) || !std::isfinite(lr))
      gmap::detail::raise<invalid_argument>("AdamW::set_lr", "lr = ", lr,
                                            " must be finite and >= 0");
    options_.lr = lr;
  }
  /// The learning rate of the next step().
  double lr() const { return options_.lr; }

  /// Number of step() calls so far (t of the last update; PyTorch's state['step']).
  std::int64_t steps() const { return steps_; }

  /// Restores the step counter (with the moments, when resuming; see training_state.hpp).
  /// @throws gmap::invalid_argument if steps < 0
  void set_steps(std::int64_t steps) {
    if (steps < 0)
      gmap::detail::raise<invalid_argument>("AdamW::set_steps", "steps = ", steps, " < 0");
    steps_ = steps;
  }

  /// The optimized parameters, in construction order.
  const std::vector<Parameter<Scalar>>& parameters() const { return parameters_; }

  /// Per-parameter state, aligned with parameters() (mutable for restoring a training state).
  std::vector<State>& state() { return state_; }
  const std::vector<State>& state() const { return state_; }

  /// Throws gmap::invalid_argument naming `function` if an option is out of range.
  static void validate(const AdamWOptions& o, const char* function) {
    auto finite = [](double x) { return std::isfinite(x); };
    if (!(o.lr >= 0.0) || !finite(o.lr))
      gmap::detail::raise<invalid_argument>(function, "lr = ", o.lr, " must be finite and >= 0");
    if (!(o.beta1 >= 0.0 && o.beta1 < 1.0) || !(o.beta2 >= 0.0 && o.beta2 < 1.0))
      gmap::detail::raise<invalid_argument>(function, "betas (", o.beta1, ", ", o.beta2,
                                            ") must lie in [0, 1)");
    if (!(o.eps >= 0.0) || !finite(o.eps))
      gmap::detail::raise<invalid_argument>(function, "eps = ", o.eps, " must be finite and >= 0");
    if (!(o.weight_decay >= 0.0) || !finite(o.weight_decay))
      gmap::detail::raise<invalid_argument>(function, "weight_decay = ", o.weight_decay,
                                            " must be finite and >= 0");
  }

 private:
  std::vector<Parameter<Scalar>> parameters_;
  AdamWOptions options_;
  std::vector<State> state_;
  std::vector<unsigned char> decay_;  // 1: apply weight decay to parameter i
  std::int64_t steps_ = 0;
};

/// The weight-decay exclusion rule of Point-MAE's `add_weight_decay` (and, for the first two
/// parts, timm's `param_groups_weight_decay`): parameters of rank ≤ 1 (biases, norm weights),
/// names ending in ".bias", and names containing "token" (cls_token, mask_token) get no decay.
/// Use with AdamW::exclude_from_weight_decay.
template <class Scalar>
bool point_mae_no_weight_decay(const Parameter<Scalar>& p) {
  const std::string suffix = ".bias";
  const bool bias = p.name == "bias" ||
                    (p.name.size() >= suffix.size() &&
                     p.name.compare(p.name.size() - suffix.size(), suffix.size(), suffix) == 0);
  return bias || p.shape.size() <= 1 || p.name.find("token") != std::string::npos;
}

}  // namespace gmap::nn
