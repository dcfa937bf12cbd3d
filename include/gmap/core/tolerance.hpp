/// @file
/// Precision-scaled tolerances `gmap::tol<Scalar>` and mathematical constants (STYLE R3, R4).
#pragma once

#include <cmath>
#include <limits>
#include <type_traits>

namespace gmap {

namespace detail {
/// The real type under a scalar: itself for float/double, `Value` for autodiff-like types that
/// expose `Scalar::Real` or Eigen's `AutoDiffScalar<...>::Real`.
template <class Scalar, class = void>
struct real_of {
  using type = Scalar;
};
template <class Scalar>
struct real_of<Scalar, std::void_t<typename Scalar::Real>> {
  using type = typename real_of<typename Scalar::Real>::type;
};
}  // namespace detail

/// The underlying real floating-point type of `Scalar` (e.g. double for AutoDiffScalar<VectorXd>).
template <class Scalar>
using real_t = typename detail::real_of<Scalar>::type;

/// Tolerances as fractional powers of the machine epsilon of the underlying real type, so a
/// test or branch threshold means the same thing in float, double and autodiff (FCL's rationale:
/// eps^(1/2) is where the truncation of a first-order series drops below rounding, eps^(3/4) and
/// eps^(7/8) are tighter comparison tolerances that still survive a few rounding steps).
template <class Scalar>
struct tol {
  using Real = real_t<Scalar>;
  static_assert(std::is_floating_point_v<Real>,
                "gmap::tol<Scalar>: Scalar must be a floating-point type or wrap one (Real)");
  /// Machine epsilon: float 1.19e-7, double 2.22e-16.
  static constexpr Real eps() { return std::numeric_limits<Real>::epsilon(); }
  /// eps^(1/2): float 3.45e-4, double 1.49e-8.
  static Real eps_12() { return std::sqrt(eps()); }
  /// eps^(3/4): float 6.4e-6, double 1.8e-12.
  static Real eps_34() { return std::pow(eps(), Real(0.75)); }
  /// eps^(7/8): float 8.7e-7, double 2.2e-14.
  static Real eps_78() { return std::pow(eps(), Real(0.875)); }
  /// eps^(1/3): float 4.9e-3, double 6.06e-6; the optimal central finite-difference step.
  static Real eps_13() { return std::cbrt(eps()); }
};

/// Mathematical constants in the precision of `Scalar`.
template <class Scalar>
struct constants {
  static Scalar pi() { return Scalar(3.141592653589793238462643383279502884L); }
  static Scalar two_pi() { return Scalar(6.283185307179586476925286766559005768L); }
  static Scalar half_pi() { return Scalar(1.570796326794896619231321691639751442L); }
};

}  // namespace gmap
