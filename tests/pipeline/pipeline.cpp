// Tests of gmap/pipeline/pipeline.hpp: GMAP end to end on generated objects whose clouds are
// sampled from the posed meshes (no camera needed), with a user-written perception policy that
// reads the generator's ground truth (segment + estimate_joint). The plan is checked against
// eq. 18–19 evaluated independently (Eigen::AngleAxis for the revolute Rodrigues rotation, a
// straight line for the prismatic one), the part and contact against the labels, the action
// against the command, the policies' use (calls, κ, points, proposals), and the errors.
#include "gmap/pipeline/pipeline.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include "error_check.hpp"
#include "gmap/pipeline/ground_truth_perception.hpp"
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

/// A user's perception policy: segments as the Perception it was given says (with a 2-column
/// feature matrix, to see that features reach the affordance), estimates the joint of κ from it,
/// and counts its calls.
template <class S>
struct FixedPerception {
  FixedPerception(gmap::Perception<S> perception) : p(std::move(perception)) {}
  gmap::Perception<S> p;
  int segment_calls = 0;
  std::vector<int> kappas;
  gmap::Segmentation<S> segment(const Cloud<S>& cloud) {
    ++segment_calls;
    gmap::Segmentation<S> seg;
    seg.part_label = p.part_label;
    for (const auto& part : p.parts) seg.semantic.push_back(part.semantic);
    seg.features = gmap::RowMatrix<S>::Constant(cloud.rows(), 2, S(0.5));
    return seg;
  }
  gmap::Joint<S> estimate_joint(const Cloud<S>&, const gmap::Segmentation<S>&, int kappa) {
    kappas.push_back(kappa);
    return p.parts.at(std::size_t(kappa - 1)).joint;
  }
};

/// An affordance that scores like GeometricAffordance and records what it was asked.
template <class S>
struct RecordingAffordance {
  gmap::GeometricAffordance<S> geometric;
  std::vector<Eigen::Index> points;
  std::vector<gmap::ContactMode> actions;
  int prepared = 0, prepared_kappa = -1;
  Eigen::Index feature_columns = -1;
  void prepare(const Cloud<S>& c, const gmap::Segmentation<S>& seg, const gmap::Joint<S>& j,
               int kappa, gmap::ContactMode a) {
    ++prepared;
    prepared_kappa = kappa;
    feature_columns = seg.features.cols();
    geometric.prepare(c, seg, j, kappa, a);
  }
  std::vector<Eigen::Matrix<S, 3, 3>> propose(const Cloud<S>&, const gmap::Segmentation<S>&,
                                              const gmap::Joint<S>&, Eigen::Index point,
                                              gmap::ContactMode a) {
    points.push_back(point);
    actions.push_back(a);
    return {};
  }
  S score(const Cloud<S>& c, const gmap::Segmentation<S>& seg, const gmap::Joint<S>& j,
          Eigen::Index point, const Eigen::Matrix<S, 3, 3>& R, gmap::ContactMode a) {
    actions.push_back(a);
    return geometric.score(c, seg, j, point, R, a);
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
  gmap::Pipeline<S, FixedPerception<S>, RecordingAffordance<S>> pipeline(
      FixedPerception<S>{w.truth});
  const auto r = pipeline.run(w.cloud, gmap::Command::parse("open the left door to 80%"));
  // Segmented once; every instance's joint estimated once, in order.
  EXPECT_EQ(pipeline.perceiver().segment_calls, 1);
  std::vector<int> all(w.truth.parts.size());
  for (std::size_t k = 0; k < all.size(); ++k) all[k] = int(k) + 1;
  EXPECT_EQ(pipeline.perceiver().kappas, all);
  EXPECT_EQ(r.segmentation.part_label, w.truth.part_label);
  EXPECT_EQ(r.segmentation.features.cols(), 2);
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
  // The affordance was prepared once for κ, was asked about exactly the part's points, each
  // once, always with the commanded action (80% > 10%: pull); the contact is one of them.
  const auto& aff = pipeline.affordance();
  EXPECT_EQ(r.action, gmap::ContactMode::pull);
  EXPECT_EQ(aff.prepared, 1);
  EXPECT_EQ(aff.prepared_kappa, label);
  EXPECT_EQ(aff.feature_columns, 2);
  EXPECT_EQ(Eigen::Index(aff.points.size()), r.part_points);
  for (std::size_t k = 0; k < aff.points.size(); ++k) {
    EXPECT_EQ(w.truth.part_label[std::size_t(aff.points[k])], label);
    if (k > 0) {
      EXPECT_LT(aff.points[k - 1], aff.points[k]);  // each once
    }
  }
  for (const auto a : aff.actions) EXPECT_EQ(a, gmap::ContactMode::pull);
  // The heat map: the part's rows as asked, each with the policy's own score there.
  EXPECT_EQ(r.part_rows, aff.points);
  ASSERT_EQ(r.part_score.size(), aff.points.size());
  gmap::GeometricAffordance<S> oracle;
  oracle.prepare(w.cloud, r.segmentation, r.joint, label, r.action);
  for (std::size_t k = 0; k < aff.points.size(); ++k)
    EXPECT_EQ(r.part_score[k], oracle.score(w.cloud, r.segmentation, r.joint, aff.points[k],
                                            Eigen::Matrix<S, 3, 3>::Identity(), r.action))
        << k;
  EXPECT_EQ(r.mode, gmap::ContactMode::pull);  // the geometry at the contact agrees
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

/// Proposes, at every point, the geometric grasp rotation turned by 180° about the approach
/// axis (fingers swapped: the same symmetric gripper volume) and the geometric one itself, and
/// scores the turned one higher: the pipeline must grasp with the turned rotation.
struct TurningAffordance {
  gmap::GeometricAffordance<double> geometric;
  Eigen::Vector3d viewpoint = Eigen::Vector3d::Zero();
  std::vector<Eigen::Matrix3d> propose(const Cloud<double>& c,
                                       const gmap::Segmentation<double>& seg,
                                       const gmap::Joint<double>& j, Eigen::Index point,
                                       gmap::ContactMode) {
    Cloud<double> part(std::count(seg.part_label.begin(), seg.part_label.end(),
                                  seg.part_label[std::size_t(point)]),
                       3);
    for (Eigen::Index i = 0, k = 0; i < c.rows(); ++i)
      if (seg.part_label[std::size_t(i)] == seg.part_label[std::size_t(point)])
        part.row(k++) = c.row(i);
    const Eigen::Vector3d p = c.row(point).transpose();
    const Eigen::Vector3d n = gmap::estimate_normal(part, p, 16, viewpoint);
    turned =
        turn(gmap::Pipeline<double, FixedPerception<double>>::grasp_pose(p, n, j.axis).linear());
    return {turn(turned), turned};
  }
  double score(const Cloud<double>& c, const gmap::Segmentation<double>& seg,
               const gmap::Joint<double>& j, Eigen::Index point, const Eigen::Matrix3d& R,
               gmap::ContactMode a) {
    const double bonus = R.isApprox(turned, 1e-12) ? 1.0 : 0.0;
    return geometric.score(c, seg, j, point, R, a) + bonus;
  }
  static Eigen::Matrix3d turn(const Eigen::Matrix3d& R) {
    return R * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  }
  Eigen::Matrix3d turned;  // of the point last proposed for
};

TEST(PipelineTest, ProposedRotationsAreScoredAndTheBestIsUsed) {
  // A cheaper cloud: the proposal policy above estimates a normal per point.
  const World<double> w(gmap::scene::Category::storage_furniture, 2, 3000);
  gmap::Pipeline<double, FixedPerception<double>> geometric(FixedPerception<double>{w.truth});
  gmap::Pipeline<double, FixedPerception<double>, TurningAffordance> turning(
      FixedPerception<double>{w.truth});
  const auto cmd = gmap::Command::parse("open the left door to 80%");
  const auto g = geometric.run(w.cloud, cmd);
  const auto t = turning.run(w.cloud, cmd);
  ASSERT_TRUE(g.found);
  ASSERT_TRUE(t.found);
  EXPECT_EQ(t.part, g.part);
  // The turned proposal won at the chosen point: its score has the bonus, its rotation is the
  // geometric grasp rotation there turned by 180° about the approach axis z.
  Cloud<double> part(t.part_points, 3);
  for (Eigen::Index i = 0, k = 0; i < w.cloud.rows(); ++i)
    if (w.truth.part_label[std::size_t(i)] == int(t.part) + 1) part.row(k++) = w.cloud.row(i);
  const Eigen::Vector3d p = t.T_contact.translation();
  const Eigen::Matrix3d R_geo =
      gmap::Pipeline<double, FixedPerception<double>>::grasp_pose(
          p, gmap::estimate_normal(part, p, 16, Eigen::Vector3d::Zero().eval()), t.joint.axis)
          .linear();
  EXPECT_LT((t.T_contact.linear() - TurningAffordance::turn(R_geo)).norm(), 1e-9);
  EXPECT_NEAR(t.score - 1.0,
              gmap::GeometricAffordance<double>::leverage(t.T_contact.translation(),
                                                          Eigen::Vector3d::Zero(), t.joint),
              1e-12);
  // It is a proper rotation, and the plan follows the hinge from there.
  const Eigen::Matrix3d R = t.T_contact.linear();
  EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  expect_plan_follows_the_joint(t, 1e-9);
}

TEST(PipelineTest, TheActionComesFromTheCommandBeforeTheContact) {
  const World<double> w(gmap::scene::Category::storage_furniture, 2, 3000);
  gmap::Pipeline<double, FixedPerception<double>, RecordingAffordance<double>> pipeline(
      FixedPerception<double>{w.truth});
  struct Case {
    const char* text;
    gmap::ContactMode action;
  };
  // The parts are ajar at s = 0.1: opening pulls, closing pushes, "close to 30%" opens (pulls).
  for (const Case c : {Case{"open the left door", gmap::ContactMode::pull},
                       Case{"close the left door", gmap::ContactMode::push},
                       Case{"open door 1 by 20%", gmap::ContactMode::pull},
                       Case{"close the left door to 30%", gmap::ContactMode::pull}}) {
    pipeline.affordance().actions.clear();
    const auto r = pipeline.run(w.cloud, gmap::Command::parse(c.text));
    EXPECT_EQ(r.action, c.action) << c.text;
    EXPECT_EQ(r.action, gmap::commanded_action(r.joint.state, r.s_target)) << c.text;
    ASSERT_FALSE(pipeline.affordance().actions.empty());
    for (const auto a : pipeline.affordance().actions) EXPECT_EQ(a, c.action) << c.text;
  }
  // Already at the commanded state: nothing to push or pull.
  gmap::Perception<double> at_half = w.truth;
  for (auto& p : at_half.parts) p.joint.state = 0.5;
  gmap::Pipeline<double, FixedPerception<double>> p2(FixedPerception<double>{at_half});
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { p2.run(w.cloud, gmap::Command::parse("open the left door to 50%")); }, "Pipeline::run",
      "already at the commanded state s = 0.5");
}

TEST(PipelineTest, GroundTruthPerceptionIsAPerceptionPolicy) {
  static_assert(gmap::PerceptionPolicy<gmap::GroundTruthPerception<double>, double>);
  static_assert(gmap::PerceptionPolicy<FixedPerception<float>, float>);
  static_assert(gmap::AffordancePolicy<gmap::GeometricAffordance<float>, float>);
  static_assert(gmap::AffordancePolicy<TurningAffordance, double>);
  static_assert(!gmap::PerceptionPolicy<TurningAffordance, double>);
  static_assert(!gmap::AffordancePolicy<FixedPerception<double>, double>);
  const World<double> w(gmap::scene::Category::storage_furniture, 2, 2000);
  gmap::scene::PointCloudSample<double> sample;
  sample.points = w.cloud;
  sample.seg_label = w.truth.part_label;
  for (const auto& p : w.truth.parts) {
    gmap::scene::JointGroundTruth<double> g;
    g.semantic = p.semantic;
    g.params = p.joint;
    sample.parts.push_back(g);
  }
  gmap::GroundTruthPerception<double> truth(sample);
  const gmap::Segmentation<double> seg = truth.segment(w.cloud);
  EXPECT_EQ(seg.part_label, w.truth.part_label);
  EXPECT_EQ(seg.instances(), int(w.truth.parts.size()));
  EXPECT_EQ(seg.features.rows(), w.cloud.rows());
  EXPECT_EQ(seg.features.cols(), 0);
  const gmap::Perception<double> p = gmap::perceive(truth, w.cloud);
  ASSERT_EQ(p.parts.size(), w.truth.parts.size());
  for (std::size_t k = 0; k < p.parts.size(); ++k) {
    EXPECT_EQ(p.parts[k].semantic, w.truth.parts[k].semantic);
    EXPECT_LT((p.parts[k].joint.axis - w.truth.parts[k].joint.axis.normalized()).norm(), 1e-12);
    EXPECT_EQ(p.parts[k].joint.state, w.truth.parts[k].joint.state);
  }
  // The pipeline with it finds the same as with the user's FixedPerception.
  gmap::Pipeline<double, gmap::GroundTruthPerception<double>> a{truth};
  gmap::Pipeline<double, FixedPerception<double>> b(FixedPerception<double>{w.truth});
  const auto cmd = gmap::Command::parse("open the left door to 80%");
  const auto ra = a.run(w.cloud, cmd), rb = b.run(w.cloud, cmd);
  EXPECT_EQ(ra.part, rb.part);
  EXPECT_EQ(ra.found, rb.found);
  EXPECT_TRUE(ra.T_contact.isApprox(rb.T_contact, 1e-12));
  // κ out of range, another cloud.
  gmap::test::expect_error(
      [&] { truth.estimate_joint(w.cloud, seg, 0); }, "GroundTruthPerception::estimate_joint",
      "kappa = 0 is outside [1, " + std::to_string(w.truth.parts.size()) + "]");
  gmap::test::expect_error([&] { truth.estimate_joint(w.cloud, seg, seg.instances() + 1); },
                           "GroundTruthPerception::estimate_joint", "is outside [1, ");
  gmap::test::expect_error([&] { truth.segment(Cloud<double>(w.cloud.topRows(10))); },
                           "GroundTruthPerception::segment", "has 10 points but the sample had");
}

// GeometricAffordance's leverage, written out here: revolute = distance from the hinge line;
// prismatic = (p − c)·o − ½ |(p − c)⊥| with c the part's centroid; prepare() only caches c.
TEST(PipelineTest, GeometricAffordanceScoresTheLeverage) {
  Cloud<double> c(5, 3);
  c << 0, 0, 0,  //
      1, 0, 0,   //
      1, 2, 0,   //
      3, 0, 1,   //
      5, 5, 5;
  gmap::Segmentation<double> seg;
  seg.part_label = {0, 1, 1, 1, 2};
  seg.semantic = {"drawer", "door"};
  gmap::Joint<double> slide;
  slide.type = gmap::JointType::prismatic;
  slide.axis = Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d centroid(5.0 / 3, 2.0 / 3, 1.0 / 3);
  gmap::GeometricAffordance<double> a;
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  EXPECT_TRUE(a.propose(c, seg, slide, 2, gmap::ContactMode::pull).empty());
  for (Eigen::Index i : {1, 2, 3}) {
    const Eigen::Vector3d d = c.row(i).transpose() - centroid;
    const double expected = d.z() - 0.5 * std::hypot(d.x(), d.y());
    EXPECT_NEAR(a.score(c, seg, slide, i, I, gmap::ContactMode::pull), expected, 1e-12);
  }
  a.prepare(c, seg, slide, 1, gmap::ContactMode::push);
  const Eigen::Vector3d d3 = c.row(3).transpose() - centroid;
  EXPECT_NEAR(a.score(c, seg, slide, 3, I, gmap::ContactMode::push),
              d3.z() - 0.5 * std::hypot(d3.x(), d3.y()), 1e-12);
  // Another part of the same cloud is not served from the cache (its centroid is the point).
  EXPECT_NEAR(a.score(c, seg, slide, 4, I, gmap::ContactMode::pull), 0.0, 1e-12);
  gmap::Joint<double> hinge;
  hinge.axis = Eigen::Vector3d::UnitY();
  hinge.origin = Eigen::Vector3d(1, 0, 0);
  EXPECT_NEAR(a.score(c, seg, hinge, 3, I, gmap::ContactMode::pull), std::sqrt(5.0), 1e-12);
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
  expect_error([&] { p1.run(w.cloud, cmd); },
               "the segmentation labels 1999 points but the cloud has 2000; the policy must label "
               "every point");
  // A label beyond the instances (κ out of range).
  gmap::Perception<double> bad_label = w.truth;
  bad_label.part_label[7] = int(w.truth.parts.size()) + 1;
  gmap::Pipeline<double, FixedPerception<double>> p1b(FixedPerception<double>{bad_label});
  expect_error([&] { p1b.run(w.cloud, cmd); },
               "point 7 has part label " + std::to_string(w.truth.parts.size() + 1) +
                   " but the segmentation has " + std::to_string(w.truth.parts.size()) +
                   " instances");
  bad_label.part_label[7] = -1;
  gmap::Pipeline<double, FixedPerception<double>> p1c(FixedPerception<double>{bad_label});
  expect_error([&] { p1c.run(w.cloud, cmd); }, "point 7 has part label -1");
  // Features without one row per point.
  struct ShortFeatures : FixedPerception<double> {
    using FixedPerception<double>::FixedPerception;
    gmap::Segmentation<double> segment(const Cloud<double>& c) {
      auto s = FixedPerception<double>::segment(c);
      s.features.conservativeResize(10, 2);
      return s;
    }
  };
  gmap::Pipeline<double, ShortFeatures> p1d(ShortFeatures{w.truth});
  expect_error([&] { p1d.run(w.cloud, cmd); }, "10 feature rows for 2000 points");
  gmap::Perception<double> bad_axis = w.truth;
  bad_axis.parts[0].joint.axis.setZero();
  gmap::Pipeline<double, FixedPerception<double>> p2(FixedPerception<double>{bad_axis});
  expect_error([&] { p2.run(w.cloud, cmd); }, "joint axis is zero");
  Cloud<double> nan = w.cloud;
  nan(5, 1) = std::nan("");
  gmap::Pipeline<double, FixedPerception<double>> p3(FixedPerception<double>{w.truth});
  expect_error([&] { p3.run(nan, cmd); }, "NaN");
  expect_error([&] { p3.run(Cloud<double>(0, 3), cmd); }, "empty cloud");
  // Non-finite scores, with and without proposals.
  struct NanScore : RecordingAffordance<double> {
    double score(const Cloud<double>&, const gmap::Segmentation<double>&,
                 const gmap::Joint<double>&, Eigen::Index, const Eigen::Matrix3d&,
                 gmap::ContactMode) {
      return std::nan("");
    }
  };
  gmap::Pipeline<double, FixedPerception<double>, NanScore> p4(FixedPerception<double>{w.truth});
  expect_error([&] { p4.run(w.cloud, cmd); },
               "(geometric grasp rotation) is nan; score() must return finite scores");
  // Proposals that are not rotations: a scaled one, a reflection, NaN.
  struct BadProposal {
    Eigen::Matrix3d R;
    std::vector<Eigen::Matrix3d> propose(const Cloud<double>&, const gmap::Segmentation<double>&,
                                         const gmap::Joint<double>&, Eigen::Index,
                                         gmap::ContactMode) {
      return {Eigen::Matrix3d::Identity(), R};
    }
    double score(const Cloud<double>&, const gmap::Segmentation<double>&,
                 const gmap::Joint<double>&, Eigen::Index, const Eigen::Matrix3d&,
                 gmap::ContactMode) {
      return 1.0;
    }
  };
  for (const Eigen::Matrix3d& R : {Eigen::Matrix3d(1.01 * Eigen::Matrix3d::Identity()),
                                   Eigen::Matrix3d(Eigen::Vector3d(1, 1, -1).asDiagonal()),
                                   Eigen::Matrix3d(Eigen::Matrix3d::Constant(std::nan("")))}) {
    gmap::Pipeline<double, FixedPerception<double>, BadProposal> p(FixedPerception<double>{w.truth},
                                                                   BadProposal{R});
    expect_error([&] { p.run(w.cloud, cmd); }, "is not a rotation (max |RᵀR − I| = ");
    expect_error([&] { p.run(w.cloud, cmd); }, "must return proper rotation matrices");
  }
  // A float network's rotation (orthonormal to ~1e-7) is accepted in double.
  const Eigen::Matrix3d Rf = Eigen::AngleAxisf(0.3f, Eigen::Vector3f(1, 2, 3).normalized())
                                 .toRotationMatrix()
                                 .cast<double>();
  gmap::Pipeline<double, FixedPerception<double>, BadProposal> pf(FixedPerception<double>{w.truth},
                                                                  BadProposal{Rf});
  EXPECT_NO_THROW(pf.run(w.cloud, cmd));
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
  // Options out of range, each alone, are refused before the perception runs.
  const std::string bad_options =
      "options need max_candidates ≥ 1, candidate_fraction in (0, 1] and normal_neighbours ≥ 3";
  for (int k = 0; k < 5; ++k) {
    gmap::Pipeline<double, FixedPerception<double>> p6(FixedPerception<double>{w.truth});
    auto& o = p6.options();
    if (k == 0) o.max_candidates = 0;
    if (k == 1) o.candidate_fraction = 0;
    if (k == 2) o.candidate_fraction = 1.5;
    if (k == 3) o.candidate_fraction = std::nan("");
    if (k == 4) o.normal_neighbours = 2;
    SCOPED_TRACE(k);
    expect_error([&] { p6.run(w.cloud, cmd); }, bad_options);
  }
  // The closed ends of the ranges are accepted.
  gmap::Pipeline<double, FixedPerception<double>> p7(FixedPerception<double>{w.truth});
  p7.options().max_candidates = 1;
  p7.options().candidate_fraction = 1;
  p7.options().normal_neighbours = 3;
  EXPECT_NO_THROW(p7.run(w.cloud, cmd));
}

}  // namespace

// Every member of the class templates compiles (STYLE R10).
template class gmap::Pipeline<float, FixedPerception<float>>;
template class gmap::Pipeline<double, FixedPerception<double>, RecordingAffordance<double>>;
template class gmap::GroundTruthPerception<float>;
template class gmap::GeometricAffordance<double>;
