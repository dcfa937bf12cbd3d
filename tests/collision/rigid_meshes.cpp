#include "gmap/collision/rigid_meshes.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <random>
#include <string>

template class gmap::RigidMeshes<float>;
template class gmap::RigidMeshes<double>;

namespace {

template <class S>
using V = typename gmap::RigidMeshes<S>::Vertices;
using F = gmap::RigidMeshes<double>::Faces;

// A box of half-extents h centred on the origin: 8 corners (bit c of the index = +h along axis c)
// and 12 outward triangles.
template <class S>
void box(const Eigen::Vector3d& h, V<S>& v, F& f) {
  v.resize(8, 3);
  for (int c = 0; c < 8; ++c)
    v.row(c) << S((c & 1) ? h.x() : -h.x()), S((c & 2) ? h.y() : -h.y()),
        S((c & 4) ? h.z() : -h.z());
  f.resize(12, 3);
  f << 0, 2, 3, 0, 3, 1, 4, 5, 7, 4, 7, 6, 0, 1, 5, 0, 5, 4, 2, 6, 7, 2, 7, 3, 0, 4, 6, 0, 6, 2, 1,
      3, 7, 1, 7, 5;
}

// The oracle, independent of FCL: two solid oriented boxes overlap iff no separating axis exists
// among the 3 + 3 face normals and the 9 edge cross products (the separating axis theorem).
bool boxes_overlap(const Eigen::Vector3d& ha, const Eigen::Isometry3d& Ta,
                   const Eigen::Vector3d& hb, const Eigen::Isometry3d& Tb) {
  const Eigen::Matrix3d A = Ta.linear(), B = Tb.linear();
  const Eigen::Vector3d d = Tb.translation() - Ta.translation();
  std::array<Eigen::Vector3d, 15> axes;
  int n = 0;
  for (int i = 0; i < 3; ++i) axes[std::size_t(n++)] = A.col(i);
  for (int i = 0; i < 3; ++i) axes[std::size_t(n++)] = B.col(i);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) axes[std::size_t(n++)] = A.col(i).cross(B.col(j));
  for (const auto& axis : axes) {
    if (axis.squaredNorm() < 1e-12) continue;  // parallel edges: covered by the face normals
    double ra = 0, rb = 0;
    for (int i = 0; i < 3; ++i) {
      ra += ha[i] * std::abs(A.col(i).dot(axis));
      rb += hb[i] * std::abs(B.col(i).dot(axis));
    }
    if (std::abs(d.dot(axis)) > ra + rb) return false;
  }
  return true;
}

// Whether every corner of box b lies strictly inside box a (then the surfaces do not meet).
bool inside(const Eigen::Vector3d& ha, const Eigen::Isometry3d& Ta, const Eigen::Vector3d& hb,
            const Eigen::Isometry3d& Tb) {
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner((c & 1) ? hb.x() : -hb.x(), (c & 2) ? hb.y() : -hb.y(),
                                 (c & 4) ? hb.z() : -hb.z());
    const Eigen::Vector3d p = Ta.inverse() * (Tb * corner);
    if ((p.cwiseAbs().array() >= ha.array()).any()) return false;
  }
  return true;
}

// The mesh of a unit cube centred on the origin.
template <class S>
struct UnitCube {
  V<S> v;
  F f;
  UnitCube() { box<S>(Eigen::Vector3d(0.5, 0.5, 0.5), v, f); }
};

}  // namespace

template <class S>
class RigidMeshesTest : public ::testing::Test {
 protected:
  const UnitCube<S> cube;       // the mesh the single-case tests use
  gmap::RigidMeshes<S> meshes;  // empty
};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(RigidMeshesTest, Scalars);

// Random pairs of boxes against the separating axis theorem. FCL reports surface intersections,
// so configurations with one box wholly inside the other are counted apart (and must be reported
// as not intersecting), and those within 1e-3 of touching are left out (FCL's float tolerance).
TYPED_TEST(RigidMeshesTest, RandomBoxPairsMatchTheSeparatingAxisTheorem) {
  using S = TypeParam;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0), size(0.05, 0.6);
  int hits = 0, misses = 0, nested = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const Eigen::Vector3d ha(size(rng), size(rng), size(rng)), hb(size(rng), size(rng), size(rng));
    gmap::RigidMeshes<S> meshes;
    V<S> va, vb;
    F fa, fb;
    box<S>(ha, va, fa);
    box<S>(hb, vb, fb);
    meshes.add_mesh(meshes.add_body(), va, fa);
    meshes.add_mesh(meshes.add_body(), vb, fb);
    meshes.finalize();
    const auto pose = [&] {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized().matrix();
      T.translation() = Eigen::Vector3d(u(rng), u(rng), u(rng));
      return T;
    };
    const Eigen::Isometry3d Ta = pose(), Tb = pose();
    const bool want = boxes_overlap(ha, Ta, hb, Tb);
    // Near-touching configurations: the oracle's answer changes within 1e-3 of growth/shrink.
    if (boxes_overlap(ha.array() + 1e-3, Ta, hb.array() + 1e-3, Tb) !=
        boxes_overlap(ha.array() - 1e-3, Ta, hb.array() - 1e-3, Tb))
      continue;
    const bool got = meshes.intersects(0, Ta.template cast<S>(), 1, Tb.template cast<S>());
    if (want && (inside(ha, Ta, hb, Tb) || inside(hb, Tb, ha, Ta))) {
      EXPECT_FALSE(got) << "trial " << trial << ": nested boxes have no surface contact";
      ++nested;
      continue;
    }
    EXPECT_EQ(got, want) << "trial " << trial;
    (want ? hits : misses) += 1;
  }
  // Both outcomes must be exercised often enough for the comparison to mean something.
  EXPECT_GT(hits, 60);
  EXPECT_GT(misses, 60);
}

TYPED_TEST(RigidMeshesTest, MovingOneBodyChangesTheAnswerAndEmptyBodiesNeverCollide) {
  using S = TypeParam;
  using Iso = typename gmap::RigidMeshes<S>::Iso3;
  const auto& [v, f] = this->cube;
  auto& meshes = this->meshes;
  const std::size_t a = meshes.add_body(), b = meshes.add_body(), empty = meshes.add_body();
  meshes.add_mesh(a, v, f);
  meshes.add_mesh(b, v, f);
  meshes.finalize();
  EXPECT_EQ(meshes.size(), 3u);
  Iso Tb = Iso::Identity();
  for (double x : {0.6, 0.99, 1.01, 1.5}) {  // unit cubes overlap while the offset is below 1
    Tb.translation() = Eigen::Matrix<S, 3, 1>(S(x), S(0.2), S(0));
    EXPECT_EQ(meshes.intersects(a, Iso::Identity(), b, Tb), x < 1.0) << "offset " << x;
  }
  EXPECT_FALSE(meshes.intersects(a, Iso::Identity(), empty, Iso::Identity()));
}

TYPED_TEST(RigidMeshesTest, BadUseThrowsNamingTheFunction) {
  using S = TypeParam;
  using Iso = typename gmap::RigidMeshes<S>::Iso3;
  const auto& [v, f] = this->cube;
  auto& meshes = this->meshes;
  const auto expect_message = [](auto&& call, const char* prefix) {
    try {
      call();
      ADD_FAILURE() << "no exception, expected one starting with " << prefix;
    } catch (const std::exception& e) {
      EXPECT_EQ(std::string(e.what()).rfind(prefix, 0), 0u) << e.what();
    }
  };
  expect_message([&] { meshes.add_mesh(0, v, f); }, "[gmap] RigidMeshes::add_mesh: body 0");
  meshes.add_body();
  F bad = f;
  bad(3, 1) = 8;
  EXPECT_THROW(meshes.add_mesh(0, v, bad), gmap::invalid_argument);
  V<S> nan = v;
  nan(2, 0) = std::numeric_limits<S>::quiet_NaN();
  EXPECT_THROW(meshes.add_mesh(0, nan, f), gmap::invalid_argument);
  expect_message([&] { meshes.intersects(0, Iso::Identity(), 0, Iso::Identity()); },
                 "[gmap] RigidMeshes::intersects: call finalize()");  // before finalize
  EXPECT_THROW(meshes.intersects(0, Iso::Identity(), 0, Iso::Identity()), gmap::runtime_error);
  meshes.add_mesh(0, v, f);
  meshes.add_body();
  meshes.finalize();
  EXPECT_THROW(meshes.intersects(0, Iso::Identity(), 0, Iso::Identity()), gmap::invalid_argument);
  EXPECT_THROW(meshes.intersects(0, Iso::Identity(), 2, Iso::Identity()), gmap::invalid_argument);
  EXPECT_THROW(meshes.add_mesh(0, v, f), gmap::runtime_error);  // after finalize
}
