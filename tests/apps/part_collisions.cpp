// gmap-data's part collision check (apps/gmap_data/part_collisions.hpp) on generated objects,
// against a brute-force triangle–triangle intersection test that does not use FCL.
#include "part_collisions.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "gmap/scene/detail/generator_random.hpp"
#include "gmap/scene/procedural_generator.hpp"

namespace {

using gmap::scene::Category;
using Obj = gmap_data::PartCollisions::Object;

// Whether segment [p, q] crosses triangle (a, b, c) (Möller–Trumbore, t in [0, 1]).
bool segment_hits_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& q,
                           const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                           const Eigen::Vector3d& c) {
  const Eigen::Vector3d d = q - p, e1 = b - a, e2 = c - a, h = d.cross(e2);
  const double det = e1.dot(h);
  if (std::abs(det) < 1e-14) return false;  // parallel (coplanar contact is not counted)
  const Eigen::Vector3d s = p - a;
  const double u = s.dot(h) / det;
  if (u < 0 || u > 1) return false;
  const Eigen::Vector3d k = s.cross(e1);
  const double v = d.dot(k) / det;
  if (v < 0 || u + v > 1) return false;
  const double t = e2.dot(k) / det;
  return t >= 0 && t <= 1;
}

// Two triangles intersect (not coplanar) iff an edge of one crosses the other.
bool triangles_intersect(const Eigen::Vector3d* A, const Eigen::Vector3d* B) {
  for (int e = 0; e < 3; ++e) {
    if (segment_hits_triangle(A[e], A[(e + 1) % 3], B[0], B[1], B[2])) return true;
    if (segment_hits_triangle(B[e], B[(e + 1) % 3], A[0], A[1], A[2])) return true;
  }
  return false;
}

// The triangles of link l posed by T, world frame.
std::vector<std::array<Eigen::Vector3d, 3>> world_triangles(const Obj& obj, std::size_t l,
                                                            const Eigen::Isometry3d& T) {
  std::vector<std::array<Eigen::Vector3d, 3>> out;
  for (const auto& m : obj.links[l].meshes)
    for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
      std::array<Eigen::Vector3d, 3> t;
      for (int k = 0; k < 3; ++k) t[std::size_t(k)] = T * m.V.row(m.F(f, k)).transpose();
      out.push_back(t);
    }
  return out;
}

bool links_intersect_brute_force(const Obj& obj, std::size_t a, std::size_t b,
                                 const std::vector<Eigen::Isometry3d>& T) {
  const auto ta = world_triangles(obj, a, T[a]), tb = world_triangles(obj, b, T[b]);
  for (const auto& x : ta)
    for (const auto& y : tb)
      if (triangles_intersect(x.data(), y.data())) return true;
  return false;
}

Eigen::VectorXd random_states(const Obj& obj, gmap::scene::detail::Rng& rng) {
  Eigen::VectorXd s = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
  for (std::size_t j = 0; j < obj.joints.size(); ++j)
    if (gmap::scene::is_movable(obj.joints[j].type)) s[Eigen::Index(j)] = rng.uniform();
  return s;
}

}  // namespace

// Storage furniture (doors on a shared divider, doors swinging over the next column's drawers)
// and ovens (a bottom door over a drawer) are where random states collide. Every checked pair at
// every random state must agree with the brute force, and both answers must occur.
TEST(PartCollisions, AgreesWithBruteForceTrianglesOnRandomStates) {
  int colliding = 0, free = 0;
  for (Category c : {Category::storage_furniture, Category::oven, Category::table}) {
    for (std::uint64_t seed = 0; seed < 12; ++seed) {
      const Obj obj = gmap::scene::generate_object<double>(c, seed);
      gmap_data::PartCollisions parts(obj);
      gmap::scene::detail::Rng rng(seed + 17);
      for (int k = 0; k < 6; ++k) {
        const Eigen::VectorXd q =
            gmap::scene::joint_positions_from_states(obj, random_states(obj, rng));
        const auto T = gmap::scene::forward_kinematics(obj, q);
        const auto hits = parts.intersecting(q);
        for (const auto& [a, b] : parts.pairs()) {
          const bool want = links_intersect_brute_force(obj, a, b, T);
          const bool got = std::find(hits.begin(), hits.end(), std::pair{a, b}) != hits.end();
          EXPECT_EQ(got, want) << gmap::scene::category_slug(c) << " seed " << seed << " draw " << k
                               << " links " << obj.links[a].name << ", " << obj.links[b].name;
          (want ? colliding : free) += 1;
        }
      }
    }
  }
  EXPECT_GT(colliding, 10);
  EXPECT_GT(free, 100);
}

// The states gmap-data keeps leave no pair of parts intersecting (brute force), most of them
// first draws, and the same seed gives the same states.
TEST(PartCollisions, DrawnStatesAreFreeAndDeterministic) {
  int redrawn = 0, samples = 0;
  for (std::uint64_t seed = 0; seed < 16; ++seed) {
    const Obj obj = gmap::scene::generate_object<double>(Category::storage_furniture, seed);
    gmap_data::PartCollisions parts(obj);
    for (int k = 0; k < 4; ++k) {
      Eigen::VectorXd s(Eigen::Index(obj.joints.size())), again = s;
      gmap::scene::detail::Rng rng(100 * seed + std::uint64_t(k)), rng2 = rng;
      const auto draw = [&](gmap::scene::detail::Rng& r) {
        return [&obj, &r](Eigen::VectorXd& st) { st = random_states(obj, r); };
      };
      const int draws = gmap_data::draw_free_states(obj, parts, draw(rng), s);
      gmap_data::draw_free_states(obj, parts, draw(rng2), again);
      EXPECT_EQ(s, again);
      EXPECT_GE(draws, 1);
      redrawn += draws > 1;
      ++samples;
      EXPECT_TRUE(((s.array() >= 0) && (s.array() <= 1)).all());
      const auto T =
          gmap::scene::forward_kinematics(obj, gmap::scene::joint_positions_from_states(obj, s));
      for (const auto& [a, b] : parts.pairs())
        EXPECT_FALSE(links_intersect_brute_force(obj, a, b, T))
            << "seed " << seed << " draw " << k << " links " << obj.links[a].name << ", "
            << obj.links[b].name;
    }
  }
  EXPECT_GT(redrawn, 0);  // some first draws collided (else this test checks nothing)
  EXPECT_LT(redrawn, samples);
}

// Parts that already touch with every joint closed (a door against the carcass it closes) are
// not checked, so the closed object is free and every checked pair is apart at rest.
TEST(PartCollisions, RestContactsAndRigidPairsAreNotChecked) {
  const Obj obj = gmap::scene::generate_object<double>(Category::storage_furniture, 3);
  gmap_data::PartCollisions parts(obj);
  const Eigen::VectorXd s0 = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
  const auto T0 =
      gmap::scene::forward_kinematics(obj, gmap::scene::joint_positions_from_states(obj, s0));
  EXPECT_TRUE(parts.intersecting(gmap::scene::joint_positions_from_states(obj, s0)).empty());
  for (const auto& [a, b] : parts.pairs()) {
    EXPECT_LT(a, b);
    EXPECT_FALSE(links_intersect_brute_force(obj, a, b, T0));
  }
  EXPECT_EQ(parts.checked_pairs(), parts.pairs().size());
}
