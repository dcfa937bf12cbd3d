#include "gmap/scene/mesh_sampling.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"
#include "gmap/scene/obj_loader.hpp"
#include "gmap/scene/partnet_mobility.hpp"
#include "scene/object_fixtures.hpp"

template class gmap::scene::MeshSampler<float>;
template class gmap::scene::MeshSampler<double>;

template <class T>
class MeshSamplingTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(MeshSamplingTest, Scalars);

// Oracle: distance from p to triangle abc (Ericson, Real-Time Collision Detection, 5.1.5).
static double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                      const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return (p - a).norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return (p - b).norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return (p - c).norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0)
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  const double denom = 1 / (va + vb + vc);
  return (p - (a + ab * vb * denom + ac * vc * denom)).norm();
}

template <class S>
double distance_to_link(const gmap::scene::ArticulatedObject<S>& o,
                        const std::vector<Eigen::Transform<S, 3, Eigen::Isometry>>& T, int link,
                        const Eigen::Vector3d& p) {
  double best = std::numeric_limits<double>::infinity();
  const Eigen::Isometry3d Td(T[link].matrix().template cast<double>());
  for (const auto& m : o.links[link].meshes)
    for (int f = 0; f < m.F.rows(); ++f) {
      const Eigen::Vector3d a = Td * Eigen::Vector3d(m.V.row(m.F(f, 0)).template cast<double>());
      const Eigen::Vector3d b = Td * Eigen::Vector3d(m.V.row(m.F(f, 1)).template cast<double>());
      const Eigen::Vector3d c = Td * Eigen::Vector3d(m.V.row(m.F(f, 2)).template cast<double>());
      best = std::min(best, point_triangle_distance(p, a, b, c));
    }
  return best;
}

TYPED_TEST(MeshSamplingTest, PointsLieOnTheirLinkAndFollowArea) {
  using S = TypeParam;
  const auto o = gmap_test::cabinet<S>();
  Eigen::Matrix<S, 4, 1> s;
  s << S(0.2), S(0.7), S(0), S(0.5);
  const auto T = gmap::scene::forward_kinematics(o, gmap::scene::joint_positions_from_states(o, s));
  gmap::scene::MeshSampler<S> sampler(o);
  Eigen::Matrix<S, Eigen::Dynamic, 3, Eigen::RowMajor> P;
  Eigen::VectorXi L;
  const int N = 4000;
  sampler.sample(T, N, 42, P, L);
  ASSERT_EQ(P.rows(), N);
  ASSERT_EQ(L.size(), N);
  // Points on their own link's surface: distance ≈ 0 (rounding of coordinates of order 1).
  const double tol = 16 * double(gmap::tol<S>::eps());
  for (int i = 0; i < N; i += 7)
    EXPECT_LT(distance_to_link(o, T, L(i), P.row(i).transpose().template cast<double>()), tol) << i;
  // Link frequencies follow the link areas (binomial, 5 sigma).
  double area[5] = {0, 0, 0, 0, 0}, total = 0;
  for (int l = 0; l < 5; ++l)
    for (const auto& m : o.links[l].meshes)
      for (int f = 0; f < m.F.rows(); ++f) {
        const Eigen::Vector3d a = m.V.row(m.F(f, 0)).template cast<double>();
        const Eigen::Vector3d b = m.V.row(m.F(f, 1)).template cast<double>();
        const Eigen::Vector3d c = m.V.row(m.F(f, 2)).template cast<double>();
        area[l] += 0.5 * (b - a).cross(c - a).norm();
      }
  for (double a : area) total += a;
  EXPECT_NEAR(sampler.total_area(), total, 1e-9 * total);
  for (int l = 0; l < 5; ++l) {
    const double p = area[l] / total;
    const double count = double((L.array() == l).count());
    EXPECT_NEAR(count, N * p, 5 * std::sqrt(N * p * (1 - p)) + 1) << "link " << l;
  }
  // Same seed, same points; another seed, other points.
  Eigen::Matrix<S, Eigen::Dynamic, 3, Eigen::RowMajor> P2, P3;
  Eigen::VectorXi L2, L3;
  gmap::scene::sample_surface(o, T, N, 42, P2, L2);
  EXPECT_TRUE(P2 == P);
  EXPECT_TRUE(L2 == L);
  sampler.sample(T, N, 43, P3, L3);
  EXPECT_FALSE(P3 == P);
  // N = 0 is fine.
  sampler.sample(T, 0, 1, P3, L3);
  EXPECT_EQ(P3.rows(), 0);
}

TYPED_TEST(MeshSamplingTest, Errors) {
  using S = TypeParam;
  auto o = gmap_test::cabinet<S>();
  const auto T = gmap::scene::forward_kinematics(o, gmap::scene::rest_state(o));
  gmap::scene::MeshSampler<S> sampler(o);
  Eigen::Matrix<S, Eigen::Dynamic, 3, Eigen::RowMajor> P;
  Eigen::VectorXi L;
  EXPECT_THROW(sampler.sample(T, -1, 1, P, L), gmap::invalid_argument);
  auto T_short = T;
  T_short.pop_back();
  EXPECT_THROW(sampler.sample(T_short, 5, 1, P, L), gmap::invalid_argument);
  auto bare = o;
  for (auto& l : bare.links) l.meshes.clear();
  EXPECT_THROW(gmap::scene::MeshSampler<S>{bare}, gmap::invalid_argument);
  auto broken = o;
  broken.links[1].meshes[0].F(0, 1) = 100;
  EXPECT_THROW(gmap::scene::MeshSampler<S>{broken}, gmap::invalid_argument);
}

// A real object (PartNet-Mobility 7236, a microwave) posed half open.
TEST(MeshSamplingReal, PointsLieOnPartNetMobilityLinks) {
  const std::string dir = GMAP_SOURCE_DIR "/../shared/data/partnet_mobility/7236";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "shared data not present";
  const auto o = gmap::scene::load_partnet_mobility<double>(dir);
  Eigen::VectorXd s = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(o.joints.size()), 0.5);
  const auto T = gmap::scene::forward_kinematics(o, gmap::scene::joint_positions_from_states(o, s));
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P;
  Eigen::VectorXi L;
  gmap::scene::sample_surface(o, T, 300, 3, P, L);
  for (int i = 0; i < P.rows(); ++i)
    EXPECT_LT(distance_to_link(o, T, L(i), P.row(i).transpose()), 1e-12) << i;
  EXPECT_GT((L.array() == o.link_index("link_0")).count(), 0);  // the door gets points
}
