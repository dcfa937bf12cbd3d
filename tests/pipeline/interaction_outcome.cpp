// Tests of gmap/pipeline/interaction_outcome.hpp on scenes whose answers follow from their
// construction: a door (the plane z = 0, x ∈ [0, 0.5], y ∈ [0, 0.8], hinged on the y axis and
// opening towards the camera at z = 2) in front of a back wall at z = −0.4; a gripper facing
// the door succeeds far from the hinge, fails sideways, next to the hinge, and behind a bar
// placed in front of the door; a drawer (the same plane, prismatic along +z) succeeds when
// grasped from the front. Errors: labels, κ, a tiny part, a matrix that is not a rotation.
#include "gmap/pipeline/interaction_outcome.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "error_check.hpp"

namespace {

template <class S>
struct Scene {
  gmap::PointCloud<S> cloud;
  std::vector<int> labels;
  /// The door (label 1), the back wall (0) and, with `bar`, a static bar 6 cm in front of the
  /// door over x ∈ [0.3, 0.55], y ∈ [0.3, 0.5].
  explicit Scene(bool bar) {
    std::vector<Eigen::Matrix<S, 1, 3>> p;
    for (int i = 0; i <= 50; ++i)
      for (int j = 0; j <= 80; ++j) {
        p.emplace_back(S(0.01 * i), S(0.01 * j), S(0));
        labels.push_back(1);
      }
    for (int i = -10; i <= 60; i += 2)
      for (int j = -10; j <= 90; j += 2) {
        p.emplace_back(S(0.01 * i), S(0.01 * j), S(-0.4));
        labels.push_back(0);
      }
    if (bar)
      for (int i = 30; i <= 55; ++i)
        for (int j = 30; j <= 50; ++j) {
          p.emplace_back(S(0.01 * i), S(0.01 * j), S(0.06));
          labels.push_back(0);
        }
    cloud.resize(Eigen::Index(p.size()), 3);
    for (std::size_t k = 0; k < p.size(); ++k) cloud.row(Eigen::Index(k)) = p[k];
  }
};

template <class S>
gmap::Joint<S> door() {
  gmap::Joint<S> j;
  j.type = gmap::JointType::revolute;
  j.axis = {S(0), S(-1), S(0)};  // x sin θ > 0: the free edge swings towards the camera
  j.origin = {S(0), S(0), S(0)};
  j.range = S(1.5707963267948966);
  j.state = S(0);
  return j;
}

template <class S>
gmap::InteractionOptions<S> options() {
  gmap::InteractionOptions<S> o;
  o.viewpoint = {S(0.25), S(0.4), S(2)};
  return o;
}

/// The gripper facing the door: approach z = −z_world, fingers closing across x.
template <class S>
Eigen::Matrix<S, 3, 3> facing() {
  Eigen::Matrix<S, 3, 3> R;
  R.col(0) << S(0), S(-1), S(0);
  R.col(1) << S(-1), S(0), S(0);
  R.col(2) << S(0), S(0), S(-1);
  return R;
}

template <class S>
class InteractionOutcomeTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(InteractionOutcomeTest, Scalars);

TYPED_TEST(InteractionOutcomeTest, DoorOutcomesFollowTheGeometry) {
  using S = TypeParam;
  using V = Eigen::Matrix<S, 3, 1>;
  const Scene<S> scene(false);
  const gmap::InteractionOracle<S> oracle(scene.cloud, scene.labels, 1, door<S>(), options<S>());
  EXPECT_EQ(oracle.part().rows(), 51 * 81);
  const V far(S(0.45), S(0.4), S(0));
  EXPECT_EQ(oracle.outcome(far, facing<S>(), S(0.5)), gmap::InteractionOutcome::success);
  // Rolled about the approach axis: still facing the door.
  const Eigen::Matrix<S, 3, 3> rolled =
      Eigen::AngleAxis<S>(S(1.0), V::UnitZ()).toRotationMatrix() * facing<S>();
  EXPECT_EQ(oracle.outcome(far, rolled, S(0.5)), gmap::InteractionOutcome::success);
  // Tilted by 60° (> 45°) from the normal: sideways; by 30°: still a grasp.
  for (const auto& [angle, expected] :
       {std::pair{S(1.0471975511965976), gmap::InteractionOutcome::sideways},
        std::pair{S(0.5235987755982988), gmap::InteractionOutcome::success}}) {
    const Eigen::Matrix<S, 3, 3> tilted =
        Eigen::AngleAxis<S>(angle, V::UnitX()).toRotationMatrix() * facing<S>();
    EXPECT_EQ(oracle.outcome(far, tilted, S(0.5)), expected) << "tilt " << angle;
  }
  // 5 cm from the hinge: less than 0.3 of the 0.5 m lever.
  EXPECT_EQ(oracle.outcome(V(S(0.05), S(0.4), S(0)), facing<S>(), S(0.5)),
            gmap::InteractionOutcome::near_axis);
  EXPECT_EQ(oracle.outcome(V(S(0.2), S(0.4), S(0)), facing<S>(), S(0.5)),
            gmap::InteractionOutcome::success);
}

TYPED_TEST(InteractionOutcomeTest, AnObstacleInFrontMakesACollision) {
  using S = TypeParam;
  using V = Eigen::Matrix<S, 3, 1>;
  const Scene<S> scene(true);
  const gmap::InteractionOracle<S> oracle(scene.cloud, scene.labels, 1, door<S>(), options<S>());
  EXPECT_EQ(oracle.outcome(V(S(0.45), S(0.4), S(0)), facing<S>(), S(0.5)),
            gmap::InteractionOutcome::collision);
  // Below the bar the way is free.
  EXPECT_EQ(oracle.outcome(V(S(0.45), S(0.05), S(0)), facing<S>(), S(0.5)),
            gmap::InteractionOutcome::success);
}

TYPED_TEST(InteractionOutcomeTest, DrawerPulledFromTheFront) {
  using S = TypeParam;
  using V = Eigen::Matrix<S, 3, 1>;
  const Scene<S> scene(false);
  gmap::Joint<S> drawer;
  drawer.type = gmap::JointType::prismatic;
  drawer.axis = {S(0), S(0), S(1)};
  drawer.origin = {S(0.25), S(0.4), S(0)};
  drawer.range = S(0.3);
  drawer.state = S(0.2);
  const gmap::InteractionOracle<S> oracle(scene.cloud, scene.labels, 1, drawer, options<S>());
  // No lever rule for a prismatic joint: next to the "hinge" line is fine.
  EXPECT_EQ(oracle.outcome(V(S(0.05), S(0.4), S(0)), facing<S>(), S(0.9)),
            gmap::InteractionOutcome::success);
  EXPECT_EQ(oracle.outcome(V(S(0.25), S(0.4), S(0)), facing<S>(), S(0.0)),
            gmap::InteractionOutcome::success);
  // From behind (approach +z): the normal faces the camera, so this is sideways.
  const Eigen::Matrix<S, 3, 3> behind =
      Eigen::AngleAxis<S>(S(3.141592653589793), V::UnitX()).toRotationMatrix() * facing<S>();
  EXPECT_EQ(oracle.outcome(V(S(0.25), S(0.4), S(0)), behind, S(0.9)),
            gmap::InteractionOutcome::sideways);
}

TYPED_TEST(InteractionOutcomeTest, BadInputIsAClearError) {
  using S = TypeParam;
  using V = Eigen::Matrix<S, 3, 1>;
  const Scene<S> scene(false);
  std::vector<int> short_labels(scene.labels.begin(), scene.labels.end() - 1);
  gmap::test::expect_error(
      [&] { gmap::InteractionOracle<S>(scene.cloud, short_labels, 1, door<S>(), options<S>()); },
      "InteractionOracle", "one instance label per point");
  gmap::test::expect_error(
      [&] { gmap::InteractionOracle<S>(scene.cloud, scene.labels, 0, door<S>(), options<S>()); },
      "InteractionOracle", "must be ≥ 1");
  gmap::test::expect_error(
      [&] { gmap::InteractionOracle<S>(scene.cloud, scene.labels, 2, door<S>(), options<S>()); },
      "InteractionOracle", "at least 3");
  auto bad = door<S>();
  bad.range = S(-1);
  gmap::test::expect_error(
      [&] { gmap::InteractionOracle<S>(scene.cloud, scene.labels, 1, bad, options<S>()); },
      "InteractionOracle", "range");
  const gmap::InteractionOracle<S> oracle(scene.cloud, scene.labels, 1, door<S>(), options<S>());
  Eigen::Matrix<S, 3, 3> scaled = S(2) * facing<S>();
  gmap::test::expect_error([&] { (void)oracle.outcome(V(S(0.45), S(0.4), S(0)), scaled, S(0.5)); },
                           "InteractionOracle::outcome", "not a rotation");
  gmap::test::expect_error(
      [&] { (void)oracle.outcome(V(S(0.45), S(0.4), S(0)), facing<S>(), S(1.5)); },
      "plan_articulation", "s_target");
  const S nan = std::numeric_limits<S>::quiet_NaN(), inf = std::numeric_limits<S>::infinity();
  for (const V& p : {V(nan, S(0.4), S(0)), V(S(0.45), inf, S(0)), V(S(0.45), S(0.4), -inf)})
    gmap::test::expect_error([&] { (void)oracle.outcome(p, facing<S>(), S(0.5)); },
                             "InteractionOracle::outcome", "the contact point is not finite");
  // Options out of range, each alone (NaN included), are refused by the constructor.
  const std::string bad_options =
      "options need max_approach_angle ≥ 0, min_lever_fraction ≥ 0 and normal_neighbours ≥ 3";
  for (int k = 0; k < 5; ++k) {
    auto o = options<S>();
    if (k == 0) o.max_approach_angle = S(-0.1);
    if (k == 1) o.max_approach_angle = nan;
    if (k == 2) o.min_lever_fraction = S(-0.1);
    if (k == 3) o.min_lever_fraction = nan;
    if (k == 4) o.normal_neighbours = 2;
    SCOPED_TRACE(k);
    gmap::test::expect_error(
        [&] { gmap::InteractionOracle<S>(scene.cloud, scene.labels, 1, door<S>(), o); },
        "InteractionOracle", bad_options);
  }
  auto edge = options<S>();
  edge.max_approach_angle = S(0);
  edge.min_lever_fraction = S(0);
  edge.normal_neighbours = 3;
  EXPECT_NO_THROW(gmap::InteractionOracle<S>(scene.cloud, scene.labels, 1, door<S>(), edge));
}

}  // namespace
