/// @file
/// Parameter initialization with an explicit seed: truncated normal (timm's trunc_normal_, used
/// for ViT / Point-MAE weights) and Xavier/Glorot uniform and normal (Glorot & Bengio,
/// AISTATS 2010). Reproducible across platforms and standard libraries.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/nn/parameter.hpp"

namespace gmap::nn {

/// The random source of the initializers: std::mt19937_64, whose output sequence the C++
/// standard fixes, with gmap's own conversion to doubles (std::uniform_real_distribution and
/// std::normal_distribution are implementation-defined, so they would make a seed mean different
/// weights with different standard libraries).
class InitRng {
 public:
  /// @param seed any value; equal seeds give equal sequences everywhere
  explicit InitRng(std::uint64_t seed) : engine_(seed) {}

  /// A uniform double in the open interval (0, 1): (k + 0.5) / 2^53 for a 53-bit integer k.
  double uniform() { return (double(engine_() >> 11) + 0.5) * 0x1.0p-53; }

 private:
  std::mt19937_64 engine_;
};

}  // namespace gmap::nn

namespace gmap::detail {

/// Standard normal CDF Φ(x) = ½ erfc(−x/√2).
inline double normal_cdf(double x) { return 0.5 * std::erfc(-x * 0.70710678118654752440); }

/// Inverse standard normal CDF Φ⁻¹(p), p ∈ (0, 1): P. J. Acklam's rational approximation
/// (relative error 1.15e-9) refined by one Halley step on Φ(x) − p, which brings it to about
/// double precision.
inline double normal_quantile(double p) {
  static constexpr double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,
                                 -2.759285104469687e+02, 1.383577518672690e+02,
                                 -3.066479806614716e+01, 2.506628277459239e+00};
  static constexpr double b[] = {-5.447609879822406e+01, 1.615858368580409e+02,
                                 -1.556989798598866e+02, 6.680131188771972e+01,
                                 -1.328068155288572e+01};
  static constexpr double c[] = {-7.784894002430293e-03, -3.223964580411365e-01,
                                 -2.400758277161838e+00, -2.549732539343734e+00,
                                 4.374664141464968e+00,  2.938163982698783e+00};
  static constexpr double d[] = {7.784695709041462e-03, 3.224671290700398e-01,
                                 2.445134137142996e+00, 3.754408661907416e+00};
  const double p_low = 0.02425;
  double x;
  if (p < p_low) {
    const double q = std::sqrt(-2.0 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  } else if (p <= 1.0 - p_low) {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0);
  } else {
    const double q = std::sqrt(-2.0 * std::log1p(-p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0);
  }
  // Halley: e = Φ(x) − p, u = e / φ(x), x ← x − u / (1 + x·u/2).
  const double e = normal_cdf(x) - p;
  const double u = e * 2.50662827463100050242 * std::exp(0.5 * x * x);
  return x - u / (1.0 + 0.5 * x * u);
}

/// Fans of a PyTorch-shaped weight: fan_in = shape[1]·receptive, fan_out = shape[0]·receptive,
/// receptive = prod(shape[2:]) (torch.nn.init._calculate_fan_in_and_fan_out).
inline void init_fans(const std::vector<std::int64_t>& shape, double& fan_in, double& fan_out,
                      const char* function) {
  if (shape.size() < 2)
    raise<invalid_argument>(function,
                            "fan in and fan out need a tensor of rank >= 2,"
                            " got rank ",
                            shape.size(), "; pass fan_in and fan_out explicitly");
  double receptive = 1;
  for (std::size_t k = 2; k < shape.size(); ++k) receptive *= double(shape[k]);
  fan_in = double(shape[1]) * receptive;
  fan_out = double(shape[0]) * receptive;
}

}  // namespace gmap::detail

namespace gmap::nn {

/// Fills M with samples of N(mean, std²) truncated to [a, b] (timm's trunc_normal_: a and b are
/// absolute bounds, not multiples of std). Inverse-CDF sampling: u ~ U(Φ(α), Φ(β)),
/// x = mean + std·Φ⁻¹(u), α = (a − mean)/std, β = (b − mean)/std, clamped to [a, b]. Entries are
/// drawn in row-major order, one uniform each.
/// @param[out] M     any dense matrix or Map (e.g. Parameter::value), rows×cols
/// @param[in]  mean  mean of the untruncated normal
/// @param[in]  std   its standard deviation, > 0
/// @param[in]  a,b   bounds, a < b
/// @param[in]  seed  random seed (equal seeds give equal values on every platform)
/// @throws gmap::invalid_argument if std ≤ 0, a ≥ b or a value is not finite
template <class Derived>
void trunc_normal(Eigen::DenseBase<Derived>& M, double mean, double std, double a, double b,
                  std::uint64_t seed) {
  using Scalar = typename Derived::Scalar;
  if (!(std > 0.0) || !std::isfinite(std) || !std::isfinite(mean) || std::isnan(a) ||
      std::isnan(b) || !(a < b))
    gmap::detail::raise<invalid_argument>("trunc_normal", "need std > 0 and a < b, got mean=", mean,
                                          " std=", std, " a=", a, " b=", b);
  double alpha = (a - mean) / std, beta = (b - mean) / std;
  // Sample in the lower half-line where Φ has full relative precision; mirror back if needed.
  const bool mirror = alpha > 0.0;
  if (mirror) std::swap(alpha, beta), alpha = -alpha, beta = -beta;
  const double lo = gmap::detail::normal_cdf(alpha), hi = gmap::detail::normal_cdf(beta);
  InitRng rng(seed);
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index j = 0; j < M.cols(); ++j) {
      const double u = lo + (hi - lo) * rng.uniform();
      // When [α, β] lies so far in the tail that Φ cannot tell the ends apart, u collapses to a
      // bound; the clamp keeps the result inside [a, b].
      double z = (u > 0.0 && u < 1.0) ? gmap::detail::normal_quantile(u) : alpha;
      if (mirror) z = -z;
      M(i, j) = Scalar(std::clamp(mean + std * z, a, b));
    }
}

/// trunc_normal on a parameter's value (e.g. std = 0.02, a = −2, b = 2 as ViT and Point-MAE do).
template <class Scalar>
void trunc_normal(Parameter<Scalar>& p, double mean, double std, double a, double b,
                  std::uint64_t seed) {
  trunc_normal(p.value, mean, std, a, b, seed);
}

/// Xavier/Glorot uniform: U(−bound, bound), bound = gain·√(6 / (fan_in + fan_out)).
/// @param[out] M        rows×cols; for a Linear weight (out × in) pass fan_in = cols, fan_out =
/// rows
/// @param[in]  fan_in   > 0
/// @param[in]  fan_out  > 0
/// @param[in]  gain     scale (1 for linear/sigmoid, √2 for ReLU)
/// @param[in]  seed     random seed
/// @throws gmap::invalid_argument for non-positive fans or a negative / non-finite gain
template <class Derived>
void xavier_uniform(Eigen::DenseBase<Derived>& M, double fan_in, double fan_out, double gain,
                    std::uint64_t seed) {
  using Scalar = typename Derived::Scalar;
  if (!(fan_in > 0.0) || !(fan_out > 0.0) || !(gain >= 0.0) || !std::isfinite(gain))
    gmap::detail::raise<invalid_argument>("xavier_uniform",
                                          "need fan_in, fan_out > 0 and gain >= 0"
                                          ", got fan_in=",
                                          fan_in, " fan_out=", fan_out, " gain=", gain);
  const double bound = gain * std::sqrt(6.0 / (fan_in + fan_out));
  InitRng rng(seed);
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index j = 0; j < M.cols(); ++j)
      M(i, j) = Scalar(bound * (2.0 * rng.uniform() - 1.0));
}

/// Xavier/Glorot normal: N(0, std²), std = gain·√(2 / (fan_in + fan_out)).
/// Same parameters and errors as xavier_uniform.
template <class Derived>
void xavier_normal(Eigen::DenseBase<Derived>& M, double fan_in, double fan_out, double gain,
                   std::uint64_t seed) {
  using Scalar = typename Derived::Scalar;
  if (!(fan_in > 0.0) || !(fan_out > 0.0) || !(gain >= 0.0) || !std::isfinite(gain))
    gmap::detail::raise<invalid_argument>("xavier_normal",
                                          "need fan_in, fan_out > 0 and gain >= 0"
                                          ", got fan_in=",
                                          fan_in, " fan_out=", fan_out, " gain=", gain);
  const double std = gain * std::sqrt(2.0 / (fan_in + fan_out));
  InitRng rng(seed);
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index j = 0; j < M.cols(); ++j)
      M(i, j) = Scalar(std * gmap::detail::normal_quantile(rng.uniform()));
}

/// xavier_uniform on a parameter, fans from its PyTorch shape (out, in, k...).
/// @throws gmap::invalid_argument if the shape has rank < 2
template <class Scalar>
void xavier_uniform(Parameter<Scalar>& p, double gain, std::uint64_t seed) {
  double fan_in, fan_out;
  gmap::detail::init_fans(p.shape, fan_in, fan_out, "xavier_uniform");
  xavier_uniform(p.value, fan_in, fan_out, gain, seed);
}

/// xavier_normal on a parameter, fans from its PyTorch shape (out, in, k...).
/// @throws gmap::invalid_argument if the shape has rank < 2
template <class Scalar>
void xavier_normal(Parameter<Scalar>& p, double gain, std::uint64_t seed) {
  double fan_in, fan_out;
  gmap::detail::init_fans(p.shape, fan_in, fan_out, "xavier_normal");
  xavier_normal(p.value, fan_in, fan_out, gain, seed);
}

}  // namespace gmap::nn
