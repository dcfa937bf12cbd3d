// gmap/gmap.hpp compiles on its own (no other include, no link beyond Eigen and threads) and its
// pieces work together: a cloud normalized (eq. 1), a revolute joint moved by Rodrigues (eq. 19)
// against Eigen::AngleAxis, and a loss of the same rotation's axis (eq. 12) equal to zero.
#include "gmap/gmap.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstring>

TEST(Umbrella, VersionMatchesTheProject) {
  EXPECT_STREQ(GMAP_VERSION_STRING, GMAP_PROJECT_VERSION);
}

TEST(Umbrella, AreasComposeThroughOneInclude) {
  gmap::RowMatrix<double> P = gmap::RowMatrix<double>::Random(50, 3);
  const auto r = gmap::normalize(P);
  EXPECT_NEAR(r.points.rowwise().norm().maxCoeff(), 1.0, 1e-12);
  gmap::Joint<double> j;
  j.type = gmap::JointType::revolute;
  j.axis = Eigen::Vector3d(0, 0, 1);
  j.origin = Eigen::Vector3d(1, 0, 0);
  j.range = 1.0;
  const Eigen::Vector3d p(2, 0, 0);
  const Eigen::Vector3d moved = j.motion(0.0, 0.5) * p;
  const Eigen::Vector3d oracle =
      Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) * (p - j.origin) + j.origin;
  EXPECT_LT((moved - oracle).norm(), 1e-12);
  gmap::RowMatrix<double> o(1, 3), oh(1, 3);
  o << 0, 0, 2;
  oh << 0, 0, 1;
  EXPECT_EQ(gmap::loss::axis_orientation_loss(o, oh), 0.0);
}
