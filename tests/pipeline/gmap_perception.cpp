// Tests of gmap/pipeline/gmap_perception.hpp and gmap_affordance.hpp: the learned policies'
// contracts (labels for every point, features of the network's width, a joint per instance,
// proposals that are rotations, scores in (0, 1)), their errors, and gmap::Pipeline end to end
// with randomly initialised networks: every run either returns a plan-or-not result whose
// fields fit the cloud, or a documented gmap::runtime_error (no part matches the command, the
// part is already there) — never another failure.
#include "gmap/pipeline/gmap_perception.hpp"

#include <gtest/gtest.h>

#include "error_check.hpp"
#include "gmap/pipeline/gmap_affordance.hpp"
#include "gmap/pipeline/pipeline.hpp"
#include "model/mesh_sample.hpp"
#include "model/model_check.hpp"

namespace {

using Net = gmap::model::Gmap<float>;

gmap::PointCloud<float> cabinet_cloud(Eigen::Index n = 2000) {
  const auto s = gmap::test_model::mesh_sample(gmap::scene::Category::storage_furniture, 3, n);
  // In front of a camera at the origin looking along +z: the object 2 m away.
  gmap::PointCloud<float> c = s.points.cast<float>();
  c.col(2).array() += 2.0f;
  return c;
}

}  // namespace

template class gmap::GmapPerception<float>;
template class gmap::GmapAffordance<float>;

TEST(GmapPerception, SegmentsEveryPointAndEstimatesEachInstance) {
  auto cfg = gmap::test_model::micro_config();
  cfg.min_instance_points = 20;
  auto net = std::make_shared<Net>(cfg, 2);
  gmap::GmapPerception<float> perception(net);
  const auto cloud = cabinet_cloud();
  const auto seg = perception.segment(cloud);
  ASSERT_EQ(Eigen::Index(seg.part_label.size()), cloud.rows());
  EXPECT_EQ(seg.features.rows(), cloud.rows());
  EXPECT_EQ(seg.features.cols(), cfg.feature_dim());
  gmap::validate(seg, cloud.rows(), "test");
  for (int k = 1; k <= seg.instances(); ++k) {
    const auto j = perception.estimate_joint(cloud, seg, k);
    EXPECT_NEAR(j.axis.norm(), 1.0f, 1e-5f);
    EXPECT_GE(j.state, 0.0f);
    EXPECT_LE(j.state, 1.0f);
    EXPECT_GT(j.range, 0.0f);
  }
  gmap::test::expect_error([&] { perception.estimate_joint(cloud, seg, seg.instances() + 1); },
                           "GmapPerception::estimate_joint", "is outside");
  gmap::GmapPerception<float> fresh(net);
  gmap::test::expect_error([&] { fresh.estimate_joint(cloud, seg, 1); },
                           "GmapPerception::estimate_joint", "call segment()");
  EXPECT_THROW(gmap::GmapPerception<float>(std::shared_ptr<Net>()), gmap::invalid_argument);
}

TEST(GmapAffordance, ProposesRotationsAndScoresThem) {
  auto net = std::make_shared<Net>(gmap::test_model::micro_config(), 4);
  const auto cloud = cabinet_cloud(800);
  gmap::Segmentation<float> seg;  // a hand-made part: the points with x > 0
  seg.part_label.resize(std::size_t(cloud.rows()));
  for (Eigen::Index i = 0; i < cloud.rows(); ++i) seg.part_label[std::size_t(i)] = cloud(i, 0) > 0;
  seg.semantic = {"door"};
  seg.features = gmap::test_model::random_cloud<float>(cloud.rows() * 3, 5)
                     .reshaped<Eigen::RowMajor>(cloud.rows(), 9)
                     .leftCols(net->config().feature_dim());
  gmap::GmapAffordance<float> afford(net, 5, 1);
  const gmap::Joint<float> joint;
  afford.prepare(cloud, seg, joint, 1, gmap::ContactMode::pull);
  Eigen::Index part_point = 0;
  while (seg.part_label[std::size_t(part_point)] != 1) ++part_point;
  const auto R = afford.propose(cloud, seg, joint, part_point, gmap::ContactMode::pull);
  ASSERT_EQ(R.size(), 5u);
  for (const auto& r : R) {
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3f::Identity()).cwiseAbs().maxCoeff(), 1e-5f);
    EXPECT_NEAR(r.determinant(), 1.0f, 1e-5f);
    const float s = afford.score(cloud, seg, joint, part_point, r, gmap::ContactMode::pull);
    EXPECT_GT(s, 0.0f);
    EXPECT_LT(s, 1.0f);
  }
  // A rotation that is not cached is scored by the head: the same value as a direct evaluation.
  const Eigen::Matrix3f I = Eigen::Matrix3f::Identity();
  const float s_id = afford.score(cloud, seg, joint, part_point, I, gmap::ContactMode::push);
  gmap::RowMatrix<float> R9 = gmap::RowMatrix<float>::Zero(1, 9);
  R9(0, 0) = R9(0, 4) = R9(0, 8) = 1;
  gmap::model::AffordNet<float>::ScoreCache sc;
  const int act[1] = {0};
  const float logit = net->afford().score(seg.features.row(part_point), R9, act, sc)(0, 0);
  EXPECT_NEAR(s_id, 1.0f / (1.0f + std::exp(-logit)), 1e-6f);
  Eigen::Index static_point = 0;
  while (seg.part_label[std::size_t(static_point)] != 0) ++static_point;
  gmap::test::expect_error(
      [&] { afford.propose(cloud, seg, joint, static_point, gmap::ContactMode::pull); },
      "GmapAffordance::propose", "is not a point of the part");
  seg.features.resize(0, 0);
  gmap::test::expect_error([&] { afford.prepare(cloud, seg, joint, 1, gmap::ContactMode::pull); },
                           "GmapAffordance::prepare", "features");
  // The constructor refuses a null network and fewer than one proposal per point.
  const std::string need = "need a network and proposals >= 1";
  gmap::test::expect_error([&] { gmap::GmapAffordance<float>(nullptr, 5); }, "GmapAffordance",
                           need);
  gmap::test::expect_error([&] { gmap::GmapAffordance<float>(net, 0); }, "GmapAffordance", need);
  gmap::test::expect_error([&] { gmap::GmapAffordance<float>(net, -3); }, "GmapAffordance", need);
  EXPECT_NO_THROW(gmap::GmapAffordance<float>(net, 1));
}

TEST(GmapPipeline, RunsEndToEndWithRandomNetworks) {
  const auto cloud = cabinet_cloud();
  int returned = 0, refused = 0;
  for (std::uint64_t seed = 0; seed < 6; ++seed) {
    auto cfg = gmap::test_model::micro_config();
    cfg.min_instance_points = 20;
    auto net = std::make_shared<Net>(cfg, seed);
    using P = gmap::Pipeline<float, gmap::GmapPerception<float>, gmap::GmapAffordance<float>>;
    P pipeline(gmap::GmapPerception<float>(net), gmap::GmapAffordance<float>(net, 2, seed));
    try {
      const auto r = pipeline.run(cloud, gmap::Command::parse("open the door to 80%"));
      ++returned;
      ASSERT_EQ(Eigen::Index(r.segmentation.part_label.size()), cloud.rows());
      EXPECT_EQ(r.segmentation.features.rows(), cloud.rows());
      EXPECT_EQ(int(r.perception.parts.size()), r.segmentation.instances());
      EXPECT_EQ(r.action, gmap::commanded_action(r.joint.state, r.s_target));
      EXPECT_GT(r.part_points, 0);
      if (r.found) {
        EXPECT_FALSE(r.plan.waypoints.empty());
      }
    } catch (const gmap::runtime_error& e) {
      ++refused;  // e.g. no part of this random segmentation is a door
      EXPECT_EQ(std::string(e.what()).rfind("[gmap] ", 0), 0u) << e.what();
    }
  }
  std::printf("random networks: %d runs returned a result, %d were refused\n", returned, refused);
  EXPECT_EQ(returned + refused, 6);
  EXPECT_GE(returned, 1) << "no random network reached the planner; pick other seeds";
}
