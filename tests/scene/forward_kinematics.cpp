#include "gmap/scene/forward_kinematics.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "scene/object_fixtures.hpp"

template <class T>
class ForwardKinematicsTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(ForwardKinematicsTest, Scalars);

using M4 = Eigen::Matrix4d;

// Independent oracle: homogeneous 4×4 matrices and Rodrigues' formula written out by hand.
static M4 homogeneous(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  M4 H = M4::Identity();
  H.topLeftCorner<3, 3>() = R;
  H.topRightCorner<3, 1>() = t;
  return H;
}
static Eigen::Matrix3d rodrigues(const Eigen::Vector3d& axis, double theta) {
  const Eigen::Vector3d k = axis / axis.norm();
  Eigen::Matrix3d K;
  K << 0, -k.z(), k.y(), k.z(), 0, -k.x(), -k.y(), k.x(), 0;
  return Eigen::Matrix3d::Identity() + std::sin(theta) * K + (1 - std::cos(theta)) * K * K;
}
template <class S>
static M4 origin_of(const gmap::scene::ArticulatedJoint<S>& J) {
  return J.T_parent_joint.matrix().template cast<double>();
}

TYPED_TEST(ForwardKinematicsTest, MatchesHandComposedChain) {
  using S = TypeParam;
  const auto o = gmap_test::cabinet<S>();
  const auto od = o.template cast<double>();
  // joints: 0 knob (door->knob), 1 door (base->door), 2 handle (drawer->handle), 3 drawer
  Eigen::Matrix<S, 4, 1> q;
  q << S(2.5), S(-0.7), S(0), S(0.21);
  std::vector<Eigen::Transform<S, 3, Eigen::Isometry>> T;
  gmap::scene::forward_kinematics(o, q, T);
  ASSERT_EQ(T.size(), 5u);

  const double qd[4] = {double(q(0)), double(q(1)), double(q(2)), double(q(3))};
  const M4 H_door = origin_of(od.joints[1]) *
                    homogeneous(rodrigues(od.joints[1].axis, qd[1]), Eigen::Vector3d::Zero());
  const M4 H_knob = H_door * origin_of(od.joints[0]) *
                    homogeneous(rodrigues(od.joints[0].axis, qd[0]), Eigen::Vector3d::Zero());
  const M4 H_drawer =
      origin_of(od.joints[3]) * homogeneous(Eigen::Matrix3d::Identity(), qd[3] * od.joints[3].axis);
  const M4 H_handle = H_drawer * origin_of(od.joints[2]);
  const M4 expected[5] = {M4::Identity(), H_door, H_drawer, H_knob, H_handle};
  // A few rounding steps per composed transform, on coordinates of order 1.
  const double tol = 64 * double(gmap::tol<S>::eps());
  for (int l = 0; l < 5; ++l)
    EXPECT_LT((T[l].matrix().template cast<double>() - expected[l]).cwiseAbs().maxCoeff(), tol)
        << "link " << l;

  // With a root pose: every link pose is premultiplied.
  Eigen::Transform<S, 3, Eigen::Isometry> T_root =
      Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
  T_root.linear() = gmap_test::rpy_matrix<S>(S(0.3), S(0.2), S(-1));
  T_root.translation() << S(1), S(-2), S(0.5);
  std::vector<Eigen::Transform<S, 3, Eigen::Isometry>> T2;
  gmap::scene::forward_kinematics(o, q, T2, T_root);
  const M4 Hr = T_root.matrix().template cast<double>();
  for (int l = 0; l < 5; ++l)
    EXPECT_LT((T2[l].matrix().template cast<double>() - Hr * expected[l]).cwiseAbs().maxCoeff(),
              4 * tol)
        << "link " << l;

  // By-value wrapper agrees.
  const auto T3 = gmap::scene::forward_kinematics(o, q);
  for (int l = 0; l < 5; ++l) EXPECT_TRUE(T3[l].matrix() == T[l].matrix());
}

TYPED_TEST(ForwardKinematicsTest, RestStateAndLimits) {
  using S = TypeParam;
  const auto o = gmap_test::cabinet<S>();
  const auto q0 = gmap::scene::rest_state(o);
  ASSERT_EQ(q0.size(), 4);
  for (int j = 0; j < 4; ++j) EXPECT_EQ(q0(j), S(0));
  std::vector<Eigen::Transform<S, 3, Eigen::Isometry>> T;
  gmap::scene::forward_kinematics(o, q0, T);
  // At rest the door frame is just its origin.
  EXPECT_LT((T[1].matrix() - o.joints[1].T_parent_joint.matrix()).cwiseAbs().maxCoeff(),
            S(4) * gmap::tol<S>::eps());
  // Limits themselves are accepted, continuous joints take any angle.
  Eigen::Matrix<S, 4, 1> q;
  q << S(100), S(-1.2), S(0), S(0.3);
  EXPECT_NO_THROW(gmap::scene::forward_kinematics(o, q, T));
}

using gmap_test::error_of;

TYPED_TEST(ForwardKinematicsTest, ErrorPaths) {
  using S = TypeParam;
  auto o = gmap_test::cabinet<S>();
  std::vector<Eigen::Transform<S, 3, Eigen::Isometry>> T;
  Eigen::Matrix<S, Eigen::Dynamic, 1> q = gmap::scene::rest_state(o);
  Eigen::Matrix<S, 3, 1> q3 = Eigen::Matrix<S, 3, 1>::Zero();
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(o, q3, T); }).find("q has 3 entries"),
            std::string::npos);
  q(3) = S(0.31);
  const auto e = error_of([&] { gmap::scene::forward_kinematics(o, q, T); });
  EXPECT_NE(e.find("[gmap] scene::forward_kinematics: joint 'drawer_joint'"), std::string::npos)
      << e;
  EXPECT_NE(e.find("outside its limits"), std::string::npos) << e;
  q(3) = S(0);
  q(1) = S(0.01);
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(o, q, T); }).find("door_joint"),
            std::string::npos);
  q(1) = S(0);
  q(2) = std::numeric_limits<S>::quiet_NaN();  // even a fixed joint's entry must be finite
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(o, q, T); }).find("finite"),
            std::string::npos);
  q(2) = S(0);
  auto bad = o;
  bad.joints[1].parent = 3;  // cycle door <-> knob, unreachable from the root
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(bad, q, T); }).find("not connected"),
            std::string::npos);
  bad = o;
  bad.joints[3].child = 0;
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(bad, q, T); }).find("root"),
            std::string::npos);
  bad = o;
  bad.joints[3].child = 9;
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(bad, q, T); }).find("outside [0, 5)"),
            std::string::npos);
  gmap::scene::ArticulatedObject<S> empty;
  Eigen::Matrix<S, 0, 1> q_empty;
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(empty, q_empty, T); }).find("no links"),
            std::string::npos);
  Eigen::Transform<S, 3, Eigen::Isometry> T_nan =
      Eigen::Transform<S, 3, Eigen::Isometry>::Identity();
  T_nan(0, 3) = std::numeric_limits<S>::infinity();
  EXPECT_NE(error_of([&] { gmap::scene::forward_kinematics(o, q, T, T_nan); }).find("T_world_root"),
            std::string::npos);
}
