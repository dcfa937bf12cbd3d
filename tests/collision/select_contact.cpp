#include "gmap/collision/select_contact.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "fixtures.hpp"

template <class S>
class SelectContactTest : public ::testing::Test {
 protected:
  using Iso3 = Eigen::Transform<S, 3, Eigen::Isometry>;
  static Iso3 at(double x, double y, double z, const Eigen::Matrix<S, 3, 3>& R) {
    Iso3 T = Iso3::Identity();
    T.linear() = R;
    T.translation() << S(x), S(y), S(z);
    return T;
  }
  static Eigen::Matrix<S, 3, 3> identity() { return Eigen::Matrix<S, 3, 3>::Identity(); }
  // Approach along world +x: gripper z = +x, y = +y, x = −z.
  static Eigen::Matrix<S, 3, 3> towards_x() {
    Eigen::Matrix<S, 3, 3> R;
    R.col(0) << 0, 0, -1;
    R.col(1) << 0, 1, 0;
    R.col(2) << 1, 0, 0;
    return R;
  }
};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(SelectContactTest, Scalars);

TYPED_TEST(SelectContactTest, PicksTheBestExecutableCandidate) {
  using S = TypeParam;
  using T = TestFixture;
  // A wall x ∈ [0.20, 0.22].
  const auto wall = gmap_test::filled_box<S>({0.20, -0.3, -0.3}, {0.22, 0.3, 0.3}, 0.01);
  const gmap::StaticScene<S> scene(wall);
  const gmap::Gripper<S> g;
  const gmap::PlanChecker<S> checker(scene, g);
  gmap::ContactCandidate<S> through, free_motion, motion_hits;
  // Contact behind the wall, approached along +x from 0.1 m before it: the approach crosses it.
  through.T_world_gripper = T::at(0.35, 0, 0, T::towards_x());
  // Approached along +z far from the wall, then pulled away from it.
  free_motion.T_world_gripper = T::at(-0.1, 0, 0, T::identity());
  free_motion.motion = {T::at(-0.15, 0, 0, T::identity()), T::at(-0.2, 0, 0, T::identity())};
  // Free approach, but the articulated motion pushes into the wall.
  motion_hits.T_world_gripper = T::at(-0.1, 0.1, 0, T::identity());
  motion_hits.motion = {T::at(0.1, 0.1, 0, T::identity()), T::at(0.3, 0.1, 0, T::identity())};
  ASSERT_FALSE(checker
                   .check({through.T_world_gripper * Eigen::Translation<S, 3>(0, 0, S(-0.1)),
                           through.T_world_gripper})
                   .collision_free);
  const std::vector<gmap::ContactCandidate<S>> c{through, free_motion, motion_hits};
  EXPECT_EQ(gmap::select_contact(c, {S(0.9), S(0.5), S(0.7)}, checker),
            std::optional<std::size_t>(1));
  // Without the free one, nothing passes.
  const std::vector<gmap::ContactCandidate<S>> bad{through, motion_hits};
  EXPECT_EQ(gmap::select_contact(bad, {S(0.9), S(0.7)}, checker), std::nullopt);
  EXPECT_EQ(gmap::select_contact<S>({}, {}, checker), std::nullopt);
  // The scene/gripper overload and ties (lower index first).
  const std::vector<gmap::ContactCandidate<S>> tie{motion_hits, free_motion, free_motion};
  EXPECT_EQ(gmap::select_contact(tie, {S(0.5), S(0.5), S(0.5)}, scene, g),
            std::optional<std::size_t>(1));
  // A zero approach distance checks only the contact pose: `through` then passes its approach
  // but its (empty) motion too, so it wins.
  gmap::SelectContactOptions<S> no_approach;
  no_approach.approach_distance = S(0);
  EXPECT_EQ(gmap::select_contact(c, {S(0.9), S(0.5), S(0.7)}, checker, no_approach),
            std::optional<std::size_t>(0));
}

TYPED_TEST(SelectContactTest, BadInputThrows) {
  using S = TypeParam;
  using T = TestFixture;
  const auto wall = gmap_test::filled_box<S>({0.20, -0.3, -0.3}, {0.22, 0.3, 0.3}, 0.01);
  const gmap::StaticScene<S> scene(wall);
  const gmap::Gripper<S> g;
  const gmap::PlanChecker<S> checker(scene, g);
  gmap::ContactCandidate<S> a;
  a.T_world_gripper = T::at(-0.1, 0, 0, T::identity());
  const std::vector<gmap::ContactCandidate<S>> c{a, a};
  EXPECT_THROW(gmap::select_contact(c, {S(1)}, checker), gmap::invalid_argument);
  EXPECT_THROW(gmap::select_contact(c, {S(1), std::numeric_limits<S>::quiet_NaN()}, checker),
               gmap::invalid_argument);
  gmap::SelectContactOptions<S> o;
  o.approach_distance = S(-0.1);
  EXPECT_THROW(gmap::select_contact(c, {S(1), S(2)}, checker, o), gmap::invalid_argument);
  auto broken = a;
  broken.motion = {T::at(std::numeric_limits<double>::quiet_NaN(), 0, 0, T::identity())};
  EXPECT_THROW(gmap::select_contact<S>({broken}, {S(1)}, checker), gmap::invalid_argument);
  try {
    gmap::select_contact(c, {S(1)}, checker);
  } catch (const gmap::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("[gmap] select_contact:"), std::string::npos);
  }
}
