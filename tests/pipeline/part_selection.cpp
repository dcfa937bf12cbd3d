// Tests of gmap/pipeline/part_selection.hpp: which part a command names, on a synthetic front
// view (two doors, two drawers in one column, a door too small to count), against centroids and
// orderings computed independently in the test; and the errors.
#include "gmap/pipeline/part_selection.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <string>

#include "error_check.hpp"

namespace {

template <class T>
class PartSelection : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(PartSelection, Scalars);

// Parts (label = index + 1): 1 door at x = −0.3, 2 door at x = +0.3, 3 drawer at (0, −0.1),
// 4 drawer at (0, +0.2) (below 3: y is down), 5 a door at x = −0.8 with only 10 points; static
// points around. Camera axes: x right, y down.
template <class S>
struct Scene {
  gmap::PointCloud<S> cloud;
  gmap::Perception<S> perception;
  Scene() {
    const double cx[] = {-0.3, 0.3, 0.0, 0.0, -0.8}, cy[] = {0, 0, -0.1, 0.2, 0};
    const int n[] = {80, 70, 60, 60, 10};
    const bool door[] = {true, true, false, false, true};
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> u(-0.04, 0.04);
    int total = 100;
    for (int k : n) total += k;
    cloud.resize(total, 3);
    int row = 0;
    for (int i = 0; i < 100; ++i, ++row) {
      cloud.row(row) << S(u(rng) * 20), S(u(rng) * 20), S(1.5);
      perception.part_label.push_back(0);
    }
    for (int k = 0; k < 5; ++k) {
      gmap::PerceivedPart<S> part;
      part.semantic = door[k] ? "door" : "drawer";
      part.joint.type = door[k] ? gmap::JointType::revolute : gmap::JointType::prismatic;
      part.joint.axis =
          door[k] ? Eigen::Matrix<S, 3, 1>(0, 1, 0) : Eigen::Matrix<S, 3, 1>(0, 0, -1);
      perception.parts.push_back(part);
      for (int i = 0; i < n[k]; ++i, ++row) {
        cloud.row(row) << S(cx[k] + u(rng)), S(cy[k] + u(rng)), S(1.2 + u(rng));
        perception.part_label.push_back(k + 1);
      }
    }
  }
};

std::size_t pick(const char* text, const Scene<double>& s) {
  return gmap::select_part(s.cloud, s.perception, gmap::Command::parse(text));
}

TYPED_TEST(PartSelection, CommandsNameTheExpectedParts) {
  using S = TypeParam;
  const Scene<S> s;
  auto sel = [&](const char* text) {
    return gmap::select_part(s.cloud, s.perception, gmap::Command::parse(text));
  };
  // Independent expectations from the layout: part 5 is ignored (10 < 50 points).
  EXPECT_EQ(sel("open the left door"), 0u);
  EXPECT_EQ(sel("open the right door"), 1u);
  EXPECT_EQ(sel("open door 2"), 1u);
  EXPECT_EQ(sel("open the door"), 0u);
  EXPECT_EQ(sel("open the top drawer"), 2u);
  EXPECT_EQ(sel("open the bottom drawer"), 3u);
  EXPECT_EQ(sel("open drawer 2"), 3u);  // one column, top to bottom
  // "part 3": all kinds, column by column from the left: door 1 (x −0.3), then the drawers'
  // column (x 0: top 3, bottom 4), then door 2.
  EXPECT_EQ(sel("open part 3"), 3u);
  EXPECT_EQ(sel("open part 4"), 1u);
}

TEST(PartSelection, LoweringTheThresholdAdmitsTheSmallDoor) {
  const Scene<double> s;
  gmap::PartSelectionOptions<double> o;
  o.min_points = 5;
  EXPECT_EQ(gmap::select_part(s.cloud, s.perception, gmap::Command::parse("open the left door"), o),
            4u);
  EXPECT_EQ(pick("open the left door", s), 0u);
}

TEST(PartSelection, OtherAxesFollowTheFrame) {
  // Mirror the frame: "right" = −x, so the left door is now the one at x = +0.3.
  const Scene<double> s;
  gmap::PartSelectionOptions<double> o;
  o.right = -Eigen::Vector3d::UnitX();
  EXPECT_EQ(gmap::select_part(s.cloud, s.perception, gmap::Command::parse("open the left door"), o),
            1u);
}

TEST(PartSelection, TheSemanticLabelNamesTheKindBeforeTheJoint) {
  gmap::PerceivedPart<double> p;
  const auto kind = [&](const char* semantic, gmap::JointType t) {
    p.semantic = semantic;
    p.joint.type = t;
    return gmap::part_kind(p);
  };
  using gmap::JointType;
  using gmap::PartKind;
  EXPECT_EQ(kind("door", JointType::prismatic), PartKind::door);  // a sliding door
  EXPECT_EQ(kind("slider_drawer", JointType::prismatic), PartKind::drawer);
  EXPECT_EQ(kind("rotation_door", JointType::revolute), PartKind::door);
  EXPECT_EQ(kind("drawer", JointType::revolute), PartKind::drawer);
  EXPECT_EQ(kind("", JointType::prismatic), PartKind::drawer);  // unlabelled: by its joint
  EXPECT_EQ(kind("", JointType::revolute), PartKind::door);
  EXPECT_EQ(kind("lid", JointType::revolute), PartKind::door);

  // In select_part: door 2 (x = +0.3) becomes a sliding door; "the right door" is still it, and
  // the drawers' column does not count as doors although door 2 now slides like them.
  Scene<double> s;
  s.perception.parts[1].joint.type = JointType::prismatic;
  s.perception.parts[1].joint.axis = Eigen::Vector3d(1, 0, 0);
  EXPECT_EQ(pick("open the right door", s), 1u);
  EXPECT_EQ(pick("open door 2", s), 1u);
  EXPECT_EQ(pick("open the bottom drawer", s), 3u);
  EXPECT_EQ(pick("open drawer 2", s), 3u);
  // Without labels the same part is a drawer: it joins the drawers, right of their column.
  for (auto& part : s.perception.parts) part.semantic.clear();
  EXPECT_EQ(pick("open the right door", s), 0u);  // the only revolute part left with 50+ points
  EXPECT_EQ(pick("open drawer 3", s), 1u);
}

TEST(PartSelection, ErrorsSayWhatToDo) {
  const Scene<double> s;
  try {
    pick("open door 3", s);
    ADD_FAILURE() << "no error for door 3";
  } catch (const gmap::runtime_error& e) {
    EXPECT_STREQ(e.what(),
                 "[gmap] select_part: the command names part 3 but only 2 such parts are visible; "
                 "use a number from 1 to 2");
  }
  Scene<double> only_doors;
  for (auto& l : only_doors.perception.part_label)
    if (l == 3 || l == 4) l = 0;
  EXPECT_THROW(gmap::select_part(only_doors.cloud, only_doors.perception,
                                 gmap::Command::parse("open the drawer")),
               gmap::runtime_error);
  Scene<double> bad;
  bad.perception.part_label.pop_back();
  try {
    pick("open the door", bad);
    ADD_FAILURE();
  } catch (const gmap::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("[gmap] select_part: the perception labels", 0), 0u)
        << e.what();
  }
  bad = Scene<double>();
  bad.perception.part_label[3] = 9;
  EXPECT_THROW(pick("open the door", bad), gmap::invalid_argument);
  // The cloud must be #P by 3 (a dynamic-width matrix with 2 or 4 columns is refused).
  const Scene<double> good;
  const auto cmd = gmap::Command::parse("open the door");
  for (Eigen::Index c : {2, 4}) {
    const Eigen::MatrixXd wide = Eigen::MatrixXd::Zero(good.cloud.rows(), c);
    gmap::test::expect_error([&] { gmap::select_part(wide, good.perception, cmd); }, "select_part",
                             "cloud has " + std::to_string(c) + " columns; pass #P by 3");
  }
}

}  // namespace

// Three doors whose centroids chain within column_tolerance (0.05 m): A (0, 0.3), B (0.04, −0.2),
// C (0.08, −0.5). "Within a tolerance" is not transitive (A~B, B~C, not A~C), and comparing that
// way made a cycle (C < B by y, B < A by y, A < C by x) and the numbering depend on the parts'
// order. Columns come first: {A, B} (B within 0.05 of the column's leftmost A), then {C}; so door
// 1 = B, door 2 = A, door 3 = C, whatever the order of the parts.
TEST(PartSelectionOrder, ChainedCentroidsNumberTheSameInEveryOrder) {
  const double cx[] = {0.0, 0.04, 0.08}, cy[] = {0.3, -0.2, -0.5};
  int perm[] = {0, 1, 2};
  do {
    gmap::PointCloud<double> cloud(3 * 60, 3);
    gmap::Perception<double> p;
    for (int k = 0; k < 3; ++k) {
      gmap::PerceivedPart<double> part;
      part.semantic = "door";
      part.joint.type = gmap::JointType::revolute;
      part.joint.axis = Eigen::Vector3d(0, 1, 0);
      p.parts.push_back(part);
    }
    for (int k = 0; k < 3; ++k)  // label k + 1 holds physical part perm[k]
      for (int i = 0; i < 60; ++i) {
        const double d = (i % 2 ? 1 : -1) * 0.01 * (i / 2 % 5);  // symmetric: exact centroid
        cloud.row(k * 60 + i) << cx[perm[k]] + d, cy[perm[k]] - d, 1.0;
        p.part_label.push_back(k + 1);
      }
    const int expected[] = {1, 0, 2};  // B, A, C
    for (int n = 1; n <= 3; ++n) {
      const std::size_t got =
          gmap::select_part(cloud, p, gmap::Command::parse("open door " + std::to_string(n)));
      EXPECT_EQ(perm[got], expected[n - 1])
          << "door " << n << ", order " << perm[0] << perm[1] << perm[2];
    }
  } while (std::next_permutation(perm, perm + 3));
}
