#include "gmap/scene/joint_ground_truth.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "error_check.hpp"
#include "scene/object_fixtures.hpp"

template <class T>
class JointGroundTruthTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(JointGroundTruthTest, Scalars);

template class gmap::scene::JointGroundTruth<float>;
template class gmap::scene::JointGroundTruth<double>;

using gmap::scene::ArticulatedJoint;
using gmap::scene::ArticulationType;
using gmap::scene::ClosedEnd;

template <class S>
ArticulatedJoint<S> revolute(S lo, S hi, ClosedEnd end = ClosedEnd::nearest_zero) {
  ArticulatedJoint<S> J;
  J.name = "j";
  J.type = ArticulationType::revolute;
  J.lower = lo;
  J.upper = hi;
  J.closed_end = end;
  return J;
}

using gmap_test::error_of;

TYPED_TEST(JointGroundTruthTest, ClosedEndConvention) {
  using S = TypeParam;
  using namespace gmap::scene;
  // PartNet-Mobility ranges from the shared objects' SOURCES.md.
  auto a = revolute<S>(S(-0.0), S(1.5707963267948966));
  EXPECT_EQ(closed_position(a), S(0));
  EXPECT_FALSE(std::signbit(closed_position(a)));  // "-0.0" comes back as +0
  EXPECT_EQ(opening_sign(a), S(1));
  auto b = revolute<S>(S(-1.5708), S(-0.0));  // 8877: negative range, closed at the upper end
  EXPECT_EQ(closed_position(b), S(0));
  EXPECT_EQ(opening_sign(b), S(-1));
  auto c = revolute<S>(S(-0.576), S(0.136));  // 12085: straddles zero, nearest zero is 0.136
  EXPECT_EQ(closed_position(c), S(0.136));
  EXPECT_EQ(opening_sign(c), S(-1));
  auto tie = revolute<S>(S(-1), S(1));
  EXPECT_EQ(closed_position(tie), S(-1));
  auto lo = revolute<S>(S(-0.576), S(0.136), ClosedEnd::lower);
  EXPECT_EQ(closed_position(lo), S(-0.576));
  EXPECT_EQ(opening_sign(lo), S(1));
  auto hi = revolute<S>(S(0.2), S(1), ClosedEnd::upper);
  EXPECT_EQ(closed_position(hi), S(1));
  EXPECT_EQ(opening_sign(hi), S(-1));
  EXPECT_NEAR(joint_range(c), S(0.712), 4 * gmap::tol<S>::eps());
  // s = |q - c| / L by hand.
  EXPECT_NEAR(normalized_state(c, S(-0.2)), S((0.136 + 0.2) / 0.712), 8 * gmap::tol<S>::eps());
  EXPECT_EQ(normalized_state(c, S(0.136)), S(0));
  EXPECT_EQ(normalized_state(c, S(-0.576)), S(1));
  EXPECT_EQ(normalized_state(b, S(-1.5708)), S(1));
}

TYPED_TEST(JointGroundTruthTest, StateRoundTripAndContinuous) {
  using S = TypeParam;
  using namespace gmap::scene;
  for (auto J : {revolute<S>(S(-0.0), S(1.57)), revolute<S>(S(-1.5708), S(-0.0)),
                 revolute<S>(S(-0.576), S(0.136)), revolute<S>(S(0.2), S(1), ClosedEnd::upper)}) {
    for (int i = 0; i <= 10; ++i) {
      const S s = S(i) / S(10);
      const S q = joint_position_from_state(J, s);
      EXPECT_GE(q, J.lower);
      EXPECT_LE(q, J.upper);
      EXPECT_NEAR(normalized_state(J, q), s, 8 * gmap::tol<S>::eps());
    }
  }
  ArticulatedJoint<S> C;
  C.type = ArticulationType::continuous;
  C.lower = -gmap::constants<S>::pi();
  C.upper = gmap::constants<S>::pi();
  const double two_pi = 2 * std::acos(-1.0);
  EXPECT_EQ(closed_position(C), S(0));
  EXPECT_EQ(opening_sign(C), S(1));
  EXPECT_EQ(joint_range(C), gmap::constants<S>::two_pi());
  for (double q : {-7.0, -1.0, 0.0, 0.5, 3.0, 9.0}) {
    const double expected = (q - two_pi * std::floor(q / two_pi)) / two_pi;
    EXPECT_NEAR(double(normalized_state(C, S(q))), expected, 16 * double(gmap::tol<S>::eps()));
  }
  EXPECT_NEAR(joint_position_from_state(C, S(0.25)), S(two_pi / 4), 4 * gmap::tol<S>::eps());
}

TYPED_TEST(JointGroundTruthTest, ErrorPaths) {
  using S = TypeParam;
  using namespace gmap::scene;
  ArticulatedJoint<S> F;
  F.name = "fixed_one";
  EXPECT_NE(error_of([&] { closed_position(F); }).find("'fixed_one' is fixed"), std::string::npos);
  EXPECT_NE(error_of([&] { normalized_state(F, S(0)); }).find("fixed"), std::string::npos);
  auto empty = revolute<S>(S(0.5), S(0.5));
  EXPECT_NE(error_of([&] { joint_range(empty); }).find("empty range"), std::string::npos);
  auto J = revolute<S>(S(0), S(1));
  EXPECT_NE(error_of([&] { joint_position_from_state(J, S(1.5)); }).find("outside [0, 1]"),
            std::string::npos);
  EXPECT_NE(error_of([&] { joint_position_from_state(J, S(NAN)); }).find("not finite"),
            std::string::npos);
  EXPECT_NE(error_of([&] { normalized_state(J, S(2)); }).find("outside its limits"),
            std::string::npos);
  const auto o = gmap_test::cabinet<S>();
  const auto T = gmap::scene::forward_kinematics(o, gmap::scene::rest_state(o));
  const auto I = Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
  EXPECT_NE(error_of([&] { joint_ground_truth(o, T, 9, S(0), I); }).find("joint index 9"),
            std::string::npos);
  EXPECT_NE(error_of([&] { joint_ground_truth(o, T, 2, S(0), I); }).find("fixed"),
            std::string::npos);
  auto T_short = T;
  T_short.pop_back();
  EXPECT_NE(error_of([&] { joint_ground_truth(o, T_short, 1, S(0), I); }).find("link poses"),
            std::string::npos);
  Eigen::Matrix<S, 2, 1> s2;
  s2.setZero();
  EXPECT_NE(error_of([&] { joint_positions_from_states(o, s2); }).find("2 states for 4 joints"),
            std::string::npos);
}

// A joint whose parent or child is not a link index is refused by name, by the single-joint
// form and by the all-joints form (which used to read links[child] before the check).
TYPED_TEST(JointGroundTruthTest, InvalidLinkIndicesAreRefused) {
  using S = TypeParam;
  using namespace gmap::scene;
  const auto o = gmap_test::cabinet<S>();
  const auto T = forward_kinematics(o, rest_state(o));
  const auto I = Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
  const Eigen::Matrix<S, Eigen::Dynamic, 1> q = rest_state(o);
  const int L = static_cast<int>(o.links.size());
  for (const auto& [parent, child] : {std::pair{-1, 1}, std::pair{L, 1}, std::pair{0, -1},
                                      std::pair{0, L}, std::pair{0, 1 << 20}}) {
    auto bad = o;
    bad.joints[1].parent = parent;
    bad.joints[1].child = child;
    const std::string what = "joint '" + bad.joints[1].name + "' has invalid link indices";
    gmap::test::expect_error([&] { joint_ground_truth(bad, T, 1, q(1), I); },
                             "scene::joint_ground_truth", what);
    std::vector<JointGroundTruth<S>> out;
    gmap::test::expect_error([&] { joint_ground_truth(bad, T, q, I, out); },
                             "scene::joint_ground_truth", what);
  }
}

template <class S>
Eigen::Transform<S, 3, Eigen::Isometry> some_frame() {
  Eigen::Transform<S, 3, Eigen::Isometry> T = Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
  T.linear() = gmap_test::rpy_matrix<S>(S(-2.0), S(0.4), S(1.1));
  T.translation() << S(0.3), S(1.5), S(-2.0);
  return T;
}

// Moving joint j from s1 to s2 with forward_kinematics moves every vertex of the child link (and
// of its descendants) exactly as the ground truth's Joint::motion(s1, s2) says, in any frame.
TYPED_TEST(JointGroundTruthTest, MotionMatchesForwardKinematics) {
  using S = TypeParam;
  using namespace gmap::scene;
  const auto o = gmap_test::cabinet<S>();
  const auto T_FW = some_frame<S>();
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(0, 1);
  // descendants[j]: links carried by joint j (child and below)
  const std::vector<std::vector<int>> moved = {{3}, {1, 3}, {4}, {2, 4}};
  const S tol = S(256) * gmap::tol<S>::eps();  // a few composed rotations of unit-size points
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::Matrix<S, 4, 1> s_all;
    for (int j = 0; j < 4; ++j) s_all(j) = S(U(rng));
    const auto q1 = joint_positions_from_states(o, s_all);
    for (int j : {0, 1, 3}) {
      auto q2 = q1;
      const S s2 = S(U(rng));
      q2(j) = joint_position_from_state(o.joints[j], s2);
      const auto T1 = forward_kinematics(o, q1);
      const auto T2 = forward_kinematics(o, q2);
      const gmap::Joint<S> g = joint_ground_truth(o, T1, j, q1(j), T_FW);
      EXPECT_NEAR(g.axis.norm(), S(1), 4 * gmap::tol<S>::eps());
      EXPECT_NEAR(g.state, normalized_state(o.joints[j], q1(j)), 0);
      const auto M = g.motion(g.state, normalized_state(o.joints[j], q2(j)));
      for (int l : moved[j])
        for (const auto& mesh : o.links[l].meshes)
          for (int v = 0; v < mesh.V.rows(); ++v) {
            const Eigen::Matrix<S, 3, 1> p = mesh.V.row(v).transpose();
            const Eigen::Matrix<S, 3, 1> p1 = T_FW * (T1[l] * p), p2 = T_FW * (T2[l] * p);
            EXPECT_LT((M * p1 - p2).norm(), tol) << "joint " << j << " link " << l;
          }
      // Links the joint does not carry stay put.
      for (int l = 0; l < 5; ++l) {
        if (std::find(moved[j].begin(), moved[j].end(), l) == moved[j].end()) {
          EXPECT_TRUE(T1[l].matrix() == T2[l].matrix());
        }
      }
    }
  }
}

TYPED_TEST(JointGroundTruthTest, FrameInvarianceAndTypes) {
  using S = TypeParam;
  using namespace gmap::scene;
  const auto o = gmap_test::cabinet<S>();
  Eigen::Matrix<S, 4, 1> s;
  s << S(0.3), S(0.6), S(0), S(0.8);
  const auto q = joint_positions_from_states(o, s);
  const auto I = Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
  const auto T = some_frame<S>();
  std::vector<JointGroundTruth<S>> gw, gf;
  joint_ground_truth(o, q, I, gw);
  joint_ground_truth(o, q, T, gf);
  ASSERT_EQ(gw.size(), 3u);  // knob, door, drawer
  {
    // The overload on precomputed poses gives the same, and reuses `out`.
    std::vector<JointGroundTruth<S>> again(7);
    joint_ground_truth(o, forward_kinematics(o, q), q, T, again);
    ASSERT_EQ(again.size(), 3u);
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(again[k].name, gf[k].name);
      EXPECT_TRUE(again[k].params.axis == gf[k].params.axis);
      EXPECT_TRUE(again[k].params.origin == gf[k].params.origin);
    }
    const Eigen::Matrix<S, 2, 1> q_short = Eigen::Matrix<S, 2, 1>::Zero();
    EXPECT_THROW(joint_ground_truth(o, forward_kinematics(o, q), q_short, T, again),
                 gmap::invalid_argument);
  }
  ASSERT_EQ(gf.size(), 3u);
  EXPECT_EQ(gw[0].name, "knob_joint");
  EXPECT_EQ(gw[0].link_name, "knob");
  EXPECT_EQ(gw[0].semantic, "knob");
  EXPECT_EQ(gw[0].params.type, gmap::JointType::revolute);  // continuous reports revolute
  EXPECT_EQ(gw[1].params.type, gmap::JointType::revolute);
  EXPECT_EQ(gw[2].params.type, gmap::JointType::prismatic);
  EXPECT_EQ(gw[2].link, 2);
  const S tol = S(32) * gmap::tol<S>::eps();
  for (std::size_t k = 0; k < 3; ++k) {
    EXPECT_NEAR(gw[k].params.state, s(gw[k].joint), 8 * gmap::tol<S>::eps());
    EXPECT_EQ(gw[k].params.state, gf[k].params.state);
    EXPECT_EQ(gw[k].params.range, gf[k].params.range);
    EXPECT_LT((T.linear() * gw[k].params.axis - gf[k].params.axis).norm(), tol);
    EXPECT_LT((T * gw[k].params.origin - gf[k].params.origin).norm(), tol);
  }
  // Door: closed at the upper limit (-0), so o = -R·axis; s = 0.6 of range 1.2.
  const auto Tw = forward_kinematics(o, q);
  const Eigen::Matrix<S, 3, 1> door_axis_world =
      (Tw[0] * o.joints[1].T_parent_joint).linear() * o.joints[1].axis;
  EXPECT_LT((gw[1].params.axis + door_axis_world).norm(), tol);
  EXPECT_NEAR(gw[1].params.range, S(1.2), 4 * gmap::tol<S>::eps());
  // The door axis point lies on the hinge line through the joint origin.
  const Eigen::Matrix<S, 3, 1> d = gw[1].params.origin - o.joints[1].T_parent_joint.translation();
  EXPECT_LT(d.cross(door_axis_world).norm(), tol);
  // Drawer: u is a point on the drawer (inside its box in the drawer's frame).
  const Eigen::Matrix<S, 3, 1> u_link = Tw[2].inverse() * gw[2].params.origin;
  EXPECT_LT(u_link.cwiseAbs().maxCoeff(), S(0.3));
  EXPECT_LT(
      (gw[2].params.axis - (Tw[0] * o.joints[3].T_parent_joint).linear() * o.joints[3].axis).norm(),
      tol);  // closed at lower = 0: o = +axis
}
