// A labelled training sample of a procedural object without a renderer: random joint states,
// surface points (scene::MeshSampler), instance labels (scene::part_labels) and the true joints.
#pragma once

#include <random>
#include <vector>

#include "gmap/kinematics/joint.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"
#include "gmap/scene/mesh_sampling.hpp"
#include "gmap/scene/point_cloud_sample.hpp"
#include "gmap/scene/procedural_generator.hpp"

namespace gmap::test_model {

struct MeshSample {
  RowMatrix<double> points;           ///< n × 3, object frame
  std::vector<int> labels;            ///< n instance labels
  std::vector<Joint<double>> joints;  ///< per part k − 1
  std::vector<JointType> types;
};

/// Object `seed` of category `c` with states in [0.3, 0.9] (so parts stand out), n points.
inline MeshSample mesh_sample(scene::Category c, std::uint64_t seed, Eigen::Index n) {
  using Iso3 = Eigen::Isometry3d;
  const auto obj = scene::generate_object<double>(c, seed);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.3, 0.9);
  Eigen::VectorXd s = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
  for (std::size_t j = 0; j < obj.joints.size(); ++j)
    if (scene::is_movable(obj.joints[j].type)) s[Eigen::Index(j)] = u(rng);
  const Eigen::VectorXd q = scene::joint_positions_from_states(obj, s);
  const std::vector<Iso3> T = scene::forward_kinematics(obj, q);
  MeshSample out;
  Eigen::VectorXi link;
  scene::MeshSampler<double>(obj).sample(T, n, seed, out.points, link);
  const std::vector<int> link_label = scene::part_labels(obj);
  out.labels.resize(std::size_t(n));
  for (Eigen::Index i = 0; i < n; ++i)
    out.labels[std::size_t(i)] = link_label[std::size_t(link(i))];
  std::vector<scene::JointGroundTruth<double>> gt;
  scene::joint_ground_truth(obj, T, q, Iso3::Identity(), gt);
  for (const auto& g : gt) {
    out.joints.push_back(g.params);
    out.types.push_back(g.params.type);
  }
  return out;
}

}  // namespace gmap::test_model
