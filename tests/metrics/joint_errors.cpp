// Tests of gmap/metrics/joint_errors.hpp: axis angles against vectors rotated by a known angle
// with Eigen::AngleAxis (including the tiny angles where acos would fail), point–line and
// line–line distances against closest-point parametrizations solved in long double and against
// a brute-force pattern search, state errors, joint-type accuracy, the running means, and the
// error messages.
#include "gmap/metrics/joint_errors.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "error_check.hpp"

template class gmap::metrics::RunningMean<float>;  // compile every member (STYLE R10)
template class gmap::metrics::RunningMean<double>;
template class gmap::metrics::JointErrorStats<float>;
template class gmap::metrics::JointErrorStats<double>;

namespace {

template <class T>
class JointErrorsTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(JointErrorsTest, Scalars);

using Vec3d = Eigen::Vector3d;
using Vec3l = Eigen::Matrix<long double, 3, 1>;
constexpr long double kPi = 3.141592653589793238462643383279502884L;
constexpr long double kDeg = 180.0L / kPi;

Vec3d random_unit(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

Vec3d random_point(std::mt19937& rng, double half_width = 2.0) {
  std::uniform_real_distribution<double> u(-half_width, half_width);
  return Vec3d(u(rng), u(rng), u(rng));
}

// A log-uniform length in [1e-3, 1e3].
double random_length(std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  return std::pow(10.0, u(rng));
}

template <class S>
Eigen::Matrix<S, 3, 1> cast(const Vec3d& v) {
  return v.cast<S>();
}

template <class S>
Vec3l widen(const Eigen::Matrix<S, 3, 1>& v) {
  return v.template cast<long double>();
}

// Oracle: distance from p to the line {q + t·o}, from the closest point t* = (p − q)·o / o·o,
// in long double.
long double oracle_point_line(const Vec3l& p, const Vec3l& q, const Vec3l& o) {
  const Vec3l w = p - q;
  const long double t = w.dot(o) / o.dot(o);
  return (w - t * o).norm();
}

// Oracle: closest approach of {p + t·a} and {q + s·b} from the normal equations of
// min_{t,s} |p + t·a − q − s·b|² (Cramer's rule), in long double; lines must not be parallel.
long double oracle_line_line(const Vec3l& p, const Vec3l& a, const Vec3l& q, const Vec3l& b) {
  const Vec3l w = p - q;
  const long double A = a.dot(a), B = -a.dot(b), C = b.dot(b), r1 = -w.dot(a), r2 = w.dot(b);
  const long double det = A * C - B * B;
  const long double t = (r1 * C - B * r2) / det, s = (A * r2 - B * r1) / det;
  return (w + t * a - s * b).norm();
}

// Brute force: pattern search over (t, s) of the distance between the points p + t·a and
// q + s·b (the function is a convex quadratic, so the search converges to its minimum).
// The directions are normalized first so that the search is well scaled in (t, s).
long double brute_line_line(const Vec3l& p, const Vec3l& a_in, const Vec3l& q, const Vec3l& b_in) {
  const Vec3l a = a_in.normalized(), b = b_in.normalized();
  auto f = [&](long double t, long double s) { return (p + t * a - q - s * b).norm(); };
  long double t = 0, s = 0, step = 64, best = f(t, s);
  for (int it = 0; it < 20000 && step > 1e-18L; ++it) {
    long double bt = t, bs = s;
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j) {
        const long double v = f(t + i * step, s + j * step);
        if (v < best) best = v, bt = t + i * step, bs = s + j * step;
      }
    if (bt == t && bs == s) step /= 2;
    t = bt, s = bs;
  }
  return best;
}

using gmap::test::expect_error;

// Degrees tolerance for an angle computed from vectors rounded to S: 16 ulps of S in radians
// (two input roundings, the scaling, the cross product and atan2 each cost about one ulp) plus
// 4 ulps relative to the angle (the radian-to-degree product and its rounding).
template <class S>
long double angle_tol_deg(long double theta_deg) {
  return 16 * gmap::tol<S>::eps() * kDeg + 4 * gmap::tol<S>::eps() * theta_deg;
}

TYPED_TEST(JointErrorsTest, AngleMatchesKnownRotation) {
  using S = TypeParam;
  using gmap::metrics::axis_angle_error_deg;
  using gmap::metrics::AxisSymmetry;
  std::mt19937 rng(201);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<double> thetas;
  for (int i = 0; i < 200; ++i) thetas.push_back(u(rng) * static_cast<double>(kPi));
  // Tiny angles and angles near 180°: acos(a·b) would be off by ~√ε here (e.g. 3e-5 rad at
  // 1e-3 rad in float), atan2 stays within a few ulps.
  for (double t : {1e-1, 1e-2, 1e-3}) thetas.push_back(t), thetas.push_back(kPi - t);
  if (std::is_same_v<S, double>)
    for (double t : {1e-5, 1e-7}) thetas.push_back(t), thetas.push_back(kPi - t);
  for (double theta : thetas) {
    const Vec3d a = random_unit(rng);
    const Vec3d k = a.cross(random_unit(rng)).normalized();  // a rotation axis ⟂ a
    const Vec3d b = Eigen::AngleAxisd(theta, k) * a;         // ∠(a, b) = θ
    const auto pa = cast<S>(random_length(rng) * a), pb = cast<S>(random_length(rng) * b);
    const long double deg = theta * kDeg;
    EXPECT_NEAR(static_cast<long double>(axis_angle_error_deg(pa, pb)), deg, angle_tol_deg<S>(deg))
        << "theta = " << theta;
    EXPECT_NEAR(static_cast<long double>(axis_angle_error_deg(pb, pa)), deg, angle_tol_deg<S>(deg));
    // Sign-invariant: min(θ, 180° − θ), for either sign of either vector.
    const long double inv = std::min(deg, 180.0L - deg);
    for (const auto& q : {pb, Eigen::Matrix<S, 3, 1>(-pb)}) {
      EXPECT_NEAR(
          static_cast<long double>(axis_angle_error_deg(pa, q, AxisSymmetry::sign_invariant)), inv,
          angle_tol_deg<S>(inv))
          << "theta = " << theta;
    }
    // Directed: flipping one vector gives the supplement.
    EXPECT_NEAR(static_cast<long double>(axis_angle_error_deg(pa, Eigen::Matrix<S, 3, 1>(-pb))),
                180.0L - deg, angle_tol_deg<S>(180.0L - deg));
  }
}

TYPED_TEST(JointErrorsTest, AngleSpecialCasesAndScaleAndRotationInvariance) {
  using S = TypeParam;
  using gmap::metrics::axis_angle_error_deg;
  using gmap::metrics::AxisSymmetry;
  using V = Eigen::Matrix<S, 3, 1>;
  std::mt19937 rng(202);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const V a = cast<S>(random_unit(rng));
  EXPECT_EQ(axis_angle_error_deg(a, a), S(0));
  EXPECT_NEAR(axis_angle_error_deg(a, V(-a)), S(180), S(angle_tol_deg<S>(180)));
  EXPECT_NEAR(axis_angle_error_deg(a, V(-a), AxisSymmetry::sign_invariant), S(0),
              S(angle_tol_deg<S>(0)));
  EXPECT_NEAR(axis_angle_error_deg(V::UnitX(), V::UnitY()), S(90), S(angle_tol_deg<S>(90)));
  EXPECT_NEAR(axis_angle_error_deg(V::UnitX(), V(S(1), S(1), S(0))), S(45),
              S(angle_tol_deg<S>(45)));
  // A row vector and a column vector mix.
  const Eigen::Matrix<S, 1, 3> row(S(0), S(0), S(2));
  EXPECT_NEAR(axis_angle_error_deg(row, V::UnitX()), S(90), S(angle_tol_deg<S>(90)));
  for (int i = 0; i < 50; ++i) {
    const Vec3d x = random_unit(rng), y = random_unit(rng);
    const S ref = axis_angle_error_deg(cast<S>(x), cast<S>(y));
    // Lengths whose squared norm would underflow or overflow S (1e-30², 1e30² in float).
    for (double scale : {1e-30, 1e30}) {
      EXPECT_NEAR(axis_angle_error_deg(cast<S>(scale * x), cast<S>(y)), ref,
                  S(angle_tol_deg<S>(ref)));
      EXPECT_NEAR(axis_angle_error_deg(cast<S>(x), cast<S>(scale * y)), ref,
                  S(angle_tol_deg<S>(ref)));
    }
    // Rotating both vectors does not change their angle.
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd(2.0 * u01(rng), random_unit(rng)).toRotationMatrix();
    EXPECT_NEAR(axis_angle_error_deg(cast<S>(R * x), cast<S>(R * y)), ref,
                S(angle_tol_deg<S>(ref)));
  }
}

TYPED_TEST(JointErrorsTest, PositionErrorAgainstClosestPoint) {
  using S = TypeParam;
  using gmap::metrics::axis_position_error;
  using V = Eigen::Matrix<S, 3, 1>;
  std::mt19937 rng(203);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int i = 0; i < 300; ++i) {
    const V p = cast<S>(random_point(rng)), q = cast<S>(random_point(rng));
    const V o = cast<S>(random_length(rng) * random_unit(rng));
    const long double ref = oracle_point_line(widen(p), widen(q), widen(o));
    // Subtraction, normalization and the cross product round by a few ulps of the coordinates.
    const long double tol = 16 * gmap::tol<S>::eps() * (1 + widen(p).norm() + widen(q).norm());
    EXPECT_NEAR(static_cast<long double>(axis_position_error(p, q, o)), ref, tol);
    // Brute force: no sampled point of the line is closer than the result.
    for (int j = 0; j < 20; ++j) {
      const long double t = 4 * nd(rng) / widen(o).norm();
      EXPECT_LE(ref, (widen(p) - widen(q) - t * widen(o)).norm() + tol);
    }
    // Invariances: sign and length of o, sliding the true point along the axis.
    EXPECT_NEAR(axis_position_error(p, q, V(S(-3) * o)), axis_position_error(p, q, o), S(tol));
    const V q2 = cast<S>(q.template cast<double>() + 0.75 * o.template cast<double>().normalized());
    EXPECT_NEAR(axis_position_error(p, q2, o), axis_position_error(p, q, o), S(2 * tol));
  }
  // Constructed: p = q + λ·ô + h·n with n ⟂ ô lies at distance h from the line.
  for (int i = 0; i < 100; ++i) {
    const Vec3d o = random_unit(rng), n = o.cross(random_unit(rng)).normalized(),
                q = random_point(rng);
    const double lambda = 3 * nd(rng), h = std::abs(nd(rng));
    const V p = cast<S>(q + lambda * o + h * n);
    EXPECT_NEAR(axis_position_error(p, cast<S>(q), cast<S>(o)), S(h),
                S(16 * gmap::tol<S>::eps() * (1 + p.norm() + q.norm())));
    // A point on the line.
    EXPECT_NEAR(axis_position_error(cast<S>(q + lambda * o), cast<S>(q), cast<S>(o)), S(0),
                S(16 * gmap::tol<S>::eps() * (1 + p.norm() + q.norm())));
  }
}

TYPED_TEST(JointErrorsTest, LineDistanceAgainstNormalEquationsAndBruteForce) {
  using S = TypeParam;
  using gmap::metrics::axis_line_distance;
  using V = Eigen::Matrix<S, 3, 1>;
  std::mt19937 rng(204);
  std::normal_distribution<double> nd(0.0, 1.0);
  int checked = 0;
  while (checked < 200) {
    const V p = cast<S>(random_point(rng)), q = cast<S>(random_point(rng));
    const V a = cast<S>(random_length(rng) * random_unit(rng));
    const V b = cast<S>(random_length(rng) * random_unit(rng));
    const long double sin_theta = widen(a).normalized().cross(widen(b).normalized()).norm();
    if (sin_theta < 0.05L) continue;  // the oracle's 2×2 system is well conditioned only here
    ++checked;
    const long double ref = oracle_line_line(widen(p), widen(a), widen(q), widen(b));
    if (checked <= 40) {  // validate the oracle itself against brute-force minimization
      EXPECT_NEAR(brute_line_line(widen(p), widen(a), widen(q), widen(b)), ref, 1e-12L);
    }
    // d = |w·n|/sin θ: the rounding of w and n is amplified by 1/sin θ; 64 ulps of the
    // coordinates covers the subtraction, two normalizations, the cross and the dot product.
    const long double tol =
        64 * gmap::tol<S>::eps() * (1 + widen(p).norm() + widen(q).norm()) / sin_theta;
    const S d = axis_line_distance(p, a, q, b);
    EXPECT_NEAR(static_cast<long double>(d), ref, tol);
    // Symmetric in the two lines and blind to the directions' signs and lengths.
    EXPECT_NEAR(axis_line_distance(q, b, p, a), d, S(tol));
    EXPECT_NEAR(axis_line_distance(p, V(S(-2) * a), q, V(S(0.5) * b)), d, S(tol));
    // Never farther than the distance from p to the true line.
    EXPECT_LE(static_cast<long double>(d), oracle_point_line(widen(p), widen(q), widen(b)) + tol);
  }
  // Constructed: lines a distance h apart along their common normal; and intersecting lines.
  for (int i = 0; i < 100; ++i) {
    const Vec3d a = random_unit(rng), b = random_unit(rng), q = random_point(rng);
    const Vec3d n = a.cross(b).normalized();
    const double sin_theta = a.cross(b).norm();
    if (sin_theta < 0.05) continue;
    const double h = std::abs(nd(rng)), alpha = nd(rng), beta = nd(rng);
    const Vec3d p = q + h * n + alpha * a + beta * b;
    const long double tol = 64 * gmap::tol<S>::eps() * (1 + p.norm() + q.norm()) / sin_theta;
    EXPECT_NEAR(static_cast<long double>(
                    axis_line_distance(cast<S>(p), cast<S>(a), cast<S>(q), cast<S>(b))),
                h, tol);
    const Vec3d p0 = q + alpha * a + beta * b;  // the lines meet at q + beta·b
    EXPECT_NEAR(static_cast<long double>(
                    axis_line_distance(cast<S>(p0), cast<S>(a), cast<S>(q), cast<S>(b))),
                0.0L, tol);
  }
}

TYPED_TEST(JointErrorsTest, LineDistanceParallelCase) {
  using S = TypeParam;
  using gmap::metrics::axis_line_distance;
  using gmap::metrics::axis_position_error;
  using V = Eigen::Matrix<S, 3, 1>;
  std::mt19937 rng(205);
  for (int i = 0; i < 100; ++i) {
    const V p = cast<S>(random_point(rng)), q = cast<S>(random_point(rng));
    const Vec3d od = random_unit(rng);
    const V o = cast<S>(od);
    const long double ref = oracle_point_line(widen(p), widen(q), widen(o));
    const long double tol = 16 * gmap::tol<S>::eps() * (1 + widen(p).norm() + widen(q).norm());
    // Exactly parallel, either sign (−2·o is exact in binary floating point).
    EXPECT_NEAR(static_cast<long double>(axis_line_distance(p, V(S(-2) * o), q, o)), ref, tol);
    EXPECT_NEAR(static_cast<long double>(axis_line_distance(p, o, q, o)), ref, tol);
    // Parallel to working precision (sin θ = 0.01·√ε): the documented parallel branch, which
    // is the distance from p to the true line, i.e. axis_position_error.
    const Vec3d perp = od.cross(random_unit(rng)).normalized();
    const V o_near = cast<S>(od + 0.01 * gmap::tol<S>::eps_12() * perp);
    EXPECT_NEAR(static_cast<long double>(axis_line_distance(p, o_near, q, o)), ref, tol);
    EXPECT_EQ(axis_line_distance(p, o_near, q, o), axis_position_error(p, q, o));
  }
}

TYPED_TEST(JointErrorsTest, StateErrors) {
  using S = TypeParam;
  using gmap::metrics::revolute_state_error_deg;
  using gmap::metrics::state_error;
  EXPECT_NEAR(state_error(S(0.3), S(0.7)), S(0.4), 2 * gmap::tol<S>::eps());
  EXPECT_NEAR(state_error(S(0.7), S(0.3)), S(0.4), 2 * gmap::tol<S>::eps());
  EXPECT_EQ(state_error(S(0.25), S(0.25)), S(0));
  EXPECT_NEAR(state_error(S(0.2), S(0.6), S(0.5)), S(0.2), 2 * gmap::tol<S>::eps());
  // Δs = 0.1 of a 90° range is 9°.
  EXPECT_NEAR(revolute_state_error_deg(S(0.2), S(0.3), gmap::constants<S>::half_pi()), S(9),
              S(16) * gmap::tol<S>::eps() * S(9));  // Δs carries ulps of 0.3 relative to 0.1
  std::mt19937 rng(206);
  std::uniform_real_distribution<double> u(-0.2, 1.2), L(0.1, 3.0);
  for (int i = 0; i < 200; ++i) {
    const S a = S(u(rng)), b = S(u(rng)), r = S(L(rng));
    const long double ref = std::abs(static_cast<long double>(a) - static_cast<long double>(b));
    // One subtraction (half an ulp of the operands) then one product.
    const long double tol = gmap::tol<S>::eps() * (1.2L + 2 * ref);
    EXPECT_NEAR(static_cast<long double>(state_error(a, b)), ref, tol);
    EXPECT_NEAR(static_cast<long double>(state_error(a, b, r)), ref * r, tol * r);
    EXPECT_NEAR(static_cast<long double>(revolute_state_error_deg(a, b, r)), ref * r * kDeg,
                2 * tol * r * kDeg);
  }
}

TYPED_TEST(JointErrorsTest, JointTypeAccuracy) {
  using S = TypeParam;
  using gmap::metrics::joint_type_accuracy;
  std::mt19937 rng(207);
  std::bernoulli_distribution coin(0.5), wrong(0.2);
  for (int n = 1; n <= 60; n += 7) {
    Eigen::VectorXi t(n), p(n);
    int correct = 0;
    for (int i = 0; i < n; ++i) {
      t(i) = coin(rng) ? 1 : 0;
      p(i) = wrong(rng) ? 1 - t(i) : t(i);
      if (p(i) == t(i)) ++correct;
    }
    EXPECT_NEAR(static_cast<long double>(joint_type_accuracy<S>(p, t)),
                static_cast<long double>(correct) / n, 2 * gmap::tol<S>::eps());
  }
  EXPECT_TRUE(std::isnan((joint_type_accuracy<S>(Eigen::VectorXi(), Eigen::VectorXi()))));
  Eigen::Matrix<bool, 1, 3> bp(true, false, true), bt(true, true, true);
  EXPECT_NEAR((joint_type_accuracy<S>(bp, bt)), S(2) / S(3), gmap::tol<S>::eps());
}

TYPED_TEST(JointErrorsTest, RunningMeanAgainstLongDouble) {
  using S = TypeParam;
  std::mt19937 rng(208);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  const int n = 1000;
  gmap::metrics::RunningMean<S> all, left, right;
  EXPECT_TRUE(std::isnan(all.mean()));
  EXPECT_EQ(all.count(), 0);
  long double sum = 0;
  for (int i = 0; i < n; ++i) {
    const S x = S(u(rng));
    all.add(x);
    (i < 300 ? left : right).add(x);
    sum += x;
  }
  // Each update rounds by about an ulp of the mean (≤ 10) and the errors add like a random
  // walk: 4·√n ulps of 10.
  const long double tol = 4 * std::sqrt(static_cast<long double>(n)) * gmap::tol<S>::eps() * 10;
  EXPECT_EQ(all.count(), n);
  EXPECT_NEAR(static_cast<long double>(all.mean()), sum / n, tol);
  left.merge(right);
  EXPECT_EQ(left.count(), n);
  EXPECT_NEAR(static_cast<long double>(left.mean()), sum / n, tol);
  gmap::metrics::RunningMean<S> empty;
  left.merge(empty);
  EXPECT_EQ(left.count(), n);
  empty.merge(all);
  EXPECT_EQ(empty.mean(), all.mean());
  all.reset();
  EXPECT_EQ(all.count(), 0);
  EXPECT_TRUE(std::isnan(all.mean()));
  expect_error([&] { all.add(std::numeric_limits<S>::quiet_NaN()); }, "RunningMean::add",
               "NaN or infinite");
  EXPECT_EQ(all.count(), 0);
}

TYPED_TEST(JointErrorsTest, JointErrorStatsOverATestSet) {
  using S = TypeParam;
  namespace m = gmap::metrics;
  std::mt19937 rng(209);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  m::JointErrorStats<S> stats, even, odd;
  long double ori = 0, pos = 0, line = 0, st = 0;
  int n_pos = 0, n_type = 0, n_correct = 0;
  const int n = 200;
  for (int i = 0; i < n; ++i) {
    // A true joint and a prediction whose axis is the truth rotated by a known angle.
    const Vec3d o_true = random_unit(rng), u_true = random_point(rng);
    const double angle = 0.05 * std::abs(nd(rng));
    const Vec3d o_pred =
        Eigen::AngleAxisd(angle, o_true.cross(random_unit(rng)).normalized()) * o_true;
    const Vec3d u_pred = u_true + 0.02 * Vec3d(nd(rng), nd(rng), nd(rng));
    const double s_true = u(rng), s_pred = s_true + 0.03 * nd(rng);
    const bool revolute = i % 3 != 0;
    m::JointErrorSample<S> e;
    e.orientation_deg = m::axis_angle_error_deg(cast<S>(o_pred), cast<S>(o_true));
    if (revolute) {
      e.position = m::axis_position_error(cast<S>(u_pred), cast<S>(u_true), cast<S>(o_true));
      pos += *e.position, ++n_pos;
    }
    e.line_distance =
        m::axis_line_distance(cast<S>(u_pred), cast<S>(o_pred), cast<S>(u_true), cast<S>(o_true));
    e.state = m::state_error(S(s_pred), S(s_true));
    if (i % 5 != 0) {
      e.type_correct = i % 4 != 0;
      ++n_type;
      if (*e.type_correct) ++n_correct;
    }
    // The per-sample errors themselves, against the oracles.
    EXPECT_NEAR(static_cast<long double>(*e.orientation_deg), angle * kDeg,
                angle_tol_deg<S>(angle * kDeg));
    ori += *e.orientation_deg, line += *e.line_distance, st += *e.state;
    stats.add(e);
    (i % 2 == 0 ? even : odd).add(e);
  }
  even.merge(odd);
  for (const auto* s : {&stats, &even}) {
    EXPECT_EQ(s->count(), n);
    EXPECT_EQ(s->orientation_deg.count(), n);
    EXPECT_EQ(s->position.count(), n_pos);
    EXPECT_EQ(s->line_distance.count(), n);
    EXPECT_EQ(s->state.count(), n);
    EXPECT_EQ(s->type_accuracy.count(), n_type);
    // Means of values ≤ 20° (or ≤ 1): 4·√n ulps of the largest value, as in RunningMean.
    const long double r = 4 * std::sqrt(static_cast<long double>(n)) * gmap::tol<S>::eps();
    EXPECT_NEAR(static_cast<long double>(s->orientation_deg.mean()), ori / n, 20 * r);
    EXPECT_NEAR(static_cast<long double>(s->position.mean()), pos / n_pos, r);
    EXPECT_NEAR(static_cast<long double>(s->line_distance.mean()), line / n, r);
    EXPECT_NEAR(static_cast<long double>(s->state.mean()), st / n, r);
    EXPECT_NEAR(static_cast<long double>(s->type_accuracy.mean()),
                static_cast<long double>(n_correct) / n_type, r);
  }
  stats.reset();
  EXPECT_EQ(stats.count(), 0);
  EXPECT_TRUE(std::isnan(stats.orientation_deg.mean()));

  // Bad samples throw and add nothing.
  m::JointErrorSample<S> bad;
  bad.orientation_deg = S(1);
  bad.state = std::numeric_limits<S>::quiet_NaN();
  expect_error([&] { stats.add(bad); }, "JointErrorStats::add", "state = nan");
  EXPECT_EQ(stats.count(), 0);
  EXPECT_EQ(stats.orientation_deg.count(), 0);
  bad.state = S(-0.1);
  expect_error([&] { stats.add(bad); }, "JointErrorStats::add", "negative");
  bad.state.reset();
  bad.orientation_deg = S(181);
  expect_error([&] { stats.add(bad); }, "JointErrorStats::add", "above 180");
  bad.orientation_deg.reset();
  bad.position = std::numeric_limits<S>::infinity();
  expect_error([&] { stats.add(bad); }, "JointErrorStats::add", "position = inf");
  EXPECT_EQ(stats.count(), 0);
}

TYPED_TEST(JointErrorsTest, ErrorMessages) {
  using S = TypeParam;
  using V = Eigen::Matrix<S, 3, 1>;
  namespace m = gmap::metrics;
  const V x = V::UnitX(), zero = V::Zero();
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  expect_error([&] { m::axis_angle_error_deg(zero, x); }, "axis_angle_error_deg",
               "o_pred is the zero vector");
  expect_error([&] { m::axis_angle_error_deg(x, zero); }, "axis_angle_error_deg",
               "o_true is the zero vector");
  expect_error([&] { m::axis_angle_error_deg(V(S(1), nan, S(0)), x); }, "axis_angle_error_deg",
               "o_pred(1) = nan is NaN or infinite");
  expect_error([&] { m::axis_angle_error_deg(x, V(S(0), S(0), inf)); }, "axis_angle_error_deg",
               "o_true(2)");
  const Eigen::Matrix<S, Eigen::Dynamic, 1> two = Eigen::Matrix<S, Eigen::Dynamic, 1>::Ones(2);
  expect_error([&] { m::axis_angle_error_deg(two, x); }, "axis_angle_error_deg", "pass a 3-vector");
  expect_error([&] { m::axis_position_error(x, x, zero); }, "axis_position_error",
               "o_true is the zero vector");
  expect_error([&] { m::axis_position_error(V(nan, S(0), S(0)), x, x); }, "axis_position_error",
               "u_pred(0)");
  expect_error([&] { m::axis_position_error(x, V(S(0), inf, S(0)), x); }, "axis_position_error",
               "u_true(1)");
  expect_error([&] { m::axis_line_distance(x, zero, x, x); }, "axis_line_distance",
               "o_pred is the zero vector");
  expect_error([&] { m::axis_line_distance(x, x, x, zero); }, "axis_line_distance",
               "o_true is the zero vector");
  expect_error([&] { m::axis_line_distance(x, x, two, x); }, "axis_line_distance", "u_true is 2x1");
  expect_error([&] { m::state_error(nan, S(0)); }, "state_error", "s_pred");
  expect_error([&] { m::state_error(S(0), inf); }, "state_error", "s_true");
  expect_error([&] { m::state_error(S(0), S(1), S(0)); }, "state_error", "range L > 0");
  expect_error([&] { m::state_error(S(0), S(1), nan); }, "state_error", "range");
  expect_error([&] { m::revolute_state_error_deg(S(0), S(1), S(-1)); }, "revolute_state_error_deg",
               "range");
  Eigen::VectorXi t3(3), t2(2), bad(3);
  t3 << 0, 1, 1;
  t2 << 0, 1;
  bad << 0, 2, 1;
  expect_error([&] { m::joint_type_accuracy<S>(t3, t2); }, "joint_type_accuracy", "one predicted");
  expect_error([&] { m::joint_type_accuracy<S>(bad, t3); }, "joint_type_accuracy",
               "rho_pred(1) = 2");
  expect_error([&] { m::joint_type_accuracy<S>(t3, bad); }, "joint_type_accuracy",
               "rho_true(1) = 2");
  const Eigen::MatrixXi mat = Eigen::MatrixXi::Zero(2, 2);
  expect_error([&] { m::joint_type_accuracy<S>(mat, mat); }, "joint_type_accuracy",
               "rho_pred is 2x2; pass an #S vector");
  // A matrix rho_true is refused even when rho_pred is a valid vector of the same size.
  const Eigen::VectorXi t4 = Eigen::VectorXi::Zero(4);
  expect_error([&] { m::joint_type_accuracy<S>(t4, mat); }, "joint_type_accuracy",
               "rho_true is 2x2; pass an #S vector of joint types");
  EXPECT_THROW(m::axis_angle_error_deg(zero, x), std::invalid_argument);
}

}  // namespace
