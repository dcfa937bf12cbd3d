// gmap::Pipeline with the learned policies (GmapPerception + GmapAffordance on the shipped
// GMAP-Tiny weights) run from several user threads at once, each thread with its own pipeline
// and network (model::Gmap keeps its inference workspace, so an instance is not shared between
// threads; see its header): every result equals the serial result. Run under TSan by
// scripts/test_sanitizers.sh.
#include <gtest/gtest.h>

#include <filesystem>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "gmap/pipeline/gmap_affordance.hpp"
#include "gmap/pipeline/gmap_perception.hpp"
#include "gmap/pipeline/pipeline.hpp"
#include "model/mesh_sample.hpp"

namespace {

using Pipe = gmap::Pipeline<float, gmap::GmapPerception<float>, gmap::GmapAffordance<float>>;
const std::filesystem::path kWeights =
    std::filesystem::path(GMAP_SOURCE_DIR) / "data/weights/gmap-tiny.safetensors";

gmap::PointCloud<float> cloud_of(int k) {
  const auto c =
      k % 2 ? gmap::scene::Category::storage_furniture : gmap::scene::Category::microwave;
  const auto s = gmap::test_model::mesh_sample(c, std::uint64_t(10 + k), 2048);
  gmap::PointCloud<float> p = s.points.cast<float>();
  p.col(2).array() += 2.0f;  // 2 m in front of a camera at the origin
  return p;
}

struct Outcome {
  std::string error;  // the runtime_error's message when the pipeline refused
  std::vector<int> labels;
  Eigen::Vector3f axis = Eigen::Vector3f::Zero();
  float state = 0;
  bool found = false;
  std::size_t waypoints = 0;
  Eigen::Vector3f first = Eigen::Vector3f::Zero();
};

Outcome run_one(Pipe& pipe, const gmap::PointCloud<float>& cloud) {
  Outcome o;
  try {
    const auto r = pipe.run(cloud, gmap::Command::parse("open the door to 80%"));
    o.labels = r.segmentation.part_label;
    o.axis = r.joint.axis;
    o.state = r.joint.state;
    o.found = r.found;
    o.waypoints = r.plan.waypoints.size();
    if (!r.plan.waypoints.empty()) o.first = r.plan.waypoints.front().T_world_ee.translation();
  } catch (const gmap::runtime_error& e) {
    o.error = e.what();
  }
  return o;
}

Pipe make_pipeline() {
  auto net =
      std::make_shared<gmap::model::Gmap<float>>(gmap::model::Gmap<float>::from_file(kWeights));
  return Pipe(gmap::GmapPerception<float>(net), gmap::GmapAffordance<float>(net, 8, 1));
}

}  // namespace

TEST(PipelineConcurrency, OnePipelinePerThreadEqualsSerialRuns) {
  constexpr int kThreads = 3, kClouds = 2;
  std::vector<gmap::PointCloud<float>> clouds;
  for (int k = 0; k < kThreads * kClouds; ++k) clouds.push_back(cloud_of(k));
  std::vector<Outcome> serial;
  {
    Pipe pipe = make_pipeline();
    for (const auto& c : clouds) serial.push_back(run_one(pipe, c));
  }
  std::vector<Outcome> concurrent(clouds.size());
  std::vector<std::thread> users;
  for (int t = 0; t < kThreads; ++t)
    users.emplace_back([&, t] {
      Pipe pipe = make_pipeline();
      for (int k = 0; k < kClouds; ++k) {
        const std::size_t i = std::size_t(t * kClouds + k);
        concurrent[i] = run_one(pipe, clouds[i]);
      }
    });
  for (auto& u : users) u.join();
  int planned = 0;
  for (std::size_t i = 0; i < clouds.size(); ++i) {
    SCOPED_TRACE("cloud " + std::to_string(i));
    const Outcome &a = serial[i], &b = concurrent[i];
    EXPECT_EQ(a.error, b.error);
    EXPECT_EQ(a.labels, b.labels);
    EXPECT_EQ(a.axis, b.axis);
    EXPECT_EQ(a.state, b.state);
    EXPECT_EQ(a.found, b.found);
    EXPECT_EQ(a.waypoints, b.waypoints);
    EXPECT_EQ(a.first, b.first);
    planned += a.found;
  }
  // The comparison means something only if the pipeline got somewhere on these clouds.
  EXPECT_GE(planned, 1) << "no cloud reached a plan; choose other clouds";
}
