#include "gmap/scene/articulated_object.hpp"

#include <gtest/gtest.h>

#include <string>

#include "scene/object_fixtures.hpp"

template class gmap::scene::ArticulatedObject<float>;
template class gmap::scene::ArticulatedObject<double>;

template <class T>
class ArticulatedObjectTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(ArticulatedObjectTest, Scalars);

using gmap_test::error_of;

TYPED_TEST(ArticulatedObjectTest, LookupsAndCounts) {
  using S = TypeParam;
  const auto o = gmap_test::cabinet<S>();
  EXPECT_EQ(o.link_index("base"), 0);
  EXPECT_EQ(o.link_index("knob"), 3);
  EXPECT_EQ(o.link_index("nope"), -1);
  EXPECT_EQ(o.joint_index("drawer_joint"), 3);
  EXPECT_EQ(o.joint_index("nope"), -1);
  EXPECT_EQ(o.parent_joint(3), 0);
  EXPECT_EQ(o.parent_joint(0), -1);
  EXPECT_EQ(o.num_movable_joints(), 3u);
  EXPECT_TRUE(gmap::scene::is_movable(gmap::scene::ArticulationType::continuous));
  EXPECT_FALSE(gmap::scene::is_movable(gmap::scene::ArticulationType::fixed));
  EXPECT_NO_THROW(gmap::scene::validate(o));
}

TYPED_TEST(ArticulatedObjectTest, CastKeepsEverything) {
  using S = TypeParam;
  const auto o = gmap_test::cabinet<S>();
  const auto d = o.template cast<double>();
  ASSERT_EQ(d.links.size(), o.links.size());
  ASSERT_EQ(d.joints.size(), o.joints.size());
  EXPECT_EQ(d.name, o.name);
  EXPECT_EQ(d.category, o.category);
  for (std::size_t i = 0; i < o.links.size(); ++i) {
    EXPECT_EQ(d.links[i].semantic, o.links[i].semantic);
    ASSERT_EQ(d.links[i].meshes.size(), o.links[i].meshes.size());
    for (std::size_t m = 0; m < o.links[i].meshes.size(); ++m) {
      EXPECT_EQ(d.links[i].meshes[m].F, o.links[i].meshes[m].F);
      EXPECT_EQ(d.links[i].meshes[m].V, o.links[i].meshes[m].V.template cast<double>());
    }
  }
  for (std::size_t j = 0; j < o.joints.size(); ++j) {
    EXPECT_EQ(d.joints[j].name, o.joints[j].name);
    EXPECT_EQ(d.joints[j].type, o.joints[j].type);
    EXPECT_EQ(d.joints[j].parent, o.joints[j].parent);
    EXPECT_EQ(d.joints[j].child, o.joints[j].child);
    EXPECT_EQ(d.joints[j].lower, double(o.joints[j].lower));
    EXPECT_EQ(d.joints[j].upper, double(o.joints[j].upper));
    EXPECT_EQ(d.joints[j].axis, o.joints[j].axis.template cast<double>());
    EXPECT_EQ(d.joints[j].closed_end, o.joints[j].closed_end);
  }
}

TYPED_TEST(ArticulatedObjectTest, ValidateRefusesBrokenTrees) {
  using S = TypeParam;
  using gmap::scene::validate;
  {
    gmap::scene::ArticulatedObject<S> empty;
    EXPECT_NE(error_of([&] { validate(empty); }).find("no links"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints.pop_back();
    EXPECT_NE(error_of([&] { validate(o); }).find("one joint per non-root link"),
              std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[1].parent = 7;
    EXPECT_NE(error_of([&] { validate(o); }).find("door_joint"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[3].child = 0;
    EXPECT_NE(error_of([&] { validate(o); }).find("root"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[3].child = 1;  // the door has two parents, the drawer none
    EXPECT_NE(error_of([&] { validate(o); }).find("child of two joints"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[2].parent = 4;  // handle -> itself
    EXPECT_NE(error_of([&] { validate(o); }).find("to itself"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[1].parent = 3;  // door <- knob <- door: a cycle, cut from the root
    EXPECT_NE(error_of([&] { validate(o); }).find("not connected"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[1].axis *= S(2);
    EXPECT_NE(error_of([&] { validate(o); }).find("unit axis"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[3].lower = S(1);
    EXPECT_NE(error_of([&] { validate(o); }).find("lower <= upper"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.joints[3].T_parent_joint.translation()(0) = std::numeric_limits<S>::infinity();
    EXPECT_NE(error_of([&] { validate(o); }).find("non-finite origin"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.links[2].meshes[0].F(0, 0) = 8;
    EXPECT_NE(error_of([&] { validate(o); }).find("face indices"), std::string::npos);
  }
  {
    auto o = gmap_test::cabinet<S>();
    o.links[2].meshes[0].V(0, 0) = std::numeric_limits<S>::quiet_NaN();
    EXPECT_NE(error_of([&] { validate(o); }).find("non-finite vertices"), std::string::npos);
  }
}
