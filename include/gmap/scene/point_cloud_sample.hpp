/// @file
/// gmap::scene::render_point_cloud / sample_point_cloud: from a posed object and a depth image to
/// one GMAP training sample: N points in the camera frame, per point a part label (0 = the
/// static body, k = the k-th movable part) and a movable flag, and per movable part its GMAP
/// ground truth (gmap::Joint: type, o, u, s, L) in the cloud's (camera) frame.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <utility>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/depth_camera.hpp"
#include "gmap/scene/detail/generator_random.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"

namespace gmap::scene {

/// One sampled cloud with labels and ground truth.
template <class Scalar>
struct PointCloudSample {
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor> points;  ///< N×3, camera frame (m)
  std::vector<int> pixel;          ///< N source pixel indices (v·width + u)
  std::vector<int> link;           ///< N link indices the points lie on
  std::vector<int> seg_label;      ///< N part labels: 0 static, k ≥ 1 the part of parts[k−1]
  std::vector<int> movable_label;  ///< N flags: 1 if seg_label > 0
  std::vector<JointGroundTruth<Scalar>> parts;  ///< per movable joint (joint order), camera frame
  Iso3 T_camera_object = Iso3::Identity();      ///< object (base) frame to camera
  PinholeCamera<Scalar> camera;
  Eigen::Index valid_pixels = 0;  ///< valid depth pixels the points were drawn from
  bool with_replacement = false;  ///< true if valid_pixels < N (points repeat)
};

/// The part label of every link: 0 for links rigidly attached to the base, k for links whose
/// nearest movable ancestor joint (the joint above them, or above a fixed chain leading to them)
/// is the k-th movable joint in joint order. Helper links joined by fixed joints therefore share
/// their part's label.
/// @return #links labels
/// @throws gmap::invalid_argument if the joints do not form a tree (see scene::validate)
template <class Scalar>
std::vector<int> part_labels(const ArticulatedObject<Scalar>& obj) {
  validate(obj);
  std::vector<int> movable_rank(obj.joints.size(), 0);
  int k = 0;
  for (std::size_t j = 0; j < obj.joints.size(); ++j)
    if (is_movable(obj.joints[j].type)) movable_rank[j] = ++k;
  std::vector<int> label(obj.links.size(), 0);
  for (std::size_t l = 1; l < obj.links.size(); ++l) {
    int cur = int(l);
    while (cur != 0) {
      const int pj = obj.parent_joint(cur);
      if (movable_rank[std::size_t(pj)] > 0) {
        label[l] = movable_rank[std::size_t(pj)];
        break;
      }
      cur = obj.joints[std::size_t(pj)].parent;
    }
  }
  return label;
}

/// Samples N points from the valid pixels of `image`, back-projected into the camera frame: N
/// distinct pixels (partial Fisher–Yates) if there are at least N, otherwise N draws with
/// replacement (out.with_replacement = true). Labels come from the pixels' link ids through
/// `link_label` (part_labels). Fills points, pixel, link, seg_label, movable_label, camera,
/// valid_pixels and with_replacement; leaves parts and T_camera_object alone.
/// @param[in] N     number of points (≥ 1), 8192 by default in the tools
/// @param[in] seed  the choice of pixels is a function of the seed
/// @throws gmap::invalid_argument if N < 1, the image and camera sizes differ or a pixel's link
///         has no label
/// @throws gmap::runtime_error if the image has no valid pixel (the object is out of view)
template <class Scalar>
void sample_point_cloud(const DepthImage& image, const PinholeCamera<Scalar>& camera,
                        const std::vector<int>& link_label, Eigen::Index N, std::uint64_t seed,
                        PointCloudSample<Scalar>& out) {
  constexpr const char* fn = "scene::sample_point_cloud";
  if (N < 1) gmap::detail::raise<invalid_argument>(fn, "N = ", N, "; ask for at least one point");
  if (image.width != camera.width || image.height != camera.height ||
      image.depth.size() != std::size_t(image.width) * std::size_t(image.height))
    gmap::detail::raise<invalid_argument>(fn, "image is ", image.width, "×", image.height,
                                          " but the camera is ", camera.width, "×", camera.height);
  std::vector<int>& valid = out.pixel;  // reuse as the candidate list, then shrink to the chosen
  valid.clear();
  for (std::size_t i = 0; i < image.depth.size(); ++i)
    if (image.depth[i] > 0.f) valid.push_back(int(i));
  const Eigen::Index nv = Eigen::Index(valid.size());
  if (nv == 0)
    gmap::detail::raise<runtime_error>(fn,
                                       "the depth image has no valid pixel; the object is out "
                                       "of view: choose another viewpoint");
  out.valid_pixels = nv;
  out.with_replacement = nv < N;
  out.camera = camera;
  detail::Rng rng(detail::mix_seed(seed, 0x5a3e));
  if (nv >= N) {
    for (Eigen::Index i = 0; i < N; ++i) {
      const std::uint64_t j = std::uint64_t(i) + rng.index(std::uint64_t(nv - i));
      std::swap(valid[std::size_t(i)], valid[std::size_t(j)]);
    }
    valid.resize(std::size_t(N));
  } else {
    const std::vector<int> all = valid;
    valid.resize(std::size_t(N));
    for (Eigen::Index i = 0; i < N; ++i)
      valid[std::size_t(i)] = all[std::size_t(rng.index(std::uint64_t(nv)))];
  }
  out.points.resize(N, 3);
  out.link.resize(std::size_t(N));
  out.seg_label.resize(std::size_t(N));
  out.movable_label.resize(std::size_t(N));
  for (Eigen::Index i = 0; i < N; ++i) {
    const int p = valid[std::size_t(i)];
    const int u = p % image.width, v = p / image.width;
    const Scalar z = Scalar(image.depth[std::size_t(p)]);
    out.points.row(i) = (z * camera.ray(Scalar(u), Scalar(v))).transpose();
    const int l = image.link[std::size_t(p)];
    if (l < 0 || l >= int(link_label.size()))
      gmap::detail::raise<invalid_argument>(fn, "pixel ", p, " hit link ", l,
                                            " but link_label has ", link_label.size(),
                                            " entries; pass part_labels(obj)");
    out.link[std::size_t(i)] = l;
    out.seg_label[std::size_t(i)] = link_label[std::size_t(l)];
    out.movable_label[std::size_t(i)] = link_label[std::size_t(l)] > 0 ? 1 : 0;
  }
}

/// Poses `obj` at q, renders it from T_camera_object with `renderer` (EmbreeRaycaster or any type
/// with the same set_object / render members), applies `noise`, samples N points and fills the
/// ground truth of every movable joint in the camera frame.
/// @param[in,out] renderer  its scene is replaced by the posed object
/// @param[in,out] image     workspace depth image (reused between calls)
/// @param[in] max_threads   threads for rendering (1 inside an outer parallel loop)
/// @throws as forward_kinematics, the renderer, apply_depth_noise and sample_point_cloud
template <class Scalar, class Renderer, class DerivedQ>
void render_point_cloud(Renderer& renderer, const ArticulatedObject<Scalar>& obj,
                        const Eigen::MatrixBase<DerivedQ>& q,
                        const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_camera_object,
                        const PinholeCamera<Scalar>& camera, const DepthNoise<Scalar>& noise,
                        Eigen::Index N, std::uint64_t seed, DepthImage& image,
                        PointCloudSample<Scalar>& out, unsigned max_threads = 0) {
  std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>> T_object_link;
  forward_kinematics(obj, q, T_object_link);
  renderer.set_object(obj, T_object_link);
  renderer.render(camera, T_camera_object, image, max_threads);
  apply_depth_noise(image, noise, camera, detail::mix_seed(seed, 0xd3));
  sample_point_cloud(image, camera, part_labels(obj), N, seed, out);
  out.T_camera_object = T_camera_object;
  joint_ground_truth(obj, q, T_camera_object, out.parts);
}

/// The bounding sphere (centre of the axis-aligned box, half its diagonal) of the posed meshes.
/// @throws gmap::invalid_argument if the object has no vertices
template <class Scalar>
std::pair<Eigen::Matrix<Scalar, 3, 1>, Scalar> bounding_sphere(
    const ArticulatedObject<Scalar>& obj,
    const std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>>& T_object_link) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  Vec3 lo = Vec3::Constant(std::numeric_limits<Scalar>::max()), hi = -lo;
  bool any = false;
  for (std::size_t l = 0; l < obj.links.size() && l < T_object_link.size(); ++l)
    for (const auto& m : obj.links[l].meshes)
      for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
        const Vec3 p = T_object_link[l] * m.V.row(i).transpose();
        lo = lo.cwiseMin(p), hi = hi.cwiseMax(p), any = true;
      }
  if (!any)
    gmap::detail::raise<invalid_argument>("scene::bounding_sphere", "object '", obj.name,
                                          "' has no vertices");
  return {Scalar(0.5) * (lo + hi), Scalar(0.5) * (hi - lo).norm()};
}

}  // namespace gmap::scene
