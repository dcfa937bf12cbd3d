/// @file
/// The per-sample pipeline of gmap-data (shared with benchmarks/scene): random joint states,
/// a random viewpoint in front of the object, Embree rendering, depth noise, N points with
/// labels and ground truth, and the conversion to the on-disk record.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "gmap/io/dataset.hpp"
#include "gmap/io/ply.hpp"
#include "gmap/scene/depth_camera.hpp"
#include "gmap/scene/detail/generator_random.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"
#include "gmap/scene/point_cloud_sample.hpp"
#include "gmap/scene/raycast_embree.hpp"
#include "part_collisions.hpp"

namespace gmap_data {

using Object = gmap::scene::ArticulatedObject<double>;
using Iso3 = Eigen::Isometry3d;

/// Rendering settings common to generate and render.
struct RenderOptions {
  Eigen::Index points = 8192;
  gmap::scene::PinholeCamera<double> camera;
  gmap::scene::DepthNoise<double> noise;
  gmap::scene::ViewpointRange<double> view;
  int max_attempts = 8;  ///< viewpoints tried before a sample is given up (object out of view)
};

/// The object's front direction as a yaw about +z: the horizontal direction in which its movable
/// parts move when they start to open (sum over joints of the displacement of the child link's
/// bounding-box centre from s = 0 to s = 0.05). Generated objects give 0 (+x); PartNet-Mobility
/// objects whatever their modelling frame makes it. Falls back to 0 if nothing moves sideways.
inline double front_yaw(const Object& obj) {
  using namespace gmap::scene;
  Eigen::VectorXd s0 = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
  const Eigen::VectorXd q0 = joint_positions_from_states(obj, s0);
  const auto T0 = forward_kinematics(obj, q0);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t j = 0; j < obj.joints.size(); ++j) {
    const auto& J = obj.joints[j];
    if (!is_movable(J.type) || J.type == ArticulationType::continuous) continue;
    if (!(J.upper > J.lower)) continue;
    Eigen::VectorXd s = s0;
    s[Eigen::Index(j)] = 0.05;
    const auto T1 = forward_kinematics(obj, joint_positions_from_states(obj, s));
    const auto& link = obj.links[std::size_t(J.child)];
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    bool any = false;
    for (const auto& m : link.meshes)
      if (m.V.rows() > 0) {
        lo = lo.cwiseMin(m.V.colwise().minCoeff().transpose());
        hi = hi.cwiseMax(m.V.colwise().maxCoeff().transpose());
        any = true;
      }
    const Eigen::Vector3d c = any ? Eigen::Vector3d(0.5 * (lo + hi)) : Eigen::Vector3d::Zero();
    // Displacement of every link of the subtree is the same rigid motion; the child is enough.
    sum += T1[std::size_t(J.child)] * c - T0[std::size_t(J.child)] * c;
  }
  if (std::hypot(sum.x(), sum.y()) < 1e-9) return 0.0;
  return std::atan2(sum.y(), sum.x());
}

/// Renders one sample of `obj`: joint states s ~ U[0, 1] per movable joint, a viewpoint from
/// opts.view around `yaw`, noise and N points. Everything is a function of `sample_seed`.
/// With `parts` (built for `obj`), the states are drawn again while two parts would intersect
/// (draw_free_states), so that every sample is a pose the object can take.
/// @param[out] q  the joint vector used
/// @return false if no viewpoint of max_attempts saw the object
inline bool make_sample(gmap::scene::EmbreeRaycaster& rc, const Object& obj,
                        std::uint64_t sample_seed, const RenderOptions& opts, double yaw,
                        gmap::scene::DepthImage& image, gmap::scene::PointCloudSample<double>& out,
                        Eigen::VectorXd& q, PartCollisions* parts = nullptr) {
  using namespace gmap::scene;
  gmap::scene::detail::Rng rng(gmap::scene::detail::mix_seed(sample_seed, 1));
  Eigen::VectorXd s = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
  const auto draw = [&](Eigen::VectorXd& states) {
    for (std::size_t j = 0; j < obj.joints.size(); ++j)
      if (is_movable(obj.joints[j].type)) states[Eigen::Index(j)] = rng.uniform();
  };
  if (parts)
    draw_free_states(obj, *parts, draw, s);
  else
    draw(s);
  q = joint_positions_from_states(obj, s);
  const auto T = forward_kinematics(obj, q);
  const auto [center, radius] = bounding_sphere(obj, T);
  ViewpointRange<double> view = opts.view;
  view.front_yaw = yaw;
  for (int attempt = 0; attempt < opts.max_attempts; ++attempt) {
    const std::uint64_t vseed =
        gmap::scene::detail::mix_seed(sample_seed, 100 + std::uint64_t(attempt));
    const Iso3 T_camera_object = random_viewpoint<double>(center, radius, vseed, view);
    try {
      render_point_cloud(rc, obj, q, T_camera_object, opts.camera, opts.noise, opts.points, vseed,
                         image, out, 1);
      return true;
    } catch (const gmap::runtime_error&) {
      // No valid pixel from this viewpoint: try the next one.
    }
  }
  return false;
}

/// The on-disk record of a sample.
inline gmap::io::SampleRecord to_record(const gmap::scene::PointCloudSample<double>& s,
                                        const std::string& instance, const std::string& category,
                                        const Eigen::VectorXd& q) {
  gmap::io::SampleRecord r;
  r.instance = instance;
  r.category = category;
  r.points = s.points.cast<float>();
  r.seg_label.assign(s.seg_label.begin(), s.seg_label.end());
  r.movable_label.assign(s.movable_label.begin(), s.movable_label.end());
  for (std::size_t k = 0; k < s.parts.size(); ++k) {
    const auto& g = s.parts[k];
    gmap::io::PartRecord p;
    p.label = int(k) + 1;
    p.link_name = g.link_name;
    p.joint_name = g.name;
    p.semantic = g.semantic;
    p.type = g.params.type;
    p.axis = g.params.axis;
    p.position = g.params.origin;
    p.state = g.params.state;
    p.range = g.params.range;
    r.parts.push_back(p);
  }
  r.camera.width = s.camera.width;
  r.camera.height = s.camera.height;
  r.camera.fx = s.camera.fx, r.camera.fy = s.camera.fy;
  r.camera.cx = s.camera.cx, r.camera.cy = s.camera.cy;
  r.camera.T_camera_object = s.T_camera_object.matrix();
  r.valid_pixels = s.valid_pixels;
  r.with_replacement = s.with_replacement;
  r.joint_state_q.assign(q.data(), q.data() + q.size());
  return r;
}

/// Writes DIR/<sample>/cloud.ply, coloured by part label (grey: static body).
inline void write_part_ply(const std::filesystem::path& file, const gmap::io::SampleRecord& r) {
  static const unsigned char palette[8][3] = {{230, 25, 75},  {60, 180, 75},  {0, 130, 200},
                                              {245, 130, 48}, {145, 30, 180}, {70, 240, 240},
                                              {240, 50, 230}, {210, 245, 60}};
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> C(r.points.rows(), 3);
  for (Eigen::Index i = 0; i < C.rows(); ++i) {
    const std::int64_t l = r.seg_label[std::size_t(i)];
    for (int k = 0; k < 3; ++k)
      C(i, k) = l <= 0 ? std::uint8_t(150) : std::uint8_t(palette[std::size_t(l - 1) % 8][k]);
  }
  gmap::io::write_ply(file.string(), r.points, C);
}

}  // namespace gmap_data
