// Tests of gmap/scene/depth_camera.hpp: pinhole projection identities, look_at / random
// viewpoints in front of the object, back-projection against a plain loop, and the noise model
// (statistics on a synthetic plane, quantization, grazing and edge dropout, determinism).
#include "gmap/scene/depth_camera.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

// Compile every member for both scalars (STYLE R10).
template struct gmap::scene::PinholeCamera<float>;
template struct gmap::scene::PinholeCamera<double>;
template struct gmap::scene::DepthNoise<float>;
template struct gmap::scene::DepthNoise<double>;
template struct gmap::scene::ViewpointRange<float>;
template struct gmap::scene::ViewpointRange<double>;

using gmap::scene::DepthImage;
using gmap::scene::DepthNoise;
using gmap::scene::PinholeCamera;

namespace {

template <class S>
struct CameraTest : ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(CameraTest, Scalars);

// A fronto-parallel plane at depth z filling the image, seen head-on (cos = 1).
DepthImage plane(int w, int h, float z) {
  DepthImage im;
  im.resize(w, h);
  std::fill(im.depth.begin(), im.depth.end(), z);
  std::fill(im.link.begin(), im.link.end(), 0);
  std::fill(im.cos_incidence.begin(), im.cos_incidence.end(), 1.f);
  return im;
}

}  // namespace

TYPED_TEST(CameraTest, DefaultsAreD435Like) {
  using S = TypeParam;
  const PinholeCamera<S> c;
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_EQ(c.fx, S(615));
  // Horizontal field of view 2·atan(320/615) ≈ 55.0° (D435 colour-aligned depth: ~55–69°).
  EXPECT_NEAR(2 * std::atan(320.0 / double(c.fx)) * 180 / 3.141592653589793, 55.0, 0.2);
  EXPECT_NO_THROW(c.validate());
  const auto s = c.scaled(S(0.25));
  EXPECT_EQ(s.width, 160);
  EXPECT_EQ(s.height, 120);
  // The image centre maps to the image centre.
  EXPECT_NEAR(double(s.cx), 79.5, 1e-5);
}

TYPED_TEST(CameraTest, ValidateRejectsBadIntrinsics) {
  using S = TypeParam;
  PinholeCamera<S> c;
  c.width = 0;
  EXPECT_THROW(c.validate(), gmap::invalid_argument);
  c = PinholeCamera<S>{};
  c.fx = S(-1);
  EXPECT_THROW(c.validate(), gmap::invalid_argument);
  c = PinholeCamera<S>{};
  c.cy = std::numeric_limits<S>::quiet_NaN();
  EXPECT_THROW(c.validate(), gmap::invalid_argument);
  c = PinholeCamera<S>{};
  c.max_depth = c.min_depth;
  EXPECT_THROW(c.validate(), gmap::invalid_argument);
}

TYPED_TEST(CameraTest, LookAtPutsTheTargetOnTheOpticalAxisWithXRight) {
  using S = TypeParam;
  using V = Eigen::Matrix<S, 3, 1>;
  const V eye(2, 0, 0.5), target(0, 0, 0.5);
  const auto T = gmap::scene::look_at<S>(eye, target);
  const S tol = S(64) * gmap::tol<S>::eps();
  EXPECT_TRUE((T * eye).isZero(tol));
  const V t = T * target;
  EXPECT_NEAR(double(t.x()), 0, double(tol));
  EXPECT_NEAR(double(t.y()), 0, double(tol));
  EXPECT_NEAR(double(t.z()), 2, double(tol));
  // Looking along −x with z up: the viewer's right is +y (x_camera) and up is −y_camera.
  EXPECT_NEAR(double((T * V(0, 1, 0.5)).x()), 1, double(tol));
  EXPECT_NEAR(double((T * V(0, 0, 1.5)).y()), -1, double(tol));
  EXPECT_TRUE(T.linear().determinant() > S(0.99));
  EXPECT_THROW(gmap::scene::look_at<S>(eye, eye), gmap::invalid_argument);
  EXPECT_THROW(gmap::scene::look_at<S>(V(0, 0, 2), V(0, 0, 0)), gmap::invalid_argument);
}

TYPED_TEST(CameraTest, RandomViewpointsAreInFrontAndSeeTheCentre) {
  using S = TypeParam;
  using V = Eigen::Matrix<S, 3, 1>;
  const V c(0.1, -0.2, 0.4);
  const S r(0.5);
  gmap::scene::ViewpointRange<S> range;
  for (std::uint64_t seed = 0; seed < 200; ++seed) {
    const auto T = gmap::scene::random_viewpoint<S>(c, r, seed, range);
    const V eye = T.inverse().translation();
    const V d = eye - c;
    EXPECT_GT(double(d.x()), 0.0);  // in front (+x)
    EXPECT_LE(std::abs(std::atan2(double(d.y()), double(d.x()))), double(range.azimuth_max) + 1e-5);
    EXPECT_GE(double(d.z()), -1e-5);
    const double dist = double(d.norm()) / double(r);
    EXPECT_GE(dist, double(range.distance_min) - 1e-4);
    EXPECT_LE(dist, double(range.distance_max) + 1e-4);
    // The centre projects near the image centre (the jitter is a fraction of the radius).
    const V pc = T * c;
    EXPECT_GT(double(pc.z()), 0.0);
    const PinholeCamera<S> cam;
    EXPECT_LT(std::abs(double(cam.fx * pc.x() / pc.z())), 200.0);
    EXPECT_LT(std::abs(double(cam.fy * pc.y() / pc.z())), 200.0);
    EXPECT_TRUE(T.matrix().isApprox(gmap::scene::random_viewpoint<S>(c, r, seed, range).matrix()));
  }
  // A rotated front.
  range.front_yaw = S(1.5707963);
  for (std::uint64_t seed = 0; seed < 50; ++seed)
    EXPECT_GT(
        double(
            (gmap::scene::random_viewpoint<S>(c, r, seed, range).inverse().translation() - c).y()),
        0.0);
  EXPECT_THROW(gmap::scene::random_viewpoint<S>(c, S(0), 0), gmap::invalid_argument);
  range.distance_min = S(-1);
  EXPECT_THROW(gmap::scene::random_viewpoint<S>(c, r, 0, range), gmap::invalid_argument);
}

TYPED_TEST(CameraTest, BackProjectionMatchesAPlainLoop) {
  using S = TypeParam;
  PinholeCamera<S> cam = PinholeCamera<S>{}.scaled(S(0.1));
  DepthImage im = plane(cam.width, cam.height, 0.f);
  for (int i = 0; i < int(im.depth.size()); i += 3)
    im.depth[std::size_t(i)] = 0.5f + 0.001f * float(i);
  Eigen::Matrix<S, Eigen::Dynamic, 3, Eigen::RowMajor> P;
  std::vector<int> pix;
  gmap::scene::back_project(im, cam, P, pix);
  int k = 0;
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const float z = im.depth[std::size_t(v * cam.width + u)];
      if (z <= 0) continue;
      ASSERT_LT(k, P.rows());
      EXPECT_EQ(pix[std::size_t(k)], v * cam.width + u);
      const double x = (u - double(cam.cx)) / double(cam.fx) * z,
                   y = (v - double(cam.cy)) / double(cam.fy) * z;
      EXPECT_NEAR(double(P(k, 0)), x, 8 * double(gmap::tol<S>::eps()));
      EXPECT_NEAR(double(P(k, 1)), y, 8 * double(gmap::tol<S>::eps()));
      EXPECT_NEAR(double(P(k, 2)), double(z), 8 * double(gmap::tol<S>::eps()));
      ++k;
    }
  EXPECT_EQ(k, P.rows());
  PinholeCamera<S> other = cam;
  other.width += 1;
  EXPECT_THROW(gmap::scene::back_project(im, other, P, pix), gmap::invalid_argument);
}

TEST(DepthNoise, DisabledIsANoOp) {
  const PinholeCamera<double> cam = PinholeCamera<double>{}.scaled(0.1);
  DepthImage im = plane(cam.width, cam.height, 1.234f);
  const auto before = im.depth;
  gmap::scene::apply_depth_noise(im, DepthNoise<double>::none(), cam, 1);
  EXPECT_EQ(im.depth, before);
}

TEST(DepthNoise, GaussianGrowsWithDepthAndIsQuantized) {
  const PinholeCamera<double> cam;
  DepthNoise<double> n;
  n.edge_dropout = 0;  // isolate the Gaussian
  n.random_dropout = 0;
  for (double z : {0.8, 2.0}) {
    DepthImage im = plane(cam.width, cam.height, float(z));
    gmap::scene::apply_depth_noise(im, n, cam, 11);
    double s = 0, s2 = 0;
    long cnt = 0;
    for (float d : im.depth) {
      ASSERT_GT(d, 0.f);
      // A multiple of 1 mm (to float precision).
      EXPECT_NEAR(double(d) * 1000, std::round(double(d) * 1000), 1e-3);
      s += d - z, s2 += (d - z) * (d - z), ++cnt;
    }
    const double mean = s / double(cnt), sd = std::sqrt(s2 / double(cnt) - mean * mean);
    // Expected: σ(z) = 0.5 mm + 2 mm·z², plus uniform quantization noise of variance q²/12.
    const double sig = n.sigma_base + n.sigma_quadratic * z * z;
    const double expect = std::sqrt(sig * sig + 1e-6 / 12);
    EXPECT_NEAR(sd, expect, 0.03 * expect) << "z = " << z;
    EXPECT_NEAR(mean, 0.0, 5 * expect / std::sqrt(double(cnt)) + 1e-4);
  }
}

TEST(DepthNoise, GrazingEdgesAndRandomDropout) {
  const PinholeCamera<double> cam = PinholeCamera<double>{}.scaled(0.25);
  DepthNoise<double> n;
  n.sigma_base = n.sigma_quadratic = n.quantization = 0;
  n.random_dropout = 0;
  n.edge_dropout = 1;
  DepthImage im = plane(cam.width, cam.height, 1.f);
  // Left half at 1 m, right half at 1.5 m (a depth edge at u = w/2); rows of varying incidence.
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const std::size_t i = std::size_t(v * cam.width + u);
      im.depth[i] = u < cam.width / 2 ? 1.f : 1.5f;
      im.cos_incidence[i] = v < 10 ? 0.05f : 1.f;
    }
  gmap::scene::apply_depth_noise(im, n, cam, 3);
  for (int v = 0; v < cam.height; ++v)
    for (int u = 0; u < cam.width; ++u) {
      const float d = im.depth[std::size_t(v * cam.width + u)];
      const bool edge = u == cam.width / 2 - 1 || u == cam.width / 2;
      // The image border is no edge (pixels outside the image are not measurements).
      if (v < 10 || edge)
        EXPECT_EQ(d, 0.f) << u << "," << v;
      else
        EXPECT_EQ(d, u < cam.width / 2 ? 1.f : 1.5f) << u << "," << v;
    }
  // Random dropout: about the requested fraction.
  DepthNoise<double> r;
  r.sigma_base = r.sigma_quadratic = r.quantization = 0;
  r.edge_dropout = 0;
  r.random_dropout = 0.2;
  const PinholeCamera<double> big;
  DepthImage im2 = plane(big.width, big.height, 1.f);
  gmap::scene::apply_depth_noise(im2, r, big, 5);
  const double frac = 1.0 - double(im2.valid_count()) / double(im2.depth.size());
  EXPECT_NEAR(frac, 0.2, 5 * std::sqrt(0.2 * 0.8 / double(im2.depth.size())));
}

TEST(DepthNoise, SameSeedSameBytes) {
  const PinholeCamera<double> cam = PinholeCamera<double>{}.scaled(0.5);
  DepthImage a = plane(cam.width, cam.height, 1.3f), b = a, c = a;
  const DepthNoise<double> n;
  gmap::scene::apply_depth_noise(a, n, cam, 77);
  gmap::scene::apply_depth_noise(b, n, cam, 77);
  gmap::scene::apply_depth_noise(c, n, cam, 78);
  EXPECT_EQ(a.depth, b.depth);
  EXPECT_NE(a.depth, c.depth);
  DepthNoise<double> bad;
  bad.sigma_base = -1;
  EXPECT_THROW(gmap::scene::apply_depth_noise(a, bad, cam, 1), gmap::invalid_argument);
  bad = DepthNoise<double>{};
  bad.edge_threshold = std::numeric_limits<double>::infinity();
  EXPECT_THROW(gmap::scene::apply_depth_noise(a, bad, cam, 1), gmap::invalid_argument);
}
