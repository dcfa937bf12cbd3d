// A regression guard on the shipped GMAP-Tiny weights (data/weights/gmap-tiny.safetensors): they
// load with their config, and on fixed rendered samples of generated objects (virtual D435-like
// camera, as the training data) Seg-Net's instance mIoU and Para-Net's axis error on the true
// part masks stay within the margins stated below of what the shipped step measured when it was
// exported (data/weights/README.md). The measures are computed from the model every run.
#include <gtest/gtest.h>

#include <filesystem>

#include "gmap/metrics/instance_iou.hpp"
#include "gmap/metrics/joint_errors.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/scene/depth_camera.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"
#include "gmap/scene/point_cloud_sample.hpp"
#include "gmap/scene/procedural_generator.hpp"
#include "gmap/scene/raycast_embree.hpp"

namespace {

const std::filesystem::path weights =
    std::filesystem::path(GMAP_SOURCE_DIR) / "data/weights/gmap-tiny.safetensors";

struct Measured {
  double miou = 0, axis_deg = 0;
  int parts = 0;
};

// Samples of objects `seeds` of `category`, states 0.5, rendered from the front, 2048 points.
Measured measure(gmap::model::Gmap<float>& net, gmap::scene::Category category,
                 std::initializer_list<std::uint64_t> seeds) {
  Measured m;
  int samples = 0;
  gmap::scene::EmbreeRaycaster rc;
  for (const auto seed : seeds) {
    const auto obj = gmap::scene::generate_object<double>(category, seed);
    Eigen::VectorXd s = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
    for (std::size_t j = 0; j < obj.joints.size(); ++j)
      if (gmap::scene::is_movable(obj.joints[j].type)) s[Eigen::Index(j)] = 0.5;
    const Eigen::VectorXd q = gmap::scene::joint_positions_from_states(obj, s);
    const auto T = gmap::scene::forward_kinematics(obj, q);
    const auto [center, radius] = gmap::scene::bounding_sphere(obj, T);
    gmap::scene::ViewpointRange<double> view;
    view.azimuth_max = 0.3;
    const auto T_co = gmap::scene::random_viewpoint<double>(center, radius, seed, view);
    gmap::scene::PinholeCamera<double> camera;
    gmap::scene::DepthNoise<double> noise;
    gmap::scene::DepthImage image;
    gmap::scene::PointCloudSample<double> sample;
    gmap::scene::render_point_cloud(rc, obj, q, T_co, camera, noise, 2048, seed, image, sample);
    const gmap::PointCloud<float> cloud = sample.points.cast<float>();
    const auto seg = net.segment(cloud);
    m.miou += gmap::metrics::instance_miou(seg.part_label, sample.seg_label).miou;
    ++samples;
    std::vector<int> kappas;
    std::vector<Eigen::Index> count(sample.parts.size() + 1, 0);
    for (int l : sample.seg_label) ++count[std::size_t(l)];
    for (std::size_t k = 1; k <= sample.parts.size(); ++k)
      if (count[k] >= 8) kappas.push_back(int(k));
    if (kappas.empty()) continue;
    auto truth = seg;
    truth.part_label = sample.seg_label;
    const auto joints = net.estimate_joints(truth, kappas);
    for (std::size_t b = 0; b < kappas.size(); ++b) {
      const auto& g = sample.parts[std::size_t(kappas[b] - 1)].params;
      m.axis_deg += gmap::metrics::axis_angle_error_deg(joints[b].axis.cast<double>(), g.axis);
      ++m.parts;
    }
  }
  m.miou /= samples;
  if (m.parts) m.axis_deg /= m.parts;
  return m;
}

}  // namespace

TEST(ShippedWeights, LoadWithTheirConfigAndKeepTheirAccuracy) {
  ASSERT_TRUE(std::filesystem::exists(weights)) << weights;
  auto net = gmap::model::Gmap<float>::from_file(weights);
  EXPECT_EQ(net.config(), gmap::model::Config::tiny());
  const Measured storage =
      measure(net, gmap::scene::Category::storage_furniture, {101, 102, 103, 104});
  const Measured micro = measure(net, gmap::scene::Category::microwave, {101, 102, 103, 104});
  std::printf("storage furniture: mIoU %.3f, axis %.1f deg over %d parts\n", storage.miou,
              storage.axis_deg, storage.parts);
  std::printf("microwave: mIoU %.3f, axis %.1f deg over %d parts\n", micro.miou, micro.axis_deg,
              micro.parts);
  // Stated at export (data/weights/README.md), minus a margin for the renderer's noise.
  EXPECT_GE(storage.miou, GMAP_SHIPPED_MIN_MIOU_STORAGE);
  EXPECT_LE(storage.axis_deg, GMAP_SHIPPED_MAX_AXIS_STORAGE);
  EXPECT_GE(micro.miou, GMAP_SHIPPED_MIN_MIOU_MICROWAVE);
  EXPECT_LE(micro.axis_deg, GMAP_SHIPPED_MAX_AXIS_MICROWAVE);
}
