// Tests of gmap/kinematics/push_pull.hpp: doors and drawers in known configurations, the
// initial velocity against a finite difference of Joint::motion, the action a command asks for
// (commanded_action, aᵗ of eq. 14/16), and bad input.
#include "gmap/kinematics/push_pull.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <random>

#include "gmap/kinematics/command.hpp"

namespace {

template <class T>
class PushPullTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PushPullTest, Scalars);

template <class S>
using V3 = Eigen::Matrix<S, 3, 1>;

// A door in the plane y = 0 hinged on the z axis at the origin; its handle at x = 0.5. The
// gripper stands on the +y side, so the outward normal of the front face is +y.
template <class S>
gmap::Joint<S> door(S range_sign = S(1)) {
  gmap::Joint<S> j;
  j.type = gmap::JointType::revolute;
  j.axis = V3<S>(S(0), S(0), range_sign);
  j.range = gmap::constants<S>::half_pi();
  j.state = S(0.2);
  return j;
}

TYPED_TEST(PushPullTest, DoorOpeningTowardOrAwayFromTheGripper) {
  using S = TypeParam;
  const V3<S> p(S(0.5), S(0), S(0)), n(S(0), S(1), S(0));
  // About +z, opening moves x → +y: toward the gripper, a pull; closing pushes.
  EXPECT_EQ(gmap::push_or_pull(door<S>(), S(0.8), p, n), gmap::ContactMode::pull);
  EXPECT_EQ(gmap::push_or_pull(door<S>(), S(0.0), p, n), gmap::ContactMode::push);
  // About −z the door opens away from the gripper: a push.
  EXPECT_EQ(gmap::push_or_pull(door<S>(S(-1)), S(0.8), p, n), gmap::ContactMode::push);
  // Seen from the other side (normal −y) the classification flips.
  EXPECT_EQ(gmap::push_or_pull(door<S>(), S(0.8), p, V3<S>(-n)), gmap::ContactMode::push);
  // The normal's length does not matter.
  EXPECT_EQ(gmap::push_or_pull(door<S>(), S(0.8), p, V3<S>(S(3) * n)), gmap::ContactMode::pull);
}

TYPED_TEST(PushPullTest, DrawerIsPullWhenSlidingOut) {
  using S = TypeParam;
  gmap::Joint<S> j;
  j.type = gmap::JointType::prismatic;
  j.axis = V3<S>(S(0), S(2), S(0));  // non-unit
  j.range = S(0.4);
  j.state = S(0.5);
  const V3<S> p(S(0.1), S(0.3), S(0.2)), n(S(0), S(1), S(0));
  EXPECT_EQ(gmap::push_or_pull(j, S(1), p, n), gmap::ContactMode::pull);
  EXPECT_EQ(gmap::push_or_pull(j, S(0), p, n), gmap::ContactMode::push);
}

// contact_velocity equals the central difference of the joint motion applied to p (double).
TEST(PushPull, ContactVelocityMatchesMotionDerivative) {
  gmap::Jointd j;
  j.type = gmap::JointType::revolute;
  j.axis = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  j.origin = Eigen::Vector3d(0.2, 0.1, -0.3);
  j.range = 1.7;
  j.state = 0.4;
  const Eigen::Vector3d p(0.9, -0.2, 0.5);
  const double h = gmap::tol<double>::eps_13();
  const Eigen::Vector3d fd =
      (j.motion(j.state, j.state + h) * p - j.motion(j.state, j.state - h) * p) / (2 * h);
  // contact_velocity is per unit displacement; d/ds has the extra factor L.
  const Eigen::Vector3d v = gmap::contact_velocity(j, 0.9, p);
  EXPECT_LE((v * j.range - fd).cwiseAbs().maxCoeff(), 1e-8);
  const Eigen::Vector3d v_back = gmap::contact_velocity(j, 0.1, p);
  EXPECT_LE((v_back + v).cwiseAbs().maxCoeff(), 1e-15);
}

// The cloud overload: a noisy door panel in the plane y = 0 seen from +y (normal +y → opening
// about +z is a pull) and from −y (normal −y → a push).
TYPED_TEST(PushPullTest, NormalFromTheCloud) {
  using S = TypeParam;
  std::mt19937 rng(51);
  std::uniform_real_distribution<double> U(0, 1);
  gmap::RowMatrix<S> P(400, 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    P.row(i) << S(0.5 * U(rng)), S(1e-3 * (U(rng) - 0.5)), S(0.7 * U(rng));
  const V3<S> p(S(0.45), S(0), S(0.35));
  EXPECT_EQ(gmap::push_or_pull(door<S>(), S(0.8), P, p, 16, V3<S>(S(0.3), S(1), S(0.3))),
            gmap::ContactMode::pull);
  EXPECT_EQ(gmap::push_or_pull(door<S>(), S(0.8), P, p, 16, V3<S>(S(0.3), S(-1), S(0.3))),
            gmap::ContactMode::push);
  EXPECT_THROW(gmap::push_or_pull(door<S>(), S(0.8), P, p, 0, V3<S>(S(0), S(1), S(0))),
               gmap::invalid_argument);
  const gmap::RowMatrix<S> empty(0, 3);
  EXPECT_THROW(gmap::push_or_pull(door<S>(), S(0.8), empty, p, 3, V3<S>(S(0), S(1), S(0))),
               gmap::invalid_argument);
}

TYPED_TEST(PushPullTest, BadInputThrows) {
  using S = TypeParam;
  const V3<S> p(S(0.5), S(0), S(0)), n(S(0), S(1), S(0));
  const S nan = std::numeric_limits<S>::quiet_NaN();
  auto msg = [](auto&& f) {
    try {
      f();
    } catch (const gmap::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no throw");
  };
  EXPECT_NE(msg([&] { gmap::push_or_pull(door<S>(), S(0.2), p, n); }).find("no motion"),
            std::string::npos);
  EXPECT_NE(msg([&] { gmap::push_or_pull(door<S>(), S(1.5), p, n); }).find("s_target"),
            std::string::npos);
  EXPECT_NE(msg([&] { gmap::push_or_pull(door<S>(), S(0.8), p, V3<S>::Zero()); }).find("normal"),
            std::string::npos);
  EXPECT_NE(
      msg([&] { gmap::push_or_pull(door<S>(), S(0.8), p, V3<S>(nan, S(0), S(0))); }).find("normal"),
      std::string::npos);
  EXPECT_NE(msg([&] {
              gmap::push_or_pull(door<S>(), S(0.8), V3<S>(S(0), S(0), S(0.3)), n);
            }).find("axis"),
            std::string::npos);
  EXPECT_NE(msg([&] {
              gmap::push_or_pull(door<S>(), S(0.8), V3<S>(nan, S(0), S(0)), n);
            }).find("contact point"),
            std::string::npos);
  auto j = door<S>();
  j.axis.setZero();
  EXPECT_NE(msg([&] { gmap::push_or_pull(j, S(0.8), p, n); }).find("[gmap] push_or_pull: "),
            std::string::npos);
}

// aᵗ from the command: opening (s' > s) pulls, closing (s' < s) pushes; the encoding is the
// paper's (push 0, pull 1).
TYPED_TEST(PushPullTest, TheCommandedActionComesFromTheStates) {
  using S = TypeParam;
  EXPECT_EQ(int(gmap::ContactMode::push), 0);
  EXPECT_EQ(int(gmap::ContactMode::pull), 1);
  EXPECT_EQ(gmap::commanded_action(S(0.1), S(0.8)), gmap::ContactMode::pull);
  EXPECT_EQ(gmap::commanded_action(S(0.9), S(0.2)), gmap::ContactMode::push);
  EXPECT_EQ(gmap::commanded_action(S(0), S(1)), gmap::ContactMode::pull);
  EXPECT_EQ(gmap::commanded_action(S(1), S(0)), gmap::ContactMode::push);
  // Through Command::apply, as gmap::Pipeline does; "close to 30%" from 10% opens, so pulls.
  const auto action = [](const char* text, double s) {
    return gmap::commanded_action(S(s), S(gmap::Command::parse(text).apply(s)));
  };
  EXPECT_EQ(action("open the left door to 80%", 0.1), gmap::ContactMode::pull);
  EXPECT_EQ(action("close the drawer", 0.4), gmap::ContactMode::push);
  EXPECT_EQ(action("open door 1 by 20%", 0.5), gmap::ContactMode::pull);
  EXPECT_EQ(action("close door 1 by 20%", 0.5), gmap::ContactMode::push);
  EXPECT_EQ(action("close the door to 30%", 0.1), gmap::ContactMode::pull);
  EXPECT_THROW(action("open the door", 1.0), gmap::invalid_argument);  // already fully open
  try {
    gmap::commanded_action(S(0.5), S(0.5));
    ADD_FAILURE() << "no throw for s' = s";
  } catch (const gmap::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("[gmap] commanded_action: s_target equals", 0), 0u)
        << e.what();
  }
  EXPECT_THROW(gmap::commanded_action(S(-0.1), S(0.5)), gmap::invalid_argument);
  EXPECT_THROW(gmap::commanded_action(S(0.5), std::numeric_limits<S>::quiet_NaN()),
               gmap::invalid_argument);
}

}  // namespace
