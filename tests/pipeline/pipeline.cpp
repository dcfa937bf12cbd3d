// Tests of gmap/pipeline/pipeline.hpp: GMAP end to end on generated objects whose clouds are
// sampled from the posed meshes (no camera needed), with a user-written perception policy that
// reads the generator's ground truth. The plan is checked against eq. 18–19 evaluated
// independently (Eigen::AngleAxis for the revolute Rodrigues rotation, a straight line for the
// prismatic one), the part and contact against the labels, the policies' use, and the errors.
#include "gmap/pipeline/pipeline.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "error_check.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"
#include "gmap/scene/mesh_sampling.hpp"
#include "gmap/scene/point_cloud_sample.hpp"
#include "gmap/scene/procedural_generator.hpp"

namespace {

template <class S>
using Cloud = gmap::PointCloud<S>;

/// A generated object posed ajar (s = 0.1), its surface sampled and moved into a camera frame
/// in front of it; the true labels and joints in that frame.
template <class S>
struct World {
  Cloud<S> cloud;
  gmap::Perception<S> truth;
  World(gmap::scene::Category category, std::uint64_t seed, Eigen::Index n = 6000) {
    const auto obj = gmap::scene::generate_object<S>(category, seed);
    Eigen::Matrix<S, Eigen::Dynamic, 1> s0 =
        Eigen::Matrix<S, Eigen::Dynamic, 1>::Zero(Eigen::Index(obj.joints.size()));
    for (std::size_t j = 0; j < obj.joints.size(); ++j)
      if (gmap::scene::is_movable(obj.joints[j].type)) s0[Eigen::Index(j)] = S(0.1);
    const auto q = gmap::scene::joint_positions_from_states(obj, s0);
    const auto T_object_link = gmap::scene::forward_kinematics(obj, q);
    const auto [center, radius] = gmap::scene::bounding_sphere(obj, T_object_link);
    gmap::scene::ViewpointRange<S> view;
    view.azimuth_max = S(0.2);
    view.elevation_max = S(0.4);
    const auto T_camera_object = gmap::scene::random_viewpoint<S>(center, radius, seed, view);
    Cloud<S> P;
    Eigen::VectorXi link;
    gmap::scene::sample_surface(obj, T_object_link, n, seed, P, link);
    cloud = (P * T_camera_object.linear().transpose()).rowwise() +
            T_camera_object.translation().transpose();
    const auto label = gmap::scene::part_labels(obj);
    for (Eigen::Index i = 0; i < link.size(); ++i)
      truth.part_label.push_back(label[std::size_t(link[i])]);
    std::vector<gmap::scene::JointGroundTruth<S>> gt;
    gmap::scene::joint_ground_truth(obj, T_object_link, q, T_camera_object, gt);
    for (const auto& g : gt) truth.parts.push_back({g.semantic, g.params});
  }
};

/// A user's perception policy: returns what it was given, and counts its calls.
template <class S>
struct FixedPerception {
  gmap::Perception<S> p;
  int calls = 0;
  gmap::Perception<S> perceive(const Cloud<S>&) {
    ++calls;
    return p;
  }
};

/// A scorer that remembers the part it was asked about, then scores like LeverageScore.
template <class S>
struct RecordingScorer {
  mutable Eigen::Index points = -1;
  std::vector<S> score(const Cloud<S>& part, const gmap::Joint<S>& j, S s) const {
    points = part.rows();
    return gmap::LeverageScore<S>().score(part, j, s);
  }
};

/// Position of the contact after the joint moves from s to s_w (eq. 18 / eq. 19), written here
/// with Eigen::AngleAxis and a line, not with gmap's kinematics.
template <class S>
Eigen::Matrix<S, 3, 1> expected_contact(const gmap::Joint<S>& j, const Eigen::Matrix<S, 3, 1>& p,
                                        S s_w) {
  const S l = (s_w - j.state) * j.range;
  if (j.type == gmap::JointType::prismatic) return p + l * j.axis;
  return Eigen::AngleAxis<S>(l, j.axis) * (p - j.origin) + j.origin;
}

template <class S>
void expect_plan_follows_the_joint(const gmap::PipelineResult<S>& r, S tol) {
  const Eigen::Matrix<S, 3, 1> p0 = r.T_contact.translation();
  int articulate = 0;
  S last_state = S(-1);
  for (const auto& w : r.plan.waypoints) {
    if (w.phase != gmap::PlanPhase::articulate) continue;
    ++articulate;
    const Eigen::Matrix<S, 3, 1> at = w.T_world_ee.isometry().translation();
    EXPECT_LT((at - expected_contact(r.joint, p0, w.state)).norm(), tol) << "state " << w.state;
    last_state = w.state;
  }
  EXPECT_GT(articulate, 2);
  EXPECT_NEAR(double(last_state), double(r.s_target), 1e-6);
}

template <class T>
class PipelineTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PipelineTest, Scalars);

TYPED_TEST(PipelineTest, OpensTheLeftDoorAlongItsHinge) {
  using S = TypeParam;
  const World<S> w(gmap::scene::Category::storage_furniture, 2);
  gmap::Pipeline<S, FixedPerception<S>, RecordingScorer<S>> pipeline(FixedPerception<S>{w.truth});
  const auto r = pipeline.run(w.cloud, gmap::Command::parse("open the left door to 80%"));
  EXPECT_EQ(pipeline.perceiver().calls, 1);
  ASSERT_TRUE(r.found) << r.candidates << " candidates, none collision-free";
  EXPECT_TRUE(r.check.collision_free);
  // The part: a revolute one, the left-most (smallest mean x) of the visible revolute parts.
  const int label = int(r.part) + 1;
  EXPECT_EQ(r.joint.type, gmap::JointType::revolute);
  std::vector<double> mean_x(w.truth.parts.size(), 0);
  std::vector<int> count(w.truth.parts.size(), 0);
  for (Eigen::Index i = 0; i < w.cloud.rows(); ++i)
    if (const int l = w.truth.part_label[std::size_t(i)]; l > 0)
      mean_x[std::size_t(l - 1)] += double(w.cloud(i, 0)), ++count[std::size_t(l - 1)];
  int revolute_visible = 0;
  for (std::size_t k = 0; k < w.truth.parts.size(); ++k) {
    if (w.truth.parts[k].joint.type != gmap::JointType::revolute || count[k] < 50) continue;
    ++revolute_visible;
    if (k != r.part) {
      EXPECT_GT(mean_x[k] / count[k], mean_x[r.part] / count[r.part]) << "part " << k;
    }
  }
  EXPECT_GE(revolute_visible, 2);  // the choice is a real one
  EXPECT_EQ(pipeline.perceiver().p.part_label.size(), std::size_t(w.cloud.rows()));
  // The scorer saw exactly the part's points; the contact is one of them.
  EXPECT_EQ(r.part_points, count[r.part]);
  EXPECT_EQ(r.part_points,
            Eigen::Index(std::count(w.truth.part_label.begin(), w.truth.part_label.end(), label)));
  Eigen::Index nearest = 0;
  (w.cloud.rowwise() - r.T_contact.translation().transpose())
      .rowwise()
      .squaredNorm()
      .minCoeff(&nearest);
  EXPECT_EQ(w.truth.part_label[std::size_t(nearest)], label);
  // s' = 0.8; the plan follows eq. 19 about the perceived hinge.
  EXPECT_NEAR(double(r.s_target), 0.8, 1e-6);
  expect_plan_follows_the_joint(r, S(sizeof(S) == 4 ? 1e-4 : 1e-9));
}

TEST(PipelineTest, OpensADrawerAlongItsSlide) {
  const World<double> w(gmap::scene::Category::table, 3);
  gmap::Pipeline<double, FixedPerception<double>> pipeline(FixedPerception<double>{w.truth});
  const auto r = pipeline.run(w.cloud, gmap::Command::parse("open the drawer to 50%"));
  ASSERT_TRUE(r.found);
  EXPECT_EQ(r.joint.type, gmap::JointType::prismatic);
  EXPECT_TRUE(r.check.collision_free);
  expect_plan_follows_the_joint(r, 1e-9);
}

TEST(PipelineTest, ThePlanFollowsThePerceivedAxisNotTheTrueOne) {
  // A perception that is wrong by a 10 cm shift of every hinge: the pipeline trusts it.
  World<double> w(gmap::scene::Category::storage_furniture, 2);
  gmap::Perception<double> shifted = w.truth;
  for (auto& p : shifted.parts) p.joint.origin += Eigen::Vector3d(0.1, 0, 0);
  gmap::Pipeline<double, FixedPerception<double>> pipeline(FixedPerception<double>{shifted});
  const auto r = pipeline.run(w.cloud, gmap::Command::parse("open the left door to 80%"));
  ASSERT_TRUE(r.found);
  EXPECT_LT((r.joint.origin - shifted.parts[r.part].joint.origin).norm(), 1e-12);
  expect_plan_follows_the_joint(r, 1e-9);
  // ... and so differs from the plan about the true hinge.
  const Eigen::Vector3d p0 = r.T_contact.translation();
  gmap::Joint<double> truth = w.truth.parts[r.part].joint;
  truth.validate();
  EXPECT_GT(
      (expected_contact(truth, p0, r.s_target) - expected_contact(r.joint, p0, r.s_target)).norm(),
      0.05);
}

TEST(PipelineTest, BadInputGetsClearErrors) {
  const World<double> w(gmap::scene::Category::storage_furniture, 7, 2000);
  auto expect_error = [](auto&& f, const std::string& part) {
    gmap::test::expect_error(f, "Pipeline::run", part);
  };
  gmap::Perception<double> short_labels = w.truth;
  short_labels.part_label.pop_back();
  gmap::Pipeline<double, FixedPerception<double>> p1(FixedPerception<double>{short_labels});
  const auto cmd = gmap::Command::parse("open the left door");
  expect_error([&] { p1.run(w.cloud, cmd); }, "labels 1999 points but the cloud has 2000");
  gmap::Perception<double> bad_axis = w.truth;
  bad_axis.parts[0].joint.axis.setZero();
  gmap::Pipeline<double, FixedPerception<double>> p2(FixedPerception<double>{bad_axis});
  expect_error([&] { p2.run(w.cloud, cmd); }, "joint axis is zero");
  Cloud<double> nan = w.cloud;
  nan(5, 1) = std::nan("");
  gmap::Pipeline<double, FixedPerception<double>> p3(FixedPerception<double>{w.truth});
  expect_error([&] { p3.run(nan, cmd); }, "NaN");
  expect_error([&] { p3.run(Cloud<double>(0, 3), cmd); }, "empty cloud");
  struct Short {
    std::vector<double> score(const Cloud<double>&, const gmap::Joint<double>&, double) const {
      return {1.0};
    }
  };
  gmap::Pipeline<double, FixedPerception<double>, Short> p4(FixedPerception<double>{w.truth});
  expect_error([&] { p4.run(w.cloud, cmd); }, "returned 1 scores");
  EXPECT_THROW(p3.run(w.cloud, gmap::Command::parse("open door 9")), gmap::runtime_error);
  // The only visible part has two points, admitted by a lowered threshold: no normal can be
  // estimated.
  gmap::Perception<double> tiny = w.truth;
  int kept = 0;
  for (auto& l : tiny.part_label)
    if (l != 1 || kept++ >= 2) l = 0;
  gmap::Pipeline<double, FixedPerception<double>> p5(FixedPerception<double>{tiny});
  p5.options().selection.min_points = 1;
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { p5.run(w.cloud, gmap::Command::parse("open part 1")); }, "Pipeline::run",
      "has 2 points");
}

}  // namespace
