#include "gmap/collision/gripper.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "gmap/core/tolerance.hpp"

template class gmap::Gripper<float>;
template class gmap::Gripper<double>;

template <class S>
class GripperTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(GripperTest, Scalars);

TYPED_TEST(GripperTest, DefaultsAreFrankaLike) {
  using S = TypeParam;
  gmap::Gripper<S> g;
  EXPECT_NEAR(g.geometry().max_opening, 0.08, 1e-6);
  EXPECT_NEAR(g.geometry().opening, 0.08, 1e-6);
  EXPECT_NEAR(g.size(1).z(), 0.05, 1e-6);
  EXPECT_NEAR(g.size(0).y(), 0.204, 1e-6);
  EXPECT_EQ(g.shape(0)->side, g.size(0));
}

TYPED_TEST(GripperTest, FingerPadsAreOpeningApartAndPalmIsBehind) {
  using S = TypeParam;
  const S eps = S(4) * gmap::tol<S>::eps();
  gmap::Gripper<S> g;
  for (S opening : {S(0), S(0.03), S(0.08)}) {
    g.set_opening(opening);
    // Inner faces of the fingers (the pads) at ±opening/2 along y.
    const S pad_plus = g.part_pose(1).translation().y() - g.size(1).y() / 2;
    const S pad_minus = g.part_pose(2).translation().y() + g.size(2).y() / 2;
    EXPECT_NEAR(pad_plus, opening / 2, eps);
    EXPECT_NEAR(pad_minus, -opening / 2, eps);
    // Fingers centred on the origin along z (TCP at half the finger length), palm behind (−z),
    // touching the fingers' back ends.
    EXPECT_NEAR(g.part_pose(1).translation().z(), 0, eps);
    const S palm_front = g.part_pose(0).translation().z() + g.size(0).z() / 2;
    EXPECT_NEAR(palm_front, -g.size(1).z() / 2, eps);
  }
}

TYPED_TEST(GripperTest, RadiusBoundsEveryCorner) {
  using S = TypeParam;
  gmap::Gripper<S> g;
  double farthest = 0;
  for (int i = 0; i < gmap::Gripper<S>::parts; ++i)
    for (int c = 0; c < 8; ++c) {
      Eigen::Vector3d corner;
      for (int a = 0; a < 3; ++a)
        corner(a) = double(g.part_pose(i).translation()(a)) +
                    ((c >> a) & 1 ? 0.5 : -0.5) * double(g.size(i)(a));
      farthest = std::max(farthest, corner.norm());
    }
  EXPECT_GE(double(g.radius()), farthest * (1 - 1e-6));
  EXPECT_LE(double(g.radius()), farthest * (1 + 1e-6));  // and it is tight
  EXPECT_NEAR(double(g.smallest_extent()), 0.02, 1e-6);
}

TYPED_TEST(GripperTest, BadSizesThrow) {
  using S = TypeParam;
  const S nan = std::numeric_limits<S>::quiet_NaN();
  for (int field = 0; field < 2; ++field)
    for (S bad : {S(0), S(-0.01), nan, std::numeric_limits<S>::infinity()}) {
      gmap::GripperGeometry<S> geo;
      (field == 0 ? geo.palm_size : geo.finger_size)(1) = bad;
      try {
        gmap::Gripper<S> g(geo);
        ADD_FAILURE() << "no throw for size " << bad;
      } catch (const gmap::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("[gmap] Gripper:"), std::string::npos) << e.what();
      }
    }
  for (S bad : {S(0), S(-1), nan}) {
    gmap::GripperGeometry<S> geo;
    geo.max_opening = bad;
    EXPECT_THROW(gmap::Gripper<S>{geo}, gmap::invalid_argument);
  }
  gmap::GripperGeometry<S> geo;
  geo.opening = S(0.1);  // wider than max_opening
  EXPECT_THROW(gmap::Gripper<S>{geo}, gmap::invalid_argument);
  gmap::Gripper<S> g;
  EXPECT_THROW(g.set_opening(S(-0.001)), gmap::invalid_argument);
  EXPECT_THROW(g.set_opening(nan), gmap::invalid_argument);
  EXPECT_THROW(g.set_opening(S(0.081)), gmap::invalid_argument);
  EXPECT_NEAR(g.geometry().opening, 0.08, 1e-6);  // unchanged by the failed calls
}
