// Tests of gmap/kinematics/time_scaling.hpp: the profile respects its limits (checked by finite
// differences of position), reaches the end, is minimal-time (closed-form durations written
// plainly here), and time_at inverts position.
#include "gmap/kinematics/time_scaling.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <type_traits>

template class gmap::TrapezoidalProfile<float>;
template class gmap::TrapezoidalProfile<double>;

namespace {

template <class T>
class TimeScalingTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(TimeScalingTest, Scalars);

TYPED_TEST(TimeScalingTest, LimitsEndpointsAndDuration) {
  using S = TypeParam;
  struct Case {
    double D, v, a;
  };
  for (const Case c :
       {Case{1.0, 0.5, 1.0}, Case{0.1, 0.5, 1.0}, Case{2.0, 0.2, 0.5}, Case{0.25, 0.5, 1.0}}) {
    const gmap::TrapezoidalProfile<S> prof(S(c.D), S(c.v), S(c.a));
    // Oracle: trapezoid T = D/v + v/a when D ≥ v²/a, else triangle T = 2√(D/a).
    const double T_ref = c.D >= c.v * c.v / c.a ? c.D / c.v + c.v / c.a : 2 * std::sqrt(c.D / c.a);
    EXPECT_NEAR(double(prof.duration()), T_ref, 10 * double(gmap::tol<S>::eps_34()));
    EXPECT_EQ(prof.position(S(0)), S(0));
    EXPECT_NEAR(prof.position(prof.duration()), S(c.D), S(10) * gmap::tol<S>::eps());
    EXPECT_EQ(prof.position(S(-1)), S(0));
    EXPECT_NEAR(prof.position(prof.duration() + S(1)), S(c.D), S(10) * gmap::tol<S>::eps());
    // Finite differences of position stay within the limits (double evaluation grid).
    // Float positions carry ~1 ulp of noise: a coarser grid keeps its second differences sane.
    const int n = std::is_same_v<S, float> ? 200 : 2000;
    const double dt = double(prof.duration()) / n;
    double prev = 0, prev_v = 0, max_v = 0, max_a = 0;
    for (int i = 1; i <= n; ++i) {
      const double x = double(prof.position(S(i * dt)));
      const double v = (x - prev) / dt;
      EXPECT_GE(x, prev - 1e-6);  // monotone
      max_v = std::max(max_v, v);
      if (i > 1) max_a = std::max(max_a, std::abs(v - prev_v) / dt);
      prev = x;
      prev_v = v;
      EXPECT_LE(double(prof.velocity(S(i * dt))), c.v * (1 + 1e-6));
      EXPECT_LE(std::abs(double(prof.acceleration(S(i * dt)))), c.a * (1 + 1e-6));
    }
    // Float positions are rounded to ~1e-7, so the differenced speed carries ~1e-7/dt noise.
    // The difference of differences combines up to 4 roundings; plus the O(dt) smearing of the
    // acceleration jumps at the phase boundaries (relative 1e-2 allowance).
    const double slack = std::is_same_v<S, float> ? 4 * 1.2e-7 * c.D / dt : 1e-9;
    EXPECT_LE(max_v, c.v * (1 + 1e-3) + slack);
    EXPECT_LE(max_a, c.a * (1 + 1e-2) + slack / dt);
    EXPECT_NEAR(double(prof.peak_speed()), std::min(c.v, std::sqrt(c.D * c.a)), 1e-5);
    EXPECT_EQ(prof.velocity(S(0)), S(0));
    EXPECT_EQ(prof.velocity(prof.duration()), S(0));
  }
}

TYPED_TEST(TimeScalingTest, TimeAtInvertsPosition) {
  using S = TypeParam;
  const gmap::TrapezoidalProfile<S> prof(S(1.3), S(0.4), S(0.7));
  for (int i = 0; i <= 50; ++i) {
    const S t = prof.duration() * S(i) / S(50);
    // Near the rest points s ≈ ½at², so inverting loses half the digits: eps_12 there.
    EXPECT_NEAR(prof.time_at(prof.position(t)), t, S(10) * gmap::tol<S>::eps_12());
  }
  EXPECT_EQ(prof.time_at(S(-1)), S(0));
  EXPECT_NEAR(prof.time_at(S(5)), prof.duration(), S(10) * gmap::tol<S>::eps());
}

TYPED_TEST(TimeScalingTest, ZeroDistanceAndBadInput) {
  using S = TypeParam;
  const gmap::TrapezoidalProfile<S> zero(S(0), S(1), S(1));
  EXPECT_EQ(zero.duration(), S(0));
  EXPECT_EQ(zero.position(S(1)), S(0));
  EXPECT_EQ(zero.time_at(S(0)), S(0));
  const gmap::TrapezoidalProfile<S> dflt;
  EXPECT_EQ(dflt.duration(), S(0));
  const S nan = std::numeric_limits<S>::quiet_NaN();
  EXPECT_THROW(gmap::TrapezoidalProfile<S>(S(-1), S(1), S(1)), gmap::invalid_argument);
  EXPECT_THROW(gmap::TrapezoidalProfile<S>(nan, S(1), S(1)), gmap::invalid_argument);
  EXPECT_THROW(gmap::TrapezoidalProfile<S>(S(1), S(0), S(1)), gmap::invalid_argument);
  EXPECT_THROW(gmap::TrapezoidalProfile<S>(S(1), S(1), S(-2)), gmap::invalid_argument);
  EXPECT_THROW(gmap::TrapezoidalProfile<S>(S(1), nan, S(1)), gmap::invalid_argument);
  try {
    gmap::TrapezoidalProfile<S>(S(1), S(1), S(0));
  } catch (const gmap::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[gmap] TrapezoidalProfile: a_max"), std::string::npos);
  }
}

}  // namespace
