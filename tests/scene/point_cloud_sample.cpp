// Tests of gmap/scene/point_cloud_sample.hpp: every labelled point lies on its link's posed
// surface (plain point-to-triangle distance), labels follow the kinematic tree, the ground truth
// is consistent with re-rendering (move a joint by Δs: the part's points, moved by the
// ground-truth rigid motion, lie on the re-posed part), sampling with replacement is flagged, and
// the same seed gives the same bytes.
#include "gmap/scene/point_cloud_sample.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "gmap/scene/procedural_generator.hpp"
#include "gmap/scene/raycast_embree.hpp"

using namespace gmap::scene;
using Iso3d = Eigen::Isometry3d;

template struct gmap::scene::PointCloudSample<float>;
template struct gmap::scene::PointCloudSample<double>;

namespace {

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3d closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                    const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double den = 1 / (va + vb + vc);
  return a + ab * (vb * den) + ac * (vc * den);
}

// Distance from p (frame F) to link l's meshes posed by T_F_link.
double distance_to_link(const ArticulatedObject<double>& obj, int l, const Iso3d& T_F_link,
                        const Eigen::Vector3d& p) {
  double best = 1e300;
  for (const auto& m : obj.links[std::size_t(l)].meshes)
    for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
      const Eigen::Vector3d a = T_F_link * m.V.row(m.F(f, 0)).transpose();
      const Eigen::Vector3d b = T_F_link * m.V.row(m.F(f, 1)).transpose();
      const Eigen::Vector3d c = T_F_link * m.V.row(m.F(f, 2)).transpose();
      best = std::min(best, (closest_on_triangle(p, a, b, c) - p).norm());
    }
  return best;
}

struct Fixture {
  ArticulatedObject<double> obj;
  Eigen::VectorXd q;
  Iso3d T_cam;
};

Fixture make(Category c, std::uint64_t seed, double s) {
  Fixture f;
  f.obj = generate_object<double>(c, seed);
  f.q = joint_positions_from_states(
      f.obj, Eigen::VectorXd::Constant(Eigen::Index(f.obj.joints.size()), s));
  const auto T = forward_kinematics(f.obj, f.q);
  const auto [center, radius] = bounding_sphere(f.obj, T);
  f.T_cam = random_viewpoint<double>(center, radius, seed + 17);
  return f;
}

const PinholeCamera<double> kCam = PinholeCamera<double>{}.scaled(0.5);
const double kFloatEps = double(gmap::tol<float>::eps());
// Ground truth and back-projection are double computations of a few operations.
const double kDoubleTol = gmap::tol<double>::eps_34();

}  // namespace

TEST(PointCloudSample, EveryPointLiesOnItsLinkAndLabelsFollowTheTree) {
  EmbreeRaycaster rc;
  DepthImage im;
  for (Category c : all_categories) {
    const Fixture f = make(c, 3, 0.4);
    PointCloudSample<double> s;
    render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>::none(), 2048, 9, im, s);
    SCOPED_TRACE(f.obj.name);
    ASSERT_EQ(s.points.rows(), 2048);
    EXPECT_FALSE(s.with_replacement);
    EXPECT_GE(s.valid_pixels, 2048);
    const auto labels = part_labels(f.obj);
    const auto T = forward_kinematics(f.obj, f.q);
    int movable = 0;
    for (Eigen::Index i = 0; i < s.points.rows(); i += 4) {
      const int l = s.link[std::size_t(i)];
      EXPECT_EQ(s.seg_label[std::size_t(i)], labels[std::size_t(l)]);
      EXPECT_EQ(s.movable_label[std::size_t(i)], labels[std::size_t(l)] > 0 ? 1 : 0);
      movable += s.movable_label[std::size_t(i)];
      // Embree works in float: the hit is exact to a few hundred float ulps of the distance.
      const double d =
          distance_to_link(f.obj, l, f.T_cam * T[std::size_t(l)], s.points.row(i).transpose());
      EXPECT_LT(d, 256 * kFloatEps * (1 + s.points(i, 2))) << "point " << i << " link " << l;
    }
    EXPECT_GT(movable, 0);
    // One ground truth per movable joint, states as posed.
    ASSERT_EQ(s.parts.size(), f.obj.num_movable_joints());
    for (const auto& g : s.parts) EXPECT_NEAR(double(g.params.state), 0.4, kDoubleTol);
  }
}

TEST(PointCloudSample, GroundTruthMotionCarriesThePartToItsNextState) {
  EmbreeRaycaster rc;
  DepthImage im;
  for (Category c : all_categories) {
    const Fixture f = make(c, 11, 0.3);
    PointCloudSample<double> s0;
    render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>::none(), 4096, 1, im, s0);
    SCOPED_TRACE(f.obj.name);
    for (std::size_t k = 0; k < s0.parts.size(); ++k) {
      const auto& g = s0.parts[k];
      const double ds = 0.25;
      Eigen::VectorXd q1 = f.q;
      q1[g.joint] =
          joint_position_from_state(f.obj.joints[std::size_t(g.joint)], g.params.state + ds);
      const auto T1 = forward_kinematics(f.obj, q1);
      // The same camera: the motion is expressed in the cloud (camera) frame.
      const Iso3d M = g.params.motion(g.params.state, g.params.state + ds);
      int n = 0;
      for (Eigen::Index i = 0; i < s0.points.rows(); ++i) {
        if (s0.seg_label[std::size_t(i)] != int(k) + 1 || (n++ % 8) != 0) continue;
        const Eigen::Vector3d p1 = M * Eigen::Vector3d(s0.points.row(i).transpose());
        const int l = s0.link[std::size_t(i)];
        EXPECT_LT(distance_to_link(f.obj, l, f.T_cam * T1[std::size_t(l)], p1),
                  256 * kFloatEps * (1 + p1.z()))
            << g.name;
      }
      // Re-rendering at the new state reports that state.
      PointCloudSample<double> s1;
      render_point_cloud(rc, f.obj, q1, f.T_cam, kCam, DepthNoise<double>::none(), 256, 1, im, s1);
      EXPECT_NEAR(double(s1.parts[k].params.state), double(g.params.state) + ds, kDoubleTol);
      // Ground truth is in the camera frame: the axis point maps back to the joint origin.
      const auto& J = f.obj.joints[std::size_t(g.joint)];
      if (J.type == ArticulationType::revolute) {
        const Eigen::Vector3d u_obj = f.T_cam.inverse() * g.params.origin;
        EXPECT_LT((u_obj - J.T_parent_joint.translation()).norm(), kDoubleTol);
        EXPECT_LT((f.T_cam.linear().transpose() * g.params.axis - J.axis).norm(), kDoubleTol);
      }
    }
  }
}

TEST(PointCloudSample, PartLabelsFollowFixedChainsAndNestedJoints) {
  ArticulatedObject<double> o;
  o.links.resize(5);
  for (int i = 0; i < 5; ++i) o.links[std::size_t(i)].name = "l" + std::to_string(i);
  auto joint = [&](int parent, int child, ArticulationType t) {
    ArticulatedJoint<double> j;
    j.name = "j" + std::to_string(child);
    j.parent = parent, j.child = child, j.type = t;
    j.axis = Eigen::Vector3d::UnitZ();
    j.upper = 1;
    o.joints.push_back(j);
  };
  joint(0, 1, ArticulationType::fixed);      // helper link of the base
  joint(1, 2, ArticulationType::revolute);   // first movable part
  joint(2, 3, ArticulationType::fixed);      // handle of that part
  joint(2, 4, ArticulationType::prismatic);  // a part nested in it
  EXPECT_EQ(part_labels(o), (std::vector<int>{0, 0, 1, 1, 2}));
  o.joints[0].child = 0;
  EXPECT_THROW(part_labels(o), gmap::invalid_argument);
}

TEST(PointCloudSample, FewValidPixelsAreSampledWithReplacement) {
  EmbreeRaycaster rc;
  DepthImage im;
  const Fixture f = make(Category::safe, 2, 0.2);
  const PinholeCamera<double> tiny = PinholeCamera<double>{}.scaled(0.05);  // 32×24
  PointCloudSample<double> s;
  render_point_cloud(rc, f.obj, f.q, f.T_cam, tiny, DepthNoise<double>::none(), 2000, 4, im, s);
  EXPECT_TRUE(s.with_replacement);
  EXPECT_LT(s.valid_pixels, 2000);
  EXPECT_EQ(s.points.rows(), 2000);
  // Every chosen pixel is valid and points are their back-projections.
  for (std::size_t i = 0; i < s.pixel.size(); ++i) {
    const int p = s.pixel[i];
    ASSERT_GT(im.depth[std::size_t(p)], 0.f);
    EXPECT_NEAR(s.points(Eigen::Index(i), 2), im.depth[std::size_t(p)], kDoubleTol);
  }
  // Without replacement the pixels are distinct.
  PointCloudSample<double> s2;
  render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>::none(), 500, 4, im, s2);
  std::vector<int> px = s2.pixel;
  std::sort(px.begin(), px.end());
  EXPECT_EQ(std::unique(px.begin(), px.end()), px.end());
}

TEST(PointCloudSample, SameSeedSameBytesWithNoise) {
  EmbreeRaycaster rc;
  DepthImage im;
  const Fixture f = make(Category::refrigerator, 5, 0.6);
  PointCloudSample<double> a, b, c;
  render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>{}, 1024, 8, im, a);
  render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>{}, 1024, 8, im, b, 1);
  render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>{}, 1024, 9, im, c);
  EXPECT_TRUE(a.points == b.points);  // also independent of the thread count
  EXPECT_EQ(a.seg_label, b.seg_label);
  EXPECT_FALSE(a.points == c.points);
}

TEST(PointCloudSample, ErrorPaths) {
  EmbreeRaycaster rc;
  DepthImage im;
  const Fixture f = make(Category::microwave, 1, 0.5);
  PointCloudSample<double> s;
  EXPECT_THROW(
      render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>::none(), 0, 1, im, s),
      gmap::invalid_argument);
  // Looking away from the object: no valid pixel.
  const Iso3d away = look_at<double>({5, 0, 1}, {10, 0, 1});
  EXPECT_THROW(
      render_point_cloud(rc, f.obj, f.q, away, kCam, DepthNoise<double>::none(), 10, 1, im, s),
      gmap::runtime_error);
  // Image / camera mismatch and a link without label.
  rc.render(kCam, f.T_cam, im);
  EXPECT_THROW(sample_point_cloud(im, PinholeCamera<double>{}, part_labels(f.obj), 10, 1, s),
               gmap::invalid_argument);
  EXPECT_THROW(sample_point_cloud(im, kCam, std::vector<int>{}, 10, 1, s), gmap::invalid_argument);
  ArticulatedObject<double> empty;
  empty.links.resize(1);
  EXPECT_THROW(bounding_sphere(empty, {Iso3d::Identity()}), gmap::invalid_argument);
}

TEST(PointCloudSample, FloatPipelineAgreesWithDouble) {
  // The same object, state and viewpoint in float: Embree casts in float either way, so the
  // labels are the same and the points agree to float precision.
  EmbreeRaycaster rc;
  DepthImage im;
  const Fixture f = make(Category::dishwasher, 4, 0.5);
  PointCloudSample<double> d;
  PointCloudSample<float> s;
  render_point_cloud(rc, f.obj, f.q, f.T_cam, kCam, DepthNoise<double>::none(), 512, 2, im, d);
  const auto objf = f.obj.cast<float>();
  const Eigen::VectorXf qf = f.q.cast<float>();
  render_point_cloud(rc, objf, qf, Eigen::Isometry3f(f.T_cam.cast<float>()),
                     PinholeCamera<float>{}.scaled(0.5f), DepthNoise<float>::none(), 512, 2, im, s);
  ASSERT_EQ(s.parts.size(), d.parts.size());
  EXPECT_EQ(s.pixel, d.pixel);
  EXPECT_EQ(s.seg_label, d.seg_label);
  for (Eigen::Index i = 0; i < 512; ++i)
    EXPECT_LT((s.points.row(i).cast<double>() - d.points.row(i)).norm(),
              64 * kFloatEps * (1 + d.points(i, 2)));
  for (std::size_t k = 0; k < d.parts.size(); ++k)
    EXPECT_LT((s.parts[k].params.axis.cast<double>() - d.parts[k].params.axis).norm(),
              64 * kFloatEps);
}
