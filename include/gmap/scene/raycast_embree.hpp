/// @file
/// gmap::scene::EmbreeRaycaster: renders DepthImages of a posed ArticulatedObject by ray casting
/// with Embree 3 (link gmap::embree; opt-in header). The scene is built once per object state
/// (set_object) and then rendered from any number of viewpoints with 16-ray packets.
#pragma once

#include <embree3/rtcore.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/depth_camera.hpp"

namespace gmap::scene {

/// A ray caster over the triangle meshes of one posed object. Not copyable; one instance per
/// thread when rendering different objects concurrently (render() itself is thread-safe).
class EmbreeRaycaster {
 public:
  /// Creates the Embree device.
  /// @param[in] config  Embree device configuration string (e.g. "threads=1")
  /// @throws gmap::runtime_error if Embree cannot create a device
  explicit EmbreeRaycaster(const char* config = nullptr) {
    device_ = rtcNewDevice(config);
    if (device_ == nullptr)
      gmap::detail::raise<runtime_error>("EmbreeRaycaster", "rtcNewDevice failed (error ",
                                         int(rtcGetDeviceError(nullptr)),
                                         "); check the Embree installation and config string");
  }
  EmbreeRaycaster(const EmbreeRaycaster&) = delete;
  EmbreeRaycaster& operator=(const EmbreeRaycaster&) = delete;
  ~EmbreeRaycaster() {
    if (scene_) rtcReleaseScene(scene_);
    if (device_) rtcReleaseDevice(device_);
  }

  /// Builds the scene from `obj`'s meshes posed by T_object_link (one Embree geometry per link,
  /// vertices transformed to the object frame in single precision). Replaces the previous scene.
  /// @param[in] T_object_link  #links poses (forward_kinematics' output)
  /// @throws gmap::invalid_argument if the pose count differs from the link count or a face
  ///         index is out of range
  /// @throws gmap::runtime_error if Embree fails
  template <class Scalar>
  void set_object(const ArticulatedObject<Scalar>& obj,
                  const std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>>& T_object_link) {
    constexpr const char* fn = "EmbreeRaycaster::set_object";
    if (T_object_link.size() != obj.links.size())
      gmap::detail::raise<invalid_argument>(fn, "got ", T_object_link.size(), " poses for ",
                                            obj.links.size(),
                                            " links; pass forward_kinematics' output");
    if (scene_) rtcReleaseScene(scene_);
    scene_ = rtcNewScene(device_);
    rtcSetSceneBuildQuality(scene_, RTC_BUILD_QUALITY_MEDIUM);
    geom_link_.clear();
    for (std::size_t l = 0; l < obj.links.size(); ++l) {
      std::size_t nv = 0, nf = 0;
      for (const auto& m : obj.links[l].meshes)
        nv += std::size_t(m.V.rows()), nf += std::size_t(m.F.rows());
      if (nf == 0) continue;
      RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
      auto* V = static_cast<float*>(rtcSetNewGeometryBuffer(
          g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
      auto* F = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
          g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), nf));
      if (V == nullptr || F == nullptr) {
        rtcReleaseGeometry(g);
        gmap::detail::raise<runtime_error>(fn, "Embree could not allocate buffers for link '",
                                           obj.links[l].name, "'");
      }
      std::size_t vo = 0, fo = 0;
      const auto& T = T_object_link[l];
      for (const auto& m : obj.links[l].meshes) {
        for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
          const Eigen::Matrix<Scalar, 3, 1> p = T * m.V.row(i).transpose();
          for (int k = 0; k < 3; ++k) V[3 * (vo + std::size_t(i)) + std::size_t(k)] = float(p[k]);
        }
        for (Eigen::Index i = 0; i < m.F.rows(); ++i)
          for (int k = 0; k < 3; ++k) {
            const int idx = m.F(i, k);
            if (idx < 0 || idx >= m.V.rows()) {
              rtcReleaseGeometry(g);
              gmap::detail::raise<invalid_argument>(fn, "a mesh of link '", obj.links[l].name,
                                                    "' has face index ", idx, " outside [0, ",
                                                    m.V.rows(), ")");
            }
            F[3 * (fo + std::size_t(i)) + std::size_t(k)] = unsigned(std::size_t(idx) + vo);
          }
        vo += std::size_t(m.V.rows());
        fo += std::size_t(m.F.rows());
      }
      rtcCommitGeometry(g);
      const unsigned id = rtcAttachGeometry(scene_, g);
      rtcReleaseGeometry(g);
      if (geom_link_.size() <= id) geom_link_.resize(id + 1, -1);
      geom_link_[id] = int(l);
    }
    rtcCommitScene(scene_);
    if (rtcGetDeviceError(device_) != RTC_ERROR_NONE)
      gmap::detail::raise<runtime_error>(fn, "Embree failed to build the scene");
    RTCBounds b;
    rtcGetSceneBounds(scene_, &b);
    lo_ = Eigen::Vector3f(b.lower_x, b.lower_y, b.lower_z);
    hi_ = Eigen::Vector3f(b.upper_x, b.upper_y, b.upper_z);
  }

  /// Renders a depth image (no noise): depth = z of the first hit in the camera frame, the link
  /// hit and |cos| of the incidence angle; pixels that hit nothing, or hit nearer than
  /// camera.min_depth / farther than camera.max_depth, get depth 0 (link −1 if nothing was hit).
  /// @param[in]  camera           intrinsics
  /// @param[in]  T_camera_object  object-to-camera pose
  /// @param[out] image            resized to camera.width × camera.height
  /// @param[in]  max_threads      rows are split over at most this many threads (0: all)
  /// @throws gmap::invalid_argument if no object was set or the camera is invalid
  template <class Scalar>
  void render(const PinholeCamera<Scalar>& camera,
              const Eigen::Transform<Scalar, 3, Eigen::Isometry>& T_camera_object,
              DepthImage& image, unsigned max_threads = 0) const {
    constexpr const char* fn = "EmbreeRaycaster::render";
    if (scene_ == nullptr)
      gmap::detail::raise<invalid_argument>(fn, "no object; call set_object first");
    camera.validate(fn);
    image.resize(camera.width, camera.height);
    const Eigen::Transform<Scalar, 3, Eigen::Isometry> T_object_camera = T_camera_object.inverse();
    const Eigen::Matrix3f R = T_object_camera.linear().template cast<float>();
    const Eigen::Vector3f o = T_object_camera.translation().template cast<float>();
    const float fx = float(camera.fx), fy = float(camera.fy), cx = float(camera.cx),
                cy = float(camera.cy);
    const float zmin = float(camera.min_depth), zmax = float(camera.max_depth);
    const int W = camera.width;
    // Only pixels inside the projection of the scene's bounding box can see it (it is convex):
    // cast rays there and clear the rest. If a corner is behind the camera, cast every ray.
    int u_lo = 0, u_hi = W - 1, v_lo = 0, v_hi = camera.height - 1;
    if (lo_.x() <= hi_.x()) {
      double ul = 1e300, uh = -1e300, vl = 1e300, vh = -1e300;
      bool all_front = true;
      for (int c = 0; c < 8; ++c) {
        const Eigen::Matrix<Scalar, 3, 1> p_obj(Scalar((c & 1) ? hi_.x() : lo_.x()),
                                                Scalar((c & 2) ? hi_.y() : lo_.y()),
                                                Scalar((c & 4) ? hi_.z() : lo_.z()));
        const Eigen::Matrix<Scalar, 3, 1> p = T_camera_object * p_obj;
        if (!(p.z() > Scalar(1e-6))) {
          all_front = false;
          break;
        }
        const double u = double(camera.fx * p.x() / p.z() + camera.cx);
        const double v = double(camera.fy * p.y() / p.z() + camera.cy);
        ul = std::min(ul, u), uh = std::max(uh, u), vl = std::min(vl, v), vh = std::max(vh, v);
      }
      if (all_front) {
        u_lo = int(std::max(0.0, std::floor(ul) - 1)),
        u_hi = int(std::min(double(W - 1), std::ceil(uh) + 1));
        v_lo = int(std::max(0.0, std::floor(vl) - 1));
        v_hi = int(std::min(double(camera.height - 1), std::ceil(vh) + 1));
      }
    } else {
      u_lo = 0, u_hi = -1;  // empty scene: nothing to hit
    }
    RTCScene scene = scene_;
    const std::vector<int>& geom_link = geom_link_;
    parallel_for(
        camera.height,
        [&](std::ptrdiff_t v0, std::ptrdiff_t v1, unsigned) {
          RTCIntersectContext ctx;
          rtcInitIntersectContext(&ctx);
          alignas(64) RTCRayHit16 rh;
          alignas(64) int valid[16];
          for (std::ptrdiff_t v = v0; v < v1; ++v) {
            const std::size_t row = std::size_t(v) * std::size_t(W);
            if (v < v_lo || v > v_hi || u_hi < u_lo) {
              std::fill_n(image.depth.begin() + std::ptrdiff_t(row), W, 0.f);
              std::fill_n(image.link.begin() + std::ptrdiff_t(row), W, -1);
              std::fill_n(image.cos_incidence.begin() + std::ptrdiff_t(row), W, 0.f);
              continue;
            }
            for (int u = 0; u < u_lo; ++u)
              image.depth[row + std::size_t(u)] = 0.f, image.link[row + std::size_t(u)] = -1,
                                image.cos_incidence[row + std::size_t(u)] = 0.f;
            for (int u = u_hi + 1; u < W; ++u)
              image.depth[row + std::size_t(u)] = 0.f, image.link[row + std::size_t(u)] = -1,
                                image.cos_incidence[row + std::size_t(u)] = 0.f;
            for (int u0 = u_lo; u0 <= u_hi; u0 += 16) {
              for (int k = 0; k < 16; ++k) {
                const int u = u0 + k;
                valid[k] = u <= u_hi ? -1 : 0;
                const Eigen::Vector3f d_cam((float(u) - cx) / fx, (float(v) - cy) / fy, 1.f);
                const Eigen::Vector3f d = R * d_cam;  // |d_cam|.z = 1 so t is the camera z
                rh.ray.org_x[k] = o.x(), rh.ray.org_y[k] = o.y(), rh.ray.org_z[k] = o.z();
                rh.ray.dir_x[k] = d.x(), rh.ray.dir_y[k] = d.y(), rh.ray.dir_z[k] = d.z();
                rh.ray.tnear[k] = 0.f;
                rh.ray.tfar[k] = std::numeric_limits<float>::infinity();
                rh.ray.time[k] = 0.f;
                rh.ray.mask[k] = 0xFFFFFFFFu;
                rh.ray.id[k] = unsigned(k);
                rh.ray.flags[k] = 0;
                rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
                rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
              }
              rtcIntersect16(valid, scene, &ctx, &rh);
              for (int k = 0; k < 16 && u0 + k <= u_hi; ++k) {
                const std::size_t i = std::size_t(v) * std::size_t(W) + std::size_t(u0 + k);
                if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) {
                  image.depth[i] = 0.f, image.link[i] = -1, image.cos_incidence[i] = 0.f;
                  continue;
                }
                const float t = rh.ray.tfar[k];
                image.depth[i] = (t >= zmin && t <= zmax) ? t : 0.f;
                image.link[i] = geom_link[rh.hit.geomID[k]];
                const Eigen::Vector3f n(rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k]);
                const Eigen::Vector3f d(rh.ray.dir_x[k], rh.ray.dir_y[k], rh.ray.dir_z[k]);
                const float nn = n.norm() * d.norm();
                image.cos_incidence[i] = nn > 0.f ? std::abs(n.dot(d)) / nn : 0.f;
              }
            }
          }
        },
        max_threads);
  }

  /// Casts one ray (object frame) and reports the first hit.
  /// @param[out] t     distance along `dir` in units of |dir|
  /// @param[out] link  link index hit
  /// @return false if nothing was hit
  bool intersect(const Eigen::Vector3f& origin, const Eigen::Vector3f& dir, float& t,
                 int& link) const {
    if (scene_ == nullptr)
      gmap::detail::raise<invalid_argument>("EmbreeRaycaster::intersect",
                                            "no object; call set_object first");
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    RTCRayHit rh;
    rh.ray.org_x = origin.x(), rh.ray.org_y = origin.y(), rh.ray.org_z = origin.z();
    rh.ray.dir_x = dir.x(), rh.ray.dir_y = dir.y(), rh.ray.dir_z = dir.z();
    rh.ray.tnear = 0.f;
    rh.ray.tfar = std::numeric_limits<float>::infinity();
    rh.ray.time = 0.f;
    rh.ray.mask = 0xFFFFFFFFu;
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(scene_, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    t = rh.ray.tfar;
    link = geom_link_[rh.hit.geomID];
    return true;
  }

 private:
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  std::vector<int> geom_link_;  ///< Embree geometry id → link index
  Eigen::Vector3f lo_ = Eigen::Vector3f::Constant(1.f),
                  hi_ = Eigen::Vector3f::Constant(-1.f);  ///< scene bounds
};

}  // namespace gmap::scene
