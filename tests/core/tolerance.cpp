#include "gmap/core/tolerance.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

template <class T>
class Tolerance : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Tolerance, Scalars);

TYPED_TEST(Tolerance, FractionalPowersOfEpsilon) {
  using S = TypeParam;
  const S e = std::numeric_limits<S>::epsilon();
  EXPECT_EQ(gmap::tol<S>::eps(), e);
  // Independent oracle: exp(log(eps) * p) in long double.
  auto power = [&](long double p) { return S(std::exp(std::log((long double)e) * p)); };
  EXPECT_NEAR(gmap::tol<S>::eps_12(), power(0.5L), 4 * e * power(0.5L));
  EXPECT_NEAR(gmap::tol<S>::eps_34(), power(0.75L), 4 * e * power(0.75L));
  EXPECT_NEAR(gmap::tol<S>::eps_78(), power(0.875L), 4 * e * power(0.875L));
  EXPECT_NEAR(gmap::tol<S>::eps_13(), power(1.0L / 3), 4 * e * power(1.0L / 3));
  EXPECT_LT(gmap::tol<S>::eps_78(), gmap::tol<S>::eps_34());
  EXPECT_LT(gmap::tol<S>::eps_34(), gmap::tol<S>::eps_12());
}

TYPED_TEST(Tolerance, PiMatchesAcos) {
  using S = TypeParam;
  EXPECT_EQ(gmap::constants<S>::pi(), S(std::acos(-1.0L)));
  EXPECT_EQ(gmap::constants<S>::two_pi(), S(2 * std::acos(-1.0L)));
}

struct FakeAutodiff {
  using Real = double;
};
TEST(Tolerance, RealOfWrappedScalar) {
  static_assert(std::is_same_v<gmap::real_t<FakeAutodiff>, double>);
  static_assert(std::is_same_v<gmap::real_t<float>, float>);
  EXPECT_EQ(gmap::tol<FakeAutodiff>::eps(), std::numeric_limits<double>::epsilon());
}
