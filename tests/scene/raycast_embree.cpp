// Tests of gmap/scene/raycast_embree.hpp against analytic shapes: the depth of a box face seen
// head-on is exact, and every pixel of an oblique view agrees with a plain slab-method ray/box
// intersection written here (hit or miss, depth, link id, incidence).
#include "gmap/scene/raycast_embree.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "gmap/scene/forward_kinematics.hpp"

using gmap::scene::ArticulatedObject;
using gmap::scene::DepthImage;
using gmap::scene::EmbreeRaycaster;
using gmap::scene::PinholeCamera;

namespace {

using Iso3d = Eigen::Isometry3d;

gmap::scene::TriangleMesh<double> box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  gmap::scene::TriangleMesh<double> m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    m.V.row(i) << ((i & 1) ? hi.x() : lo.x()), ((i & 2) ? hi.y() : lo.y()),
        ((i & 4) ? hi.z() : lo.z());
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6,
      1, 3, 5, 3, 7, 5;
  return m;
}

// Two boxes: link 0 (the base) and link 1 on a fixed joint with a rotated origin.
ArticulatedObject<double> two_boxes(const Iso3d& T_base_link1) {
  ArticulatedObject<double> o;
  o.name = "boxes";
  o.links.resize(2);
  o.links[0].name = "base";
  o.links[0].meshes.push_back(box({-0.3, -0.4, 0.0}, {0.2, 0.1, 0.5}));
  o.links[1].name = "b";
  o.links[1].meshes.push_back(box({-0.1, -0.1, -0.1}, {0.1, 0.1, 0.1}));
  gmap::scene::ArticulatedJoint<double> j;
  j.name = "fix";
  j.parent = 0;
  j.child = 1;
  j.T_parent_joint = T_base_link1;
  o.joints.push_back(j);
  return o;
}

// Slab-method ray/box intersection in the box's frame: entry distance t and face normal.
bool slab(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& lo,
          const Eigen::Vector3d& hi, double& t, Eigen::Vector3d& n) {
  double t0 = -1e300, t1 = 1e300;
  int axis = -1;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-300) {
      if (o[k] < lo[k] || o[k] > hi[k]) return false;
      continue;
    }
    double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    if (a > t0) t0 = a, axis = k;
    t1 = std::min(t1, b);
  }
  if (t0 > t1 || t1 < 0 || axis < 0) return false;
  t = t0;
  n = Eigen::Vector3d::Unit(axis);
  return true;
}

}  // namespace

TEST(EmbreeRaycaster, HeadOnBoxFaceDepthIsExact) {
  ArticulatedObject<double> o;
  o.links.resize(1);
  o.links[0].name = "base";
  o.links[0].meshes.push_back(box({-0.5, -0.5, -0.5}, {0.25, 0.5, 0.5}));
  EmbreeRaycaster rc;
  rc.set_object(o, {Iso3d::Identity()});
  const PinholeCamera<double> cam = PinholeCamera<double>{}.scaled(0.25);
  const auto T = gmap::scene::look_at<double>({2, 0, 0}, {0, 0, 0});
  DepthImage im;
  rc.render(cam, T, im);
  // Face x = 0.25 at camera z = 1.75; it spans |x_cam|, |y_cam| < 0.5 · (1.75 / 1) in the image.
  int checked = 0;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const double xn = (u - cam.cx) / cam.fx, yn = (v - cam.cy) / cam.fy;
      const std::size_t i = std::size_t(v * cam.width + u);
      if (std::abs(xn) * 1.75 < 0.49 && std::abs(yn) * 1.75 < 0.49) {
        EXPECT_NEAR(im.depth[i], 1.75f, 4 * 1.75f * gmap::tol<float>::eps()) << u << "," << v;
        EXPECT_EQ(im.link[i], 0);
        // |cos| between the face normal (the optical axis) and the ray (xn, yn, 1).
        EXPECT_NEAR(im.cos_incidence[i], 1.0 / std::sqrt(1 + xn * xn + yn * yn),
                    64 * gmap::tol<float>::eps());
        ++checked;
      } else if (std::abs(xn) * 1.75 > 0.51 || std::abs(yn) * 1.75 > 0.51) {
        // Beyond the front face the ray could still hit the box's sides only if it entered
        // them: it cannot, the camera is in front of the face plane and the box is convex.
        EXPECT_EQ(im.depth[i], 0.f) << u << "," << v;
        EXPECT_EQ(im.link[i], -1);
      }
    }
  EXPECT_GT(checked, 1000);
  // Depth limits: a max_depth nearer than the face makes every pixel invalid (link still set).
  PinholeCamera<double> near = cam;
  near.max_depth = 1.5;
  rc.render(near, T, im);
  EXPECT_EQ(im.valid_count(), 0u);
  EXPECT_EQ(im.link[std::size_t(cam.height / 2 * cam.width + cam.width / 2)], 0);
}

TEST(EmbreeRaycaster, ObliqueViewAgreesWithSlabIntersection) {
  Iso3d T1 = Iso3d::Identity();
  T1.linear() =
      Eigen::AngleAxisd(0.6, Eigen::Vector3d(0.3, 0.2, 1).normalized()).toRotationMatrix();
  T1.translation() = Eigen::Vector3d(0.35, 0.05, 0.6);
  const auto obj = two_boxes(T1);
  const auto T_link = gmap::scene::forward_kinematics(obj, Eigen::VectorXd::Zero(1));
  EmbreeRaycaster rc;
  rc.set_object(obj, T_link);
  const PinholeCamera<double> cam = PinholeCamera<double>{}.scaled(0.3);
  const auto T_cam = gmap::scene::look_at<double>({1.6, 0.9, 1.3}, {0, -0.1, 0.3}, 0.05);
  DepthImage im;
  rc.render(cam, T_cam, im, 2);
  const Iso3d T_obj_cam = T_cam.inverse();
  const Eigen::Vector3d lo[2] = {{-0.3, -0.4, 0.0}, {-0.1, -0.1, -0.1}};
  const Eigen::Vector3d hi[2] = {{0.2, 0.1, 0.5}, {0.1, 0.1, 0.1}};
  int hits = 0, robust_checked = 0;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d dc((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1);
      const Eigen::Vector3d o = T_obj_cam.translation(), d = T_obj_cam.linear() * dc;
      // Nearest hit over both boxes, each in its own frame, and the same with the boxes grown
      // and shrunk by 0.5 mm: pixels whose answer changes are on a silhouette and skipped.
      auto nearest = [&](double pad, double& t, int& link, Eigen::Vector3d& n_obj) {
        t = 1e300, link = -1;
        for (int b = 0; b < 2; ++b) {
          const Iso3d Tb = T_link[std::size_t(b)];
          const Eigen::Vector3d ob = Tb.inverse() * o, db = Tb.linear().transpose() * d;
          double tb;
          Eigen::Vector3d nb;
          if (slab(ob, db, lo[b] - Eigen::Vector3d::Constant(pad),
                   hi[b] + Eigen::Vector3d::Constant(pad), tb, nb) &&
              tb < t)
            t = tb, link = b, n_obj = Tb.linear() * nb;
        }
      };
      double t, tg, ts;
      int link, lg, ls;
      Eigen::Vector3d n = Eigen::Vector3d::Zero(), ng = n, ns = n;
      nearest(0, t, link, n);
      nearest(5e-4, tg, lg, ng);
      nearest(-5e-4, ts, ls, ns);
      if (lg != ls || lg != link) continue;
      ++robust_checked;
      const std::size_t i = std::size_t(v * cam.width + u);
      ASSERT_EQ(im.link[i], link) << u << "," << v;
      if (link < 0) {
        EXPECT_EQ(im.depth[i], 0.f);
        continue;
      }
      ++hits;
      // t is the camera z because dc has z = 1.
      EXPECT_NEAR(im.depth[i], t, 16 * t * gmap::tol<float>::eps()) << u << "," << v;
      EXPECT_NEAR(im.cos_incidence[i], std::abs(n.dot(d)) / d.norm(),
                  1024 * gmap::tol<float>::eps());
    }
  EXPECT_GT(hits, 500);
  EXPECT_GT(robust_checked, cam.width * cam.height * 9 / 10);
  // One ray through intersect(): down the optical axis.
  float t = 0;
  int link = -2;
  const Eigen::Vector3f o = T_obj_cam.translation().cast<float>();
  const Eigen::Vector3f d = (T_obj_cam.linear() * Eigen::Vector3d(0, 0, 1)).cast<float>();
  const bool hit = rc.intersect(o, d, t, link);
  const std::size_t c =
      std::size_t(int(std::lround(cam.cy)) * cam.width + int(std::lround(cam.cx)));
  EXPECT_EQ(hit, im.link[c] >= 0);
  EXPECT_FALSE(rc.intersect(o, -d, t, link));  // away from the object
}

TEST(EmbreeRaycaster, ErrorPaths) {
  EmbreeRaycaster rc;
  DepthImage im;
  const PinholeCamera<double> cam = PinholeCamera<double>{}.scaled(0.1);
  EXPECT_THROW(rc.render(cam, Iso3d::Identity(), im), gmap::invalid_argument);
  float t;
  int l;
  EXPECT_THROW(rc.intersect({0, 0, 0}, {1, 0, 0}, t, l), gmap::invalid_argument);
  auto obj = two_boxes(Iso3d::Identity());
  EXPECT_THROW(rc.set_object(obj, {Iso3d::Identity()}), gmap::invalid_argument);
  obj.links[1].meshes[0].F(3, 1) = 8;
  EXPECT_THROW(rc.set_object(obj, {Iso3d::Identity(), Iso3d::Identity()}), gmap::invalid_argument);
  obj = two_boxes(Iso3d::Identity());
  rc.set_object(obj, {Iso3d::Identity(), Iso3d::Identity()});
  PinholeCamera<double> bad = cam;
  bad.fx = 0;
  EXPECT_THROW(rc.render(bad, Iso3d::Identity(), im), gmap::invalid_argument);
  // Float scalar objects work too.
  const auto objf = obj.cast<float>();
  rc.set_object(objf, {Eigen::Isometry3f::Identity(), Eigen::Isometry3f::Identity()});
  rc.render(PinholeCamera<float>{}.scaled(0.1f),
            gmap::scene::look_at<float>({2, 0, 0.2f}, {0, 0, 0.2f}), im);
  EXPECT_GT(im.valid_count(), 0u);
}
