/// @file
/// A virtual pinhole depth camera: intrinsics (RealSense-D435-like defaults, 640×480,
/// fx = fy = 615), the depth image a renderer fills (depth, per-pixel link id, incidence), a
/// seeded sim-to-real noise model (depth-dependent Gaussian, quantization, dropout at grazing
/// angles and at depth edges), back-projection, and random viewpoints in front of an object.
///
/// Camera frame: OpenCV (x right, y down, z forward, the optical axis). Pixel (u, v) with
/// u ∈ [0, width), v ∈ [0, height) looks along d = ((u − cx)/fx, (v − cy)/fy, 1); the depth of a
/// pixel is the z coordinate of the hit point, so p_camera = depth · d.
/// "In front of" an object: on the +x side of its base frame, which the procedural generator
/// defines as the side the doors open toward (PartNet-Mobility objects face their own +x too).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/scene/detail/generator_random.hpp"

namespace gmap::scene {

/// Pinhole intrinsics and the valid depth interval.
template <class Scalar>
struct PinholeCamera {
  int width = 640;   ///< pixels
  int height = 480;  ///< pixels
  Scalar fx = Scalar(615),
         fy = Scalar(615);  ///< focal lengths in pixels (D435 colour-aligned depth)
  Scalar cx = Scalar(319.5), cy = Scalar(239.5);  ///< principal point (pixel centres are integers)
  Scalar min_depth = Scalar(0.1);  ///< nearer hits read 0 (invalid), like the D435's minimum range
  Scalar max_depth = Scalar(10);   ///< farther hits read 0

  /// The ray direction of pixel (u, v) in the camera frame, scaled so that its z is 1.
  Eigen::Matrix<Scalar, 3, 1> ray(Scalar u, Scalar v) const {
    return {(u - cx) / fx, (v - cy) / fy, Scalar(1)};
  }

  /// The intrinsics with the image scaled by `s` (e.g. 0.25 for a 160×120 test image).
  PinholeCamera scaled(Scalar s) const {
    PinholeCamera c = *this;
    c.width = int(std::lround(double(width * s)));
    c.height = int(std::lround(double(height * s)));
    c.fx = fx * s, c.fy = fy * s;
    c.cx = (cx + Scalar(0.5)) * s - Scalar(0.5), c.cy = (cy + Scalar(0.5)) * s - Scalar(0.5);
    return c;
  }

  /// Checks the intrinsics.
  /// @throws gmap::invalid_argument if the size is not positive (or above 16384), a focal length
  ///         is not positive and finite, or 0 < min_depth < max_depth fails
  void validate(const char* caller = "PinholeCamera::validate") const {
    using std::isfinite;
    if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
      gmap::detail::raise<invalid_argument>(caller, "image size ", width, "×", height,
                                            " is not in [1, 16384]²; pass a positive size");
    if (!(fx > 0) || !(fy > 0) || !isfinite(fx) || !isfinite(fy) || !isfinite(cx) || !isfinite(cy))
      gmap::detail::raise<invalid_argument>(caller, "focal lengths (", fx, ", ", fy,
                                            ") must be positive and the principal point finite");
    if (!(min_depth > 0) || !(max_depth > min_depth) || !isfinite(max_depth))
      gmap::detail::raise<invalid_argument>(caller, "depth interval [", min_depth, ", ", max_depth,
                                            "] is invalid; need 0 < min_depth < max_depth < ∞");
  }
};

/// A rendered depth image (row-major, index = v·width + u).
struct DepthImage {
  int width = 0, height = 0;
  std::vector<float> depth;          ///< z in metres; 0 = no valid measurement
  std::vector<int> link;             ///< link index hit, −1 where nothing was hit
  std::vector<float> cos_incidence;  ///< |cos| of the angle between the ray and the surface normal
  std::vector<std::uint8_t>
      scratch;  ///< workspace of apply_depth_noise (kept to avoid reallocating)

  /// Sizes every buffer for a w×h image (no reallocation if the size is unchanged).
  void resize(int w, int h) {
    width = w, height = h;
    const std::size_t n = std::size_t(w) * std::size_t(h);
    depth.resize(n);
    link.resize(n);
    cos_incidence.resize(n);
    scratch.resize(n);
  }
  /// Number of pixels with a valid depth.
  std::size_t valid_count() const {
    std::size_t n = 0;
    for (float d : depth) n += d > 0.f ? 1 : 0;
    return n;
  }
};

/// Depth noise in the manner of an active-stereo camera (RealSense D4xx): Gaussian noise whose
/// standard deviation grows with depth, σ(z) = sigma_base + sigma_quadratic·z² (stereo error
/// grows as z²), quantization to `quantization` metres (the D435's 1 mm depth unit), dropout of
/// surfaces seen at grazing angles, of pixels at depth discontinuities (edges) and at random.
template <class Scalar>
struct DepthNoise {
  bool enabled = true;                     ///< false: apply_depth_noise does nothing
  Scalar sigma_base = Scalar(0.0005);      ///< m
  Scalar sigma_quadratic = Scalar(0.002);  ///< m⁻¹: σ = 2 mm + 0.5 mm at 1 m, 8.5 mm at 2 m
  Scalar quantization = Scalar(0.001);     ///< m (0: none)
  Scalar grazing_cos_drop = Scalar(0.1);   ///< |cos θ| below this: always dropped (θ > 84°)
  Scalar grazing_cos_keep = Scalar(0.3);   ///< above this: kept; linear dropout probability between
  Scalar edge_threshold =
      Scalar(0.02);                   ///< relative depth jump to a 4-neighbour that makes an edge
  Scalar edge_dropout = Scalar(0.6);  ///< probability of dropping an edge pixel
  Scalar random_dropout = Scalar(0.002);  ///< probability of dropping any pixel

  /// No noise at all.
  static DepthNoise none() {
    DepthNoise n;
    n.enabled = false;
    return n;
  }
};

/// Applies `noise` to `image` in place, deterministically for a given seed (one random stream
/// per image row, so the result does not depend on threading). Dropped pixels get depth 0 and
/// keep their link id; depths outside [camera.min_depth, camera.max_depth] after the noise are
/// dropped too. Steady state: no allocation (uses image.scratch).
/// @throws gmap::invalid_argument if a noise parameter is negative or not finite
template <class Scalar>
void apply_depth_noise(DepthImage& image, const DepthNoise<Scalar>& noise,
                       const PinholeCamera<Scalar>& camera, std::uint64_t seed) {
  using std::isfinite;
  if (!noise.enabled) return;
  constexpr const char* fn = "scene::apply_depth_noise";
  const Scalar ps[] = {noise.sigma_base,       noise.sigma_quadratic,  noise.quantization,
                       noise.grazing_cos_drop, noise.grazing_cos_keep, noise.edge_threshold,
                       noise.edge_dropout,     noise.random_dropout};
  for (Scalar p : ps)
    if (!(p >= 0) || !isfinite(p))
      gmap::detail::raise<invalid_argument>(fn, "noise parameter ", p,
                                            " must be finite and non-negative");
  const int W = image.width, H = image.height;
  image.scratch.resize(std::size_t(W) * std::size_t(H));
  // Pass 1: mark edges on the clean depth (a valid pixel next to an invalid one or a jump).
  const float thr = float(noise.edge_threshold);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const std::size_t i = std::size_t(v) * std::size_t(W) + std::size_t(u);
      const float z = image.depth[i];
      std::uint8_t edge = 0;
      if (z > 0.f) {
        auto jump = [&](int uu, int vv) {
          if (uu < 0 || vv < 0 || uu >= W || vv >= H) return false;
          const float zn = image.depth[std::size_t(vv) * std::size_t(W) + std::size_t(uu)];
          return zn <= 0.f || std::abs(zn - z) > thr * z;
        };
        edge = (jump(u - 1, v) || jump(u + 1, v) || jump(u, v - 1) || jump(u, v + 1)) ? 1 : 0;
      }
      image.scratch[i] = edge;
    }
  // Pass 2: dropout, Gaussian noise, quantization, range check.
  const double lo = double(noise.grazing_cos_drop), hi = double(noise.grazing_cos_keep);
  for (int v = 0; v < H; ++v) {
    detail::Rng rng(detail::mix_seed(seed, std::uint64_t(v)));
    for (int u = 0; u < W; ++u) {
      const std::size_t i = std::size_t(v) * std::size_t(W) + std::size_t(u);
      double z = image.depth[i];
      if (!(z > 0)) continue;
      // Draw a fixed number of variates per valid pixel so the streams stay aligned.
      const double r_edge = rng.uniform(), r_graze = rng.uniform(), r_drop = rng.uniform();
      const double g = rng.normal();
      const double c = image.cos_incidence[i];
      bool drop = (image.scratch[i] && r_edge < double(noise.edge_dropout)) ||
                  r_drop < double(noise.random_dropout);
      if (c < lo)
        drop = true;
      else if (c < hi && hi > lo && r_graze < (hi - c) / (hi - lo))
        drop = true;
      if (!drop) {
        z += g * (double(noise.sigma_base) + double(noise.sigma_quadratic) * z * z);
        if (noise.quantization > 0)
          z = std::round(z / double(noise.quantization)) * double(noise.quantization);
        if (z < double(camera.min_depth) || z > double(camera.max_depth)) drop = true;
      }
      image.depth[i] = drop ? 0.f : float(z);
    }
  }
}

/// Back-projects every valid pixel: p_camera = depth · ((u − cx)/fx, (v − cy)/fy, 1).
/// @param[in]  image   a rendered (possibly noisy) depth image
/// @param[in]  camera  its intrinsics (width/height must match the image)
/// @param[out] P       #valid by 3 points in the camera frame
/// @param[out] pixel   #valid pixel indices v·width + u, in row-major order
/// @throws gmap::invalid_argument if the image size differs from the camera's
template <class Scalar, class DerivedP>
void back_project(const DepthImage& image, const PinholeCamera<Scalar>& camera,
                  Eigen::PlainObjectBase<DerivedP>& P, std::vector<int>& pixel) {
  if (image.width != camera.width || image.height != camera.height ||
      image.depth.size() != std::size_t(image.width) * std::size_t(image.height))
    gmap::detail::raise<invalid_argument>("scene::back_project", "image is ", image.width, "×",
                                          image.height, " but the camera is ", camera.width, "×",
                                          camera.height, "; render with the same camera");
  pixel.clear();
  for (std::size_t i = 0; i < image.depth.size(); ++i)
    if (image.depth[i] > 0.f) pixel.push_back(int(i));
  P.resize(Eigen::Index(pixel.size()), 3);
  for (std::size_t k = 0; k < pixel.size(); ++k) {
    const int u = pixel[k] % image.width, v = pixel[k] / image.width;
    const Scalar z = Scalar(image.depth[std::size_t(pixel[k])]);
    P.row(Eigen::Index(k)) = (z * camera.ray(Scalar(u), Scalar(v))).transpose();
  }
}

/// Where random viewpoints are drawn: on a sphere cap in front (+x) of the object, looking at
/// its centre. Angles in radians; distances as multiples of the object's bounding radius.
template <class Scalar>
struct ViewpointRange {
  Scalar front_yaw = Scalar(0);         ///< the front direction's angle about +z from +x
  Scalar azimuth_max = Scalar(1.05);    ///< |azimuth| about +z from the front direction (60°)
  Scalar elevation_min = Scalar(0.0);   ///< above the object centre's horizontal plane
  Scalar elevation_max = Scalar(0.87);  ///< 50°
  Scalar distance_min = Scalar(2.2);    ///< × bounding radius
  Scalar distance_max = Scalar(3.4);    ///< × bounding radius
  Scalar target_jitter = Scalar(0.15);  ///< look-at point offset, × bounding radius, per axis
  Scalar roll_max = Scalar(0.08);       ///< |roll| about the optical axis
};

/// The camera pose looking from `eye` at `target` with world up +z (OpenCV axes: x right,
/// y down, z forward), rolled by `roll` about the optical axis.
/// @return T_camera_object (p_camera = T · p_object)
/// @throws gmap::invalid_argument if eye == target or the view direction is parallel to +z
template <class Scalar>
Eigen::Transform<Scalar, 3, Eigen::Isometry> look_at(const Eigen::Matrix<Scalar, 3, 1>& eye,
                                                     const Eigen::Matrix<Scalar, 3, 1>& target,
                                                     Scalar roll = Scalar(0)) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  const Vec3 f0 = target - eye;
  if (!(f0.norm() > tol<Scalar>::eps_12()))
    gmap::detail::raise<invalid_argument>("scene::look_at", "eye and target coincide");
  const Vec3 f = f0.normalized();
  const Vec3 r0 = f.cross(Vec3::UnitZ());
  if (!(r0.norm() > tol<Scalar>::eps_12()))
    gmap::detail::raise<invalid_argument>("scene::look_at",
                                          "the view direction is vertical; tilt the camera");
  const Vec3 right = r0.normalized();
  const Vec3 down = f.cross(right);
  Eigen::Matrix<Scalar, 3, 3> R_object_camera;
  R_object_camera.col(0) = right;
  R_object_camera.col(1) = down;
  R_object_camera.col(2) = f;
  R_object_camera =
      R_object_camera * Eigen::AngleAxis<Scalar>(roll, Vec3::UnitZ()).toRotationMatrix();
  Eigen::Transform<Scalar, 3, Eigen::Isometry> T_object_camera =
      Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
  T_object_camera.linear() = R_object_camera;
  T_object_camera.translation() = eye;
  return T_object_camera.inverse();
}

/// A random viewpoint in front of an object with bounding sphere (centre, radius): azimuth
/// front_yaw ± azimuth_max about +z, elevation in [elevation_min, elevation_max], distance in
/// [distance_min, distance_max]·radius, looking at the centre plus a jitter, with a small roll.
/// @param[in] seed  the viewpoint is a function of the seed only
/// @return T_camera_object
/// @throws gmap::invalid_argument if radius is not positive or the range is inconsistent
template <class Scalar>
Eigen::Transform<Scalar, 3, Eigen::Isometry> random_viewpoint(
    const Eigen::Matrix<Scalar, 3, 1>& center, Scalar radius, std::uint64_t seed,
    const ViewpointRange<Scalar>& range = {}) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  if (!(radius > 0) || !std::isfinite(double(radius)) || !center.allFinite())
    gmap::detail::raise<invalid_argument>("scene::random_viewpoint", "bounding sphere radius ",
                                          radius, " must be positive and finite");
  if (range.distance_min <= 0 || range.distance_max < range.distance_min ||
      range.elevation_max < range.elevation_min || range.elevation_max >= Scalar(1.5) ||
      range.azimuth_max < 0)
    gmap::detail::raise<invalid_argument>("scene::random_viewpoint",
                                          "inconsistent ViewpointRange; need 0 < distance_min <= "
                                          "distance_max, elevation_min <= elevation_max < 1.5 rad");
  detail::Rng rng(detail::mix_seed(seed, 0x5eed));
  const double az =
      double(range.front_yaw) + rng.uniform(-double(range.azimuth_max), double(range.azimuth_max));
  const double el = rng.uniform(double(range.elevation_min), double(range.elevation_max));
  const double d =
      double(radius) * rng.uniform(double(range.distance_min), double(range.distance_max));
  const Vec3 eye =
      center + Scalar(d) * Vec3(Scalar(std::cos(el) * std::cos(az)),
                                Scalar(std::cos(el) * std::sin(az)), Scalar(std::sin(el)));
  Vec3 target = center;
  for (int k = 0; k < 3; ++k)
    target[k] += Scalar(double(radius) * double(range.target_jitter) * rng.uniform(-1.0, 1.0));
  const Scalar roll = Scalar(rng.uniform(-double(range.roll_max), double(range.roll_max)));
  return look_at<Scalar>(eye, target, roll);
}

}  // namespace gmap::scene
