// Tests of gmap/scene/procedural_generator.hpp: every category builds valid objects with
// labelled, realistically limited movable parts that open toward the front (+x, checked by
// forward kinematics, independently of how the generator placed them), and the same seed gives
// the same bytes.
#include "gmap/scene/procedural_generator.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <set>
#include <string>

#include "gmap/scene/forward_kinematics.hpp"

using gmap::scene::ArticulationType;
using gmap::scene::Category;

namespace {

template <class S>
bool same_bytes(const gmap::scene::ArticulatedObject<S>& a,
                const gmap::scene::ArticulatedObject<S>& b) {
  if (a.links.size() != b.links.size() || a.joints.size() != b.joints.size()) return false;
  for (std::size_t l = 0; l < a.links.size(); ++l) {
    if (a.links[l].meshes.size() != b.links[l].meshes.size()) return false;
    for (std::size_t m = 0; m < a.links[l].meshes.size(); ++m) {
      const auto& x = a.links[l].meshes[m];
      const auto& y = b.links[l].meshes[m];
      if (x.V.size() != y.V.size() || x.F.size() != y.F.size()) return false;
      if (std::memcmp(x.V.data(), y.V.data(), sizeof(S) * std::size_t(x.V.size())) != 0)
        return false;
      if (std::memcmp(x.F.data(), y.F.data(), sizeof(int) * std::size_t(x.F.size())) != 0)
        return false;
    }
  }
  for (std::size_t j = 0; j < a.joints.size(); ++j)
    if (std::memcmp(a.joints[j].T_parent_joint.data(), b.joints[j].T_parent_joint.data(),
                    sizeof(S) * 16) != 0 ||
        a.joints[j].upper != b.joints[j].upper)
      return false;
  return true;
}

// Axis-aligned bounds of a link's meshes in the object frame at pose T.
template <class S>
void link_bounds(const gmap::scene::Link<S>& link, const Eigen::Transform<S, 3, Eigen::Isometry>& T,
                 Eigen::Vector3d& lo, Eigen::Vector3d& hi) {
  lo.setConstant(1e30);
  hi.setConstant(-1e30);
  for (const auto& m : link.meshes)
    for (Eigen::Index i = 0; i < m.V.rows(); ++i) {
      const Eigen::Vector3d p = (T * m.V.row(i).transpose()).template cast<double>();
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
}

template <class S>
struct GeneratorTest : ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(GeneratorTest, Scalars);

}  // namespace

TYPED_TEST(GeneratorTest, EveryCategoryBuildsValidLabelledObjects) {
  using S = TypeParam;
  for (Category c : gmap::scene::all_categories) {
    std::set<std::size_t> link_counts;
    for (std::uint64_t seed = 0; seed < 40; ++seed) {
      const auto obj = gmap::scene::generate_object<S>(c, seed);
      SCOPED_TRACE(obj.name);
      ASSERT_NO_THROW(gmap::scene::validate(obj));
      EXPECT_EQ(obj.category, gmap::scene::category_name(c));
      EXPECT_EQ(obj.links[0].semantic, "base");
      EXPECT_GE(obj.num_movable_joints(), 1u);
      link_counts.insert(obj.links.size());
      for (const auto& J : obj.joints) {
        EXPECT_EQ(J.parent, 0);
        EXPECT_EQ(J.closed_end, gmap::scene::ClosedEnd::lower);
        EXPECT_EQ(J.lower, S(0));
        const std::string& sem = obj.links[std::size_t(J.child)].semantic;
        if (J.type == ArticulationType::revolute) {
          EXPECT_EQ(sem, "door");
          EXPECT_GE(J.upper, S(1.3));  // ≥ 74°
          EXPECT_LE(J.upper, S(2.2));  // ≤ 126°
        } else {
          ASSERT_EQ(J.type, ArticulationType::prismatic);
          EXPECT_EQ(sem, "drawer");
          EXPECT_GT(J.upper, S(0.05));
          EXPECT_LT(J.upper, S(1.0));
        }
        EXPECT_FALSE(obj.links[std::size_t(J.child)].meshes.empty());
      }
      for (const auto& l : obj.links)
        for (const auto& m : l.meshes) {
          EXPECT_GT(m.F.rows(), 0);
          EXPECT_TRUE(m.V.allFinite());
        }
    }
    // Part counts vary within the categories whose layouts are randomized.
    if (c == Category::storage_furniture || c == Category::table || c == Category::refrigerator ||
        c == Category::oven) {
      EXPECT_GT(link_counts.size(), 1u) << gmap::scene::category_slug(c);
    }
  }
}

TYPED_TEST(GeneratorTest, PartsOpenTowardTheFrontAndStartClosed) {
  using S = TypeParam;
  for (Category c : gmap::scene::all_categories)
    for (std::uint64_t seed = 0; seed < 15; ++seed) {
      const auto obj = gmap::scene::generate_object<S>(c, seed);
      SCOPED_TRACE(obj.name);
      Eigen::Matrix<S, Eigen::Dynamic, 1> q0 =
          Eigen::Matrix<S, Eigen::Dynamic, 1>::Zero(Eigen::Index(obj.joints.size()));
      const auto T0 = gmap::scene::forward_kinematics(obj, q0);
      Eigen::Vector3d blo, bhi;
      link_bounds(obj.links[0], T0[0], blo, bhi);
      for (std::size_t j = 0; j < obj.joints.size(); ++j) {
        const auto& J = obj.joints[j];
        Eigen::Vector3d lo0, hi0, lo1, hi1;
        link_bounds(obj.links[std::size_t(J.child)], T0[std::size_t(J.child)], lo0, hi0);
        // Closed: the part lies within the body's footprint in y, z and no further forward than
        // a front panel plus a handle (10 cm) beyond the body.
        EXPECT_LE(hi0.x(), bhi.x() + 0.12);
        EXPECT_GE(lo0.y(), blo.y() - 1e-3);
        EXPECT_LE(hi0.y(), bhi.y() + 1e-3);
        // Opening by 30 % of the range moves the part's front forward (+x).
        Eigen::Matrix<S, Eigen::Dynamic, 1> q = q0;
        q[Eigen::Index(j)] = S(0.3) * J.upper;
        const auto T1 = gmap::scene::forward_kinematics(obj, q);
        link_bounds(obj.links[std::size_t(J.child)], T1[std::size_t(J.child)], lo1, hi1);
        EXPECT_GT(hi1.x(), hi0.x() + 0.02) << J.name;
      }
    }
}

TYPED_TEST(GeneratorTest, SameSeedSameBytesDifferentSeedDifferentObject) {
  using S = TypeParam;
  for (Category c : gmap::scene::all_categories) {
    const auto a = gmap::scene::generate_object<S>(c, 1234567);
    const auto b = gmap::scene::generate_object<S>(c, 1234567);
    const auto d = gmap::scene::generate_object<S>(c, 1234568);
    EXPECT_TRUE(same_bytes(a, b)) << gmap::scene::category_slug(c);
    EXPECT_FALSE(same_bytes(a, d)) << gmap::scene::category_slug(c);
    EXPECT_EQ(a.name, std::string(gmap::scene::category_slug(c)) + "_1234567");
  }
}

TEST(Generator, FloatIsTheCastOfDouble) {
  const auto d = gmap::scene::generate_object<double>(Category::oven, 5);
  const auto f = gmap::scene::generate_object<float>(Category::oven, 5);
  EXPECT_TRUE(same_bytes(d.cast<float>(), f));
}

TEST(Generator, RandomSourceIsPortable) {
  // std::mt19937_64's 10000th output is fixed by the C++ standard ([rand.predef]); Rng must use
  // exactly that engine so that sequences are the same on every standard library.
  gmap::scene::detail::Rng rng(5489u);
  std::uint64_t x = 0;
  for (int i = 0; i < 10000; ++i) x = rng.bits();
  EXPECT_EQ(x, 9981545732273789042ull);
  // Distributions are in range and unbiased enough (mean of U[0,1) and of N(0,1)).
  gmap::scene::detail::Rng r2(1);
  double su = 0, sn = 0, sn2 = 0;
  int hist[3] = {0, 0, 0};
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double u = r2.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double g = r2.normal();
    sn += g, sn2 += g * g;
    const int k = r2.uniform_int(-1, 1);
    ASSERT_GE(k, -1);
    ASSERT_LE(k, 1);
    ++hist[k + 1];
  }
  // 5-sigma bounds of the sample statistics.
  EXPECT_NEAR(su / n, 0.5, 5 * std::sqrt(1.0 / 12 / n));
  EXPECT_NEAR(sn / n, 0.0, 5 * std::sqrt(1.0 / n));
  EXPECT_NEAR(sn2 / n, 1.0, 5 * std::sqrt(2.0 / n));
  for (int h : hist) EXPECT_NEAR(h, n / 3.0, 5 * std::sqrt(n * (1 / 3.0) * (2 / 3.0)));
  EXPECT_NE(gmap::scene::detail::mix_seed(1, 0), gmap::scene::detail::mix_seed(2, 0));
  EXPECT_NE(gmap::scene::detail::mix_seed(1, 0), gmap::scene::detail::mix_seed(1, 1));
}

TEST(Generator, CategoryNames) {
  for (Category c : gmap::scene::all_categories) {
    EXPECT_EQ(gmap::scene::parse_category(gmap::scene::category_slug(c)), c);
    EXPECT_EQ(gmap::scene::parse_category(gmap::scene::category_name(c)), c);
  }
  EXPECT_EQ(gmap::scene::all_categories.size(), 8u);
  try {
    gmap::scene::parse_category("sofa");
    ADD_FAILURE();
  } catch (const gmap::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sofa"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("washing_machine"), std::string::npos);
  }
}
