/// @file
/// Trapezoidal (velocity- and acceleration-limited) time scaling of a path of given length.
#pragma once

#include <algorithm>
#include <cmath>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/detail/finite.hpp"

namespace gmap {

/// Minimum-time rest-to-rest profile s(t) over a path of length D with |ṡ| ≤ v_max and
/// |s̈| ≤ a_max (Lynch & Park, "Modern Robotics", section 9.2.2.2): accelerate at a_max,
/// cruise at v_max, decelerate at a_max. When D < v_max²/a_max the cruise phase vanishes and
/// the profile is triangular with peak speed √(D·a_max).
///
/// Units are whatever the path uses (metres, radians); the profile is monotone, so
/// time_at(position(t)) = t.
/// @tparam Scalar float or double
template <class Scalar>
class TrapezoidalProfile {
 public:
  /// A zero-length profile (duration 0).
  TrapezoidalProfile() = default;

  /// @param[in] distance  path length D ≥ 0
  /// @param[in] v_max     speed limit > 0
  /// @param[in] a_max     acceleration limit > 0
  /// @throws gmap::invalid_argument for D < 0, non-positive or non-finite limits
  TrapezoidalProfile(Scalar distance, Scalar v_max, Scalar a_max) {
    using std::sqrt;
    constexpr const char* fn = "TrapezoidalProfile";
    if (!(distance >= Scalar(0)) || !detail::is_finite(distance))
      detail::raise<invalid_argument>(fn, "distance = ", distance,
                                      " is negative or not finite; pass the path length >= 0");
    if (!(v_max > Scalar(0)) || !detail::is_finite(v_max))
      detail::raise<invalid_argument>(fn, "v_max = ", v_max, " must be positive and finite");
    if (!(a_max > Scalar(0)) || !detail::is_finite(a_max))
      detail::raise<invalid_argument>(fn, "a_max = ", a_max, " must be positive and finite");
    D_ = distance;
    a_ = a_max;
    if (D_ * a_max >= v_max * v_max) {
      v_ = v_max;
      t_a_ = v_max / a_max;
      t_c_ = (D_ - v_max * t_a_) / v_max;
    } else {
      v_ = sqrt(D_ * a_max);
      t_a_ = v_ / a_max;
      t_c_ = Scalar(0);
    }
    T_ = Scalar(2) * t_a_ + t_c_;
  }

  /// Total duration T.
  Scalar duration() const { return T_; }
  /// Path length D.
  Scalar distance() const { return D_; }
  /// Peak speed reached (v_max or the triangular peak).
  Scalar peak_speed() const { return v_; }

  /// Position s(t) ∈ [0, D]; t is clamped to [0, T].
  Scalar position(Scalar t) const {
    t = std::clamp(t, Scalar(0), T_);
    if (t <= t_a_) return Scalar(0.5) * a_ * t * t;
    if (t <= t_a_ + t_c_) return Scalar(0.5) * a_ * t_a_ * t_a_ + v_ * (t - t_a_);
    const Scalar r = T_ - t;
    return std::max(Scalar(0), D_ - Scalar(0.5) * a_ * r * r);
  }

  /// Speed ṡ(t) ≥ 0; zero outside [0, T].
  Scalar velocity(Scalar t) const {
    if (t <= Scalar(0) || t >= T_) return Scalar(0);
    if (t <= t_a_) return a_ * t;
    if (t <= t_a_ + t_c_) return v_;
    return a_ * (T_ - t);
  }

  /// Acceleration s̈(t): +a_max, 0 or −a_max by phase; zero outside (0, T).
  Scalar acceleration(Scalar t) const {
    if (t <= Scalar(0) || t >= T_) return Scalar(0);
    if (t < t_a_) return a_;
    if (t <= t_a_ + t_c_) return Scalar(0);
    return -a_;
  }

  /// The inverse of position(): the time at which the path reaches s (clamped to [0, D]).
  Scalar time_at(Scalar s) const {
    using std::sqrt;
    s = std::clamp(s, Scalar(0), D_);
    if (T_ <= Scalar(0)) return Scalar(0);
    const Scalar d_a = Scalar(0.5) * a_ * t_a_ * t_a_;
    if (s <= d_a) return sqrt(Scalar(2) * s / a_);
    if (s <= D_ - d_a) return t_a_ + (s - d_a) / v_;
    return std::max(t_a_ + t_c_, T_ - sqrt(std::max(Scalar(0), Scalar(2) * (D_ - s) / a_)));
  }

 private:
  Scalar D_ = Scalar(0), a_ = Scalar(1), v_ = Scalar(0);
  Scalar t_a_ = Scalar(0), t_c_ = Scalar(0), T_ = Scalar(0);
};

}  // namespace gmap
