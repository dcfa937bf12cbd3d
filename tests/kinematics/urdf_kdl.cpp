// The joint model against a real URDF: PartNet-Mobility 40147 (a cabinet with a door on a
// revolute joint and a drawer on a prismatic one). The world-frame gmap::Joint is built here
// from urdfdom's model (composing the URDF origins from the root); joint.motion(s0, s1) applied
// to the child link's pose at s0 must equal the forward kinematics that orocos-KDL computes
// (through kdl_parser) at s1.
#include <gtest/gtest.h>

#include <urdf_parser/urdf_parser.h>
#include <Eigen/Geometry>
#include <fstream>
#include <kdl/frames.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/tree.hpp>
#include <kdl/treefksolverpos_recursive.hpp>
#include <kdl_parser/kdl_parser.hpp>
#include <sstream>
#include <string>

#include "gmap/kinematics/joint.hpp"

namespace {

const char* kUrdf = GMAP_SOURCE_DIR "/../shared/data/partnet_mobility/40147/mobility.urdf";

// urdfdom refuses a <limit> without effort and velocity, which PartNet-Mobility omits.
std::string add_limit_attributes(std::string xml) {
  std::size_t pos = 0;
  while ((pos = xml.find("<limit", pos)) != std::string::npos) {
    const std::size_t end = xml.find('>', pos);
    if (end == std::string::npos) break;
    std::string tag = xml.substr(pos, end - pos);
    std::string add;
    if (tag.find("effort") == std::string::npos) add += " effort=\"1\"";
    if (tag.find("velocity") == std::string::npos) add += " velocity=\"1\"";
    xml.insert(pos + 6, add);
    pos = end + add.size();
  }
  return xml;
}

Eigen::Isometry3d to_eigen(const urdf::Pose& p) {
  double x, y, z, w;
  p.rotation.getQuaternion(x, y, z, w);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(w, x, y, z).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  return T;
}

Eigen::Isometry3d to_eigen(const KDL::Frame& F) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = F.M(r, c);
    T.translation()(r) = F.p(r);
  }
  return T;
}

class UrdfKdl : public ::testing::Test {
 protected:
  void SetUp() override {
    std::ifstream in(kUrdf);
    if (!in) GTEST_SKIP() << "shared data not found: " << kUrdf;
    std::stringstream ss;
    ss << in.rdbuf();
    model_ = urdf::parseURDF(add_limit_attributes(ss.str()));
    ASSERT_TRUE(model_) << "urdfdom failed to parse " << kUrdf;
    ASSERT_TRUE(kdl_parser::treeFromUrdfModel(*model_, tree_));
  }

  // T_world_link with every movable joint at its lower limit (q = lower, i.e. s = 0): the URDF
  // origins composed from the root (for the joints on the chain, q = 0 at lower = 0 here).
  Eigen::Isometry3d world_of_link(const std::string& link) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    urdf::LinkConstSharedPtr l = model_->getLink(link);
    while (l && l->parent_joint) {
      T = to_eigen(l->parent_joint->parent_to_joint_origin_transform) * T;
      l = model_->getLink(l->parent_joint->parent_link_name);
    }
    return T;
  }

  // The world-frame gmap::Joint of a URDF joint: o = R_world_jointframe·axis, u = the joint
  // frame's origin, L = upper − lower.
  gmap::Jointd joint(const std::string& name) const {
    urdf::JointConstSharedPtr uj = model_->getJoint(name);
    const Eigen::Isometry3d T_world_joint =
        world_of_link(uj->parent_link_name) * to_eigen(uj->parent_to_joint_origin_transform);
    gmap::Jointd j;
    j.type =
        uj->type == urdf::Joint::PRISMATIC ? gmap::JointType::prismatic : gmap::JointType::revolute;
    j.axis = T_world_joint.linear() * Eigen::Vector3d(uj->axis.x, uj->axis.y, uj->axis.z);
    j.origin = T_world_joint.translation();
    j.range = uj->limits->upper - uj->limits->lower;
    j.state = 0;
    j.validate("UrdfKdl");
    return j;
  }

  // KDL forward kinematics of `link` with joint `name` at q and every other joint at 0.
  Eigen::Isometry3d kdl_fk(const std::string& link, const std::string& name, double q) const {
    KDL::JntArray qs(tree_.getNrOfJoints());
    for (const auto& [seg_name, el] : tree_.getSegments())
      if (GetTreeElementSegment(el).getJoint().getName() == name) qs(GetTreeElementQNr(el)) = q;
    KDL::TreeFkSolverPos_recursive fk(tree_);
    KDL::Frame F;
    EXPECT_GE(fk.JntToCart(qs, F, link), 0);
    return to_eigen(F);
  }

  void compare(const std::string& name, const std::string& child, gmap::JointType type) {
    const gmap::Jointd j = joint(name);
    ASSERT_EQ(j.type, type);
    const double lower = model_->getJoint(name)->limits->lower;
    // The chain from the root to this link has no other moving joint, so the composed URDF
    // pose at q = lower must already agree with KDL.
    EXPECT_LE(
        (world_of_link(child).matrix() - kdl_fk(child, name, lower).matrix()).cwiseAbs().maxCoeff(),
        1e3 * gmap::tol<double>::eps());
    for (const auto& [s0, s1] : {std::pair{0.0, 1.0}, {0.0, 0.6}, {0.25, 0.75}, {0.9, 0.1}}) {
      const Eigen::Isometry3d T0 = kdl_fk(child, name, lower + s0 * j.range);
      const Eigen::Isometry3d T1 = kdl_fk(child, name, lower + s1 * j.range);
      const Eigen::Isometry3d T1_gmap = j.motion(s0, s1) * T0;
      EXPECT_LE((T1_gmap.matrix() - T1.matrix()).cwiseAbs().maxCoeff(),
                1e3 * gmap::tol<double>::eps())
          << name << " s0 = " << s0 << " s1 = " << s1;
      // The motion must not be trivial for the comparison to mean anything.
      EXPECT_GT((T1.matrix() - T0.matrix()).cwiseAbs().maxCoeff(), 1e-3);
    }
  }

  urdf::ModelInterfaceSharedPtr model_;
  KDL::Tree tree_;
};

TEST_F(UrdfKdl, RevoluteDoorMatchesKdl) { compare("joint_0", "link_0", gmap::JointType::revolute); }

TEST_F(UrdfKdl, PrismaticDrawerMatchesKdl) {
  compare("joint_1", "link_1", gmap::JointType::prismatic);
}

TEST(UrdfKdlHelpers, AddsMissingLimitAttributesOnly) {
  const std::string out = add_limit_attributes(
      "<limit lower=\"0\" upper=\"1\"/><limit effort=\"3\" velocity=\"2\" lower=\"0\"/>");
  EXPECT_EQ(out,
            "<limit effort=\"1\" velocity=\"1\" lower=\"0\" upper=\"1\"/>"
            "<limit effort=\"3\" velocity=\"2\" lower=\"0\"/>");
}

}  // namespace
