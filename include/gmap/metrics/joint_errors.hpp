/// @file
/// Joint-parameter metrics of the GMAP paper's Tables 1 and 2: axis orientation error (°),
/// revolute axis position error, axis-line distance, state error, joint-type accuracy and the
/// JointErrorStats running means that turn per-sample errors into a table row.
///
/// Notation follows the paper ("Para-Net", eq. 10–13): a prediction {ρ, o, u, s} (type,
/// orientation, a point on the axis, normalized state) is compared with the truth
/// {ρ̂, ô, û, ŝ}. Table 1 reports, per dataset, the mean over test samples of the orientation
/// error for revolute and prismatic joints ("Ori", "Prismatic Ori", degrees), the revolute
/// position error ("Revolute Pos", in the units of the normalized cloud) and the state error
/// ("State": degrees for revolute joints, i.e. |s − ŝ|·L in degrees, normalized for prismatic
/// ones); keep one JointErrorStats per true joint type to fill both column groups.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross()
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <type_traits>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"

namespace gmap::detail {

// These helpers are local to joint_errors.hpp (prefixed joint_metrics_) so that the two metrics
// headers stay independent of each other.

/// Quiet NaN of `Scalar`.
template <class Scalar>
Scalar joint_metrics_nan() {
  return Scalar(std::numeric_limits<real_t<Scalar>>::quiet_NaN());
}

/// True when x is neither NaN nor ±∞ (NaN fails every comparison).
template <class Scalar>
bool joint_metrics_finite(const Scalar& x) {
  using std::abs;
  return abs(x) <= Scalar(std::numeric_limits<real_t<Scalar>>::max());
}

/// Copies a 3-vector argument (3×1 or 1×3) after checking its size and finiteness.
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> joint_metrics_vec3(
    const Eigen::MatrixBase<Derived>& v, const char* caller, const char* name) {
  using Scalar = typename Derived::Scalar;
  static_assert(std::is_floating_point_v<real_t<Scalar>>,
                "gmap::metrics: joint parameters must have a floating-point Scalar");
  if (v.size() != 3 || (v.rows() != 1 && v.cols() != 1))
    detail::raise<invalid_argument>(caller, name, " is ", v.rows(), "x", v.cols(),
                                    "; pass a 3-vector (x, y, z)");
  Eigen::Matrix<Scalar, 3, 1> r;
  for (int i = 0; i < 3; ++i) {
    r(i) = v(i);
    if (!joint_metrics_finite(r(i)))
      detail::raise<invalid_argument>(caller, name, "(", i, ") = ", r(i),
                                      " is NaN or infinite; pass a finite 3-vector");
  }
  return r;
}

/// A checked direction scaled so that its largest |component| is 1: the squared norm is then in
/// [1, 3], so tiny or huge (but non-zero) inputs neither underflow nor overflow below.
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> joint_metrics_direction(
    const Eigen::MatrixBase<Derived>& v, const char* caller, const char* name) {
  using Scalar = typename Derived::Scalar;
  const Eigen::Matrix<Scalar, 3, 1> r = joint_metrics_vec3(v, caller, name);
  const Scalar m = r.cwiseAbs().maxCoeff();
  if (!(m > Scalar(0)))
    detail::raise<invalid_argument>(caller, name,
                                    " is the zero vector; pass a non-zero axis direction "
                                    "(any length, it is normalized here)");
  return r / m;
}

/// joint_metrics_direction() normalized to unit length.
template <class Derived>
Eigen::Matrix<typename Derived::Scalar, 3, 1> joint_metrics_unit(
    const Eigen::MatrixBase<Derived>& v, const char* caller, const char* name) {
  using std::sqrt;
  const auto r = joint_metrics_direction(v, caller, name);
  return r / sqrt(r.squaredNorm());
}

/// Checks a scalar argument for finiteness.
template <class Scalar>
void joint_metrics_check_finite(const Scalar& x, const char* caller, const char* name) {
  if (!joint_metrics_finite(x))
    detail::raise<invalid_argument>(caller, name, " = ", x, " is NaN or infinite; pass a finite ",
                                    name);
}

/// |s_pred − s_true|·range, with the checks of state_error() and messages naming `caller`.
template <class Scalar>
Scalar joint_metrics_state_error(Scalar s_pred, Scalar s_true, Scalar range, const char* caller) {
  using std::abs;
  joint_metrics_check_finite(s_pred, caller, "s_pred");
  joint_metrics_check_finite(s_true, caller, "s_true");
  if (!(range > Scalar(0)) || !joint_metrics_finite(range))
    detail::raise<invalid_argument>(caller, "range = ", range,
                                    " is not positive and finite; pass the joint range L > 0 "
                                    "(radians or metres), or 1 for the normalized error");
  return abs(s_pred - s_true) * range;
}

}  // namespace gmap::detail

namespace gmap::metrics {

/// Whether an axis is a directed vector or an undirected line (STYLE R12: losses and metrics
/// say whether they are invariant to flipping the axis sign).
enum class AxisSymmetry {
  directed,  ///< θ = ∠(o, ô) ∈ [0°, 180°]: o and −o differ (opening direction matters)
  sign_invariant  ///< min(θ, 180° − θ) ∈ [0°, 90°]: the axis is the line through ±o
};

/// Axis orientation error in degrees (Table 1 "Ori" and "Prismatic Ori", Table 2 "Ori").
///
/// θ = atan2(|o × ô|, o·ô) — the angle of eq. 12's arccos(o·ô) for unit vectors, but computed
/// with atan2 because acos loses half the digits near 0° and 180° (its derivative is
/// unbounded there), where the interesting errors are. With AxisSymmetry::sign_invariant the
/// error is atan2(|o × ô|, |o·ô|) = min(θ, 180° − θ). Both inputs are first scaled by their
/// largest |component|, so any non-zero length works, however small.
/// @param[in] o_pred    3 predicted axis direction o, any non-zero length
/// @param[in] o_true    3 true axis direction ô, any non-zero length (same Scalar)
/// @param[in] symmetry  directed (default, as eq. 12) or sign_invariant
/// @return the angle in degrees: [0, 180] directed, [0, 90] sign-invariant
/// @throws gmap::invalid_argument if an input is not a 3-vector, has a NaN or infinite
///   component, or is the zero vector
template <class DerivedA, class DerivedB>
typename DerivedA::Scalar axis_angle_error_deg(const Eigen::MatrixBase<DerivedA>& o_pred,
                                               const Eigen::MatrixBase<DerivedB>& o_true,
                                               AxisSymmetry symmetry = AxisSymmetry::directed) {
  using Scalar = typename DerivedA::Scalar;
  static_assert(std::is_same_v<Scalar, typename DerivedB::Scalar>,
                "gmap::metrics::axis_angle_error_deg: o_pred and o_true must have the same "
                "Scalar; cast one with .cast<Scalar>()");
  using std::abs;
  using std::atan2;
  const auto a = detail::joint_metrics_direction(o_pred, "axis_angle_error_deg", "o_pred");
  const auto b = detail::joint_metrics_direction(o_true, "axis_angle_error_deg", "o_true");
  const Scalar sin_part = a.cross(b).norm();
  Scalar cos_part = a.dot(b);
  if (symmetry == AxisSymmetry::sign_invariant) cos_part = abs(cos_part);
  return atan2(sin_part, cos_part) * (Scalar(180) / constants<Scalar>::pi());
}

/// Revolute axis position error (Table 1 "Revolute Pos", Table 2 "Pos"): the distance from the
/// predicted axis point u to the true axis line {û + t·ô}, in the units of the inputs (the
/// normalized cloud's for GMAP).
///
/// d = |(u − û) × ô| / |ô| — eq. 11's "projection distance" (the component of u − û normal to
/// ô); the cross product avoids the cancellation of subtracting the projection.
/// @param[in] u_pred  3 predicted point u on the axis
/// @param[in] u_true  3 true point û on the axis
/// @param[in] o_true  3 true direction ô, any non-zero length (its sign does not matter)
/// @return d ≥ 0
/// @throws gmap::invalid_argument if an input is not a 3-vector or not finite, or o_true is
///   the zero vector
template <class DerivedU, class DerivedV, class DerivedO>
typename DerivedU::Scalar axis_position_error(const Eigen::MatrixBase<DerivedU>& u_pred,
                                              const Eigen::MatrixBase<DerivedV>& u_true,
                                              const Eigen::MatrixBase<DerivedO>& o_true) {
  using Scalar = typename DerivedU::Scalar;
  static_assert(std::is_same_v<Scalar, typename DerivedV::Scalar> &&
                    std::is_same_v<Scalar, typename DerivedO::Scalar>,
                "gmap::metrics::axis_position_error: u_pred, u_true and o_true must have the "
                "same Scalar; cast with .cast<Scalar>()");
  const auto p = detail::joint_metrics_vec3(u_pred, "axis_position_error", "u_pred");
  const auto q = detail::joint_metrics_vec3(u_true, "axis_position_error", "u_true");
  const auto b = detail::joint_metrics_unit(o_true, "axis_position_error", "o_true");
  return (p - q).cross(b).norm();
}

/// Distance between the predicted axis line {u + t·o} and the true one {û + t·ô} (the closest
/// approach of two skew lines; a stricter position metric than axis_position_error, since it
/// does not depend on which point of the predicted line was reported).
///
/// With n = o/|o| × ô/|ô|: d = |(u − û)·n| / |n| (Bronshtein, "distance of skew lines"). When
/// the lines are parallel to working precision, |n| = sin θ ≤ √ε (tol<Scalar>::eps_12()), the
/// formula loses all digits and d is the parallel-lines distance |(u − û) × ô/|ô||, the distance
/// from u to the true line. (Near-parallel lines are where the distance is discontinuous anyway:
/// two lines at an angle of 10⁻⁹ rad meet, or nearly, far away.)
/// @param[in] u_pred  3 point u on the predicted axis
/// @param[in] o_pred  3 predicted direction o, any non-zero length and sign
/// @param[in] u_true  3 point û on the true axis
/// @param[in] o_true  3 true direction ô, any non-zero length and sign
/// @return d ≥ 0, in the units of the inputs
/// @throws gmap::invalid_argument if an input is not a 3-vector or not finite, or a direction
///   is the zero vector
template <class DerivedU, class DerivedO, class DerivedV, class DerivedP>
typename DerivedU::Scalar axis_line_distance(const Eigen::MatrixBase<DerivedU>& u_pred,
                                             const Eigen::MatrixBase<DerivedO>& o_pred,
                                             const Eigen::MatrixBase<DerivedV>& u_true,
                                             const Eigen::MatrixBase<DerivedP>& o_true) {
  using Scalar = typename DerivedU::Scalar;
  static_assert(std::is_same_v<Scalar, typename DerivedO::Scalar> &&
                    std::is_same_v<Scalar, typename DerivedV::Scalar> &&
                    std::is_same_v<Scalar, typename DerivedP::Scalar>,
                "gmap::metrics::axis_line_distance: all arguments must have the same Scalar; "
                "cast with .cast<Scalar>()");
  using std::abs;
  const auto p = detail::joint_metrics_vec3(u_pred, "axis_line_distance", "u_pred");
  const auto a = detail::joint_metrics_unit(o_pred, "axis_line_distance", "o_pred");
  const auto q = detail::joint_metrics_vec3(u_true, "axis_line_distance", "u_true");
  const auto b = detail::joint_metrics_unit(o_true, "axis_line_distance", "o_true");
  const Eigen::Matrix<Scalar, 3, 1> w = p - q;
  const Eigen::Matrix<Scalar, 3, 1> n = a.cross(b);
  const Scalar sin_theta = n.norm();
  // n's direction carries an absolute error of order ε, i.e. a relative one of ε / sin θ; below
  // √ε that exceeds √ε, so treat the lines as parallel.
  if (!(sin_theta > Scalar(tol<Scalar>::eps_12()))) return w.cross(b).norm();
  return abs(w.dot(n)) / sin_theta;
}

/// Joint state error (Table 1 and 2 "State"): |s − ŝ|·range.
///
/// The paper normalizes states to [0, 1] (after eq. 12); with the default range 1 this is the
/// normalized error (the prismatic "State" column). Pass the joint range L to get the error in
/// joint units (radians or metres), or use revolute_state_error_deg() for the revolute column.
/// States outside [0, 1] (an unclamped regression output) are accepted.
/// @param[in] s_pred  predicted state s
/// @param[in] s_true  true state ŝ
/// @param[in] range   L > 0, the joint travel from s = 0 to s = 1 (1: normalized error)
/// @return the error ≥ 0
/// @throws gmap::invalid_argument if a state is NaN or infinite, or range is not positive and
///   finite
template <class Scalar>
Scalar state_error(Scalar s_pred, Scalar s_true, Scalar range = Scalar(1)) {
  return detail::joint_metrics_state_error(s_pred, s_true, range, "state_error");
}

/// Revolute joint state error in degrees (Table 1 "Revolute State", Table 2 "State"):
/// |s − ŝ|·L·180/π.
/// @param[in] s_pred     predicted state s
/// @param[in] s_true     true state ŝ
/// @param[in] range_rad  L > 0, the revolute range in radians
/// @return the error in degrees, ≥ 0
/// @throws gmap::invalid_argument as state_error (the message names revolute_state_error_deg)
template <class Scalar>
Scalar revolute_state_error_deg(Scalar s_pred, Scalar s_true, Scalar range_rad) {
  return detail::joint_metrics_state_error(s_pred, s_true, range_rad, "revolute_state_error_deg") *
         (Scalar(180) / constants<Scalar>::pi());
}

/// Joint-type accuracy (Para-Net's ρ head, eq. 10 and the L_type of eq. 13): the fraction of
/// samples whose predicted type equals the true type.
/// @tparam Scalar  result type (float or double)
/// @param[in] rho_pred  #S predicted types: 0 revolute, 1 prismatic (integer or bool vector)
/// @param[in] rho_true  #S true types, same encoding
/// @return accuracy in [0, 1]; NaN when #S = 0
/// @throws gmap::invalid_argument if an input is not a vector, the lengths differ, or a type
///   is neither 0 nor 1
template <class Scalar, class DerivedP, class DerivedT>
Scalar joint_type_accuracy(const Eigen::MatrixBase<DerivedP>& rho_pred,
                           const Eigen::MatrixBase<DerivedT>& rho_true) {
  static_assert(std::is_integral_v<typename DerivedP::Scalar> &&
                    std::is_integral_v<typename DerivedT::Scalar>,
                "gmap::metrics::joint_type_accuracy: joint types must be an integer (or bool) "
                "Eigen vector (0 revolute, 1 prismatic)");
  const char* caller = "joint_type_accuracy";
  if (rho_pred.size() > 0 && rho_pred.rows() != 1 && rho_pred.cols() != 1)
    detail::raise<invalid_argument>(caller, "rho_pred is ", rho_pred.rows(), "x", rho_pred.cols(),
                                    "; pass an #S vector of joint types");
  if (rho_true.size() > 0 && rho_true.rows() != 1 && rho_true.cols() != 1)
    detail::raise<invalid_argument>(caller, "rho_true is ", rho_true.rows(), "x", rho_true.cols(),
                                    "; pass an #S vector of joint types");
  if (rho_pred.size() != rho_true.size())
    detail::raise<invalid_argument>(caller, "rho_pred has ", rho_pred.size(),
                                    " entries but rho_true has ", rho_true.size(),
                                    "; pass one predicted and one true type per sample");
  std::int64_t correct = 0;
  for (Eigen::Index i = 0; i < rho_pred.size(); ++i) {
    const long long p = static_cast<long long>(rho_pred(i));
    const long long t = static_cast<long long>(rho_true(i));
    if (p != 0 && p != 1)
      detail::raise<invalid_argument>(caller, "rho_pred(", i, ") = ", p,
                                      " is not a joint type; pass 0 (revolute) or 1 (prismatic)");
    if (t != 0 && t != 1)
      detail::raise<invalid_argument>(caller, "rho_true(", i, ") = ", t,
                                      " is not a joint type; pass 0 (revolute) or 1 (prismatic)");
    if (p == t) ++correct;
  }
  if (rho_pred.size() == 0) return detail::joint_metrics_nan<Scalar>();
  return Scalar(static_cast<double>(correct) / static_cast<double>(rho_pred.size()));
}

/// A running mean m_n = m_{n−1} + (x_n − m_{n−1}) / n (no growing sum, so float keeps its
/// precision over long test sets).
/// Invariant: count() ≥ 0; mean() is NaN exactly when count() = 0.
/// @tparam Scalar  float or double
template <class Scalar>
class RunningMean {
 public:
  /// Adds one value.
  /// @throws gmap::invalid_argument if x is NaN or infinite (the mean is unchanged)
  void add(Scalar x) {
    detail::joint_metrics_check_finite(x, "RunningMean::add", "x");
    ++n_;
    mean_ += (x - mean_) / Scalar(n_);
  }
  /// Adds the values summarized by `other` (the mean of the concatenation).
  void merge(const RunningMean& other) {
    if (other.n_ == 0) return;
    const std::int64_t n = n_ + other.n_;
    mean_ += (other.mean_ - mean_) * Scalar(static_cast<double>(other.n_) / static_cast<double>(n));
    n_ = n;
  }
  /// The mean of the values added so far; NaN when none was.
  Scalar mean() const { return n_ == 0 ? detail::joint_metrics_nan<Scalar>() : mean_; }
  /// How many values were added.
  std::int64_t count() const { return n_; }
  /// Forgets every value.
  void reset() { *this = RunningMean(); }

 private:
  Scalar mean_ = Scalar(0);
  std::int64_t n_ = 0;
};

/// The errors of one predicted joint against its truth; a field left empty was not measured
/// (e.g. `position` for a prismatic joint, which the paper does not score).
template <class Scalar>
struct JointErrorSample {
  std::optional<Scalar> orientation_deg;  ///< axis_angle_error_deg(), in [0, 180]
  std::optional<Scalar> position;         ///< axis_position_error(), ≥ 0 (revolute only)
  std::optional<Scalar> line_distance;    ///< axis_line_distance(), ≥ 0
  std::optional<Scalar> state;            ///< state_error() or revolute_state_error_deg(), ≥ 0
  std::optional<bool> type_correct;       ///< ρ == ρ̂
};

/// Running means of the joint errors over a test set: one row of Table 1 (per joint type) or
/// one cell group of Table 2.
///
/// Each member is a RunningMean with its own count, because not every error applies to every
/// sample; `type_accuracy` is the mean of 1 (correct) / 0 (wrong). Typical use, with one
/// JointErrorStats per true joint type:
/// \code
///   gmap::metrics::JointErrorSample<double> e;
///   e.orientation_deg = axis_angle_error_deg(o, o_hat);
///   if (revolute) e.position = axis_position_error(u, u_hat, o_hat);
///   e.state = revolute ? revolute_state_error_deg(s, s_hat, L) : state_error(s, s_hat);
///   e.type_correct = (rho == rho_hat);
///   stats[rho_hat].add(e);   // stats[0].orientation_deg.mean() is Table 1's revolute "Ori"
/// \endcode
/// Invariant: count() is the number of samples added (merged ones included); each member's
/// count() is at most count().
/// @tparam Scalar  float or double
template <class Scalar>
class JointErrorStats {
 public:
  RunningMean<Scalar> orientation_deg;  ///< mean orientation error, degrees
  RunningMean<Scalar> position;         ///< mean revolute position error, input units
  RunningMean<Scalar> line_distance;    ///< mean axis-line distance, input units
  RunningMean<Scalar> state;            ///< mean state error, in the units given
  RunningMean<Scalar> type_accuracy;    ///< fraction of samples with the correct joint type

  /// Adds the measured fields of one sample.
  /// @param[in] e  the errors of one sample; empty fields are skipped
  /// @throws gmap::invalid_argument if a field is NaN or infinite, negative, or the orientation
  ///   is above 180°; nothing is added when it throws
  void add(const JointErrorSample<Scalar>& e) {
    const char* caller = "JointErrorStats::add";
    check(e.orientation_deg, caller, "orientation_deg");
    if (e.orientation_deg && *e.orientation_deg > Scalar(180))
      detail::raise<invalid_argument>(caller, "orientation_deg = ", *e.orientation_deg,
                                      " is above 180; pass axis_angle_error_deg()'s value");
    check(e.position, caller, "position");
    check(e.line_distance, caller, "line_distance");
    check(e.state, caller, "state");
    if (e.orientation_deg) orientation_deg.add(*e.orientation_deg);
    if (e.position) position.add(*e.position);
    if (e.line_distance) line_distance.add(*e.line_distance);
    if (e.state) state.add(*e.state);
    if (e.type_correct) type_accuracy.add(*e.type_correct ? Scalar(1) : Scalar(0));
    ++samples_;
  }

  /// Adds every sample summarized by `other`.
  void merge(const JointErrorStats& other) {
    orientation_deg.merge(other.orientation_deg);
    position.merge(other.position);
    line_distance.merge(other.line_distance);
    state.merge(other.state);
    type_accuracy.merge(other.type_accuracy);
    samples_ += other.samples_;
  }

  /// Forgets every sample.
  void reset() { *this = JointErrorStats(); }

  /// Number of samples added.
  std::int64_t count() const { return samples_; }

 private:
  static void check(const std::optional<Scalar>& v, const char* caller, const char* name) {
    if (!v) return;
    detail::joint_metrics_check_finite(*v, caller, name);
    if (*v < Scalar(0))
      detail::raise<invalid_argument>(caller, name, " = ", *v,
                                      " is negative; errors are distances or angles >= 0");
  }
  std::int64_t samples_ = 0;
};

using RunningMeanf = RunningMean<float>;
using RunningMeand = RunningMean<double>;
using JointErrorStatsf = JointErrorStats<float>;
using JointErrorStatsd = JointErrorStats<double>;

}  // namespace gmap::metrics
