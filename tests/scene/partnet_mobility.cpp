#include "gmap/scene/partnet_mobility.hpp"

#include "gmap/scene.hpp"  // the umbrella compiles on its own

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "error_check.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"

#if defined(GMAP_TEST_HAS_URDFDOM)
#include <urdf_parser/urdf_parser.h>
#endif

namespace fs = std::filesystem;
using gmap::scene::ArticulationType;

static const std::string kRoot = GMAP_SOURCE_DIR "/../shared/data/partnet_mobility";

// The table of ../shared/data/partnet_mobility/SOURCES.md: id, category, URDF joints.
struct Expected {
  const char* id;
  const char* category;
  int revolute, prismatic, continuous, fixed;
};
static const Expected kObjects[] = {
    {"40147", "StorageFurniture", 1, 1, 0, 1},
    {"7128", "Microwave", 1, 0, 0, 5},
    {"7236", "Microwave", 1, 0, 0, 1},
    {"7179", "Oven", 1, 0, 0, 5},
    {"7138", "Oven", 1, 0, 0, 1},
    {"11178", "Refrigerator", 1, 0, 0, 2},
    {"12085", "Dishwasher", 0, 1, 0, 1},
    {"11700", "Dishwasher", 1, 0, 0, 1},
    {"101613", "Safe", 1, 0, 0, 2},
    {"8877", "Door", 1, 0, 0, 1},
    {"22301", "Table", 0, 1, 0, 3},
    {"20279", "Table", 0, 1, 0, 1},
};

static bool have_data() { return fs::exists(kRoot + "/40147/mobility.urdf"); }

// semantics.txt: blank lines are skipped; a line with fewer than 3 fields is refused with the
// source, its line number and the line (no shared data needed).
TEST(PartNetMobility, SemanticsLineWithFewerThanThreeFieldsIsRefused) {
  using gmap::scene::parse_partnet_semantics;
  const auto ok = parse_partnet_semantics("link_0 hinge door\n\n  \nlink_1 slider drawer\n", "s");
  ASSERT_EQ(ok.size(), 2u);
  EXPECT_EQ(ok[1].label, "drawer");
  for (const auto& [text, what] :
       {std::pair<std::string, std::string>{"link_0 hinge door\n\nlink_1 slider\n",
                                            "x/semantics.txt:3: expected \"<link> <motion> "
                                            "<label>\", got \"link_1 slider\""},
        {"link_0\n", "x/semantics.txt:1: expected \"<link> <motion> <label>\", got \"link_0\""}}) {
    SCOPED_TRACE(text);
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { parse_partnet_semantics(text, "x/semantics.txt"); }, "scene::load_partnet_mobility",
        what);
  }
}

TEST(PartNetMobility, EveryObjectLoadsWithItsJointsAndLabels) {
  if (!have_data()) GTEST_SKIP() << "shared data not present: " << kRoot;
  for (const auto& e : kObjects) {
    SCOPED_TRACE(e.id);
    const auto o = gmap::scene::load_partnet_mobility<double>(kRoot + "/" + e.id);
    EXPECT_EQ(o.name, e.id);
    EXPECT_EQ(o.category, e.category);
    EXPECT_NO_THROW(gmap::scene::validate(o));
    int count[4] = {0, 0, 0, 0};
    for (const auto& J : o.joints) ++count[static_cast<int>(J.type)];
    EXPECT_EQ(count[static_cast<int>(ArticulationType::revolute)], e.revolute);
    EXPECT_EQ(count[static_cast<int>(ArticulationType::prismatic)], e.prismatic);
    EXPECT_EQ(count[static_cast<int>(ArticulationType::continuous)], e.continuous);
    EXPECT_EQ(count[static_cast<int>(ArticulationType::fixed)], e.fixed);
    EXPECT_EQ(o.links[0].name, "base");
    EXPECT_EQ(o.links[0].semantic, "base");
    // semantics.txt read plainly: every listed link of the URDF carries its label.
    std::ifstream sem(kRoot + "/" + e.id + "/semantics.txt");
    std::string link, motion, label;
    int listed = 0;
    while (sem >> link >> motion >> label) {
      const int l = o.link_index(link);
      if (l < 0) continue;  // 8877's link_2 is not in the URDF
      EXPECT_EQ(o.links[l].semantic, label) << link;
      ++listed;
    }
    EXPECT_GT(listed, 0);
    // Every movable part has geometry and a non-empty range.
    for (const auto& J : o.joints)
      if (gmap::scene::is_movable(J.type)) {
        EXPECT_FALSE(o.links[J.child].meshes.empty()) << J.name;
        EXPECT_GT(gmap::scene::joint_range(J), 0.0) << J.name;
      }
  }
}

TEST(PartNetMobility, QuirksFromSources) {
  if (!have_data()) GTEST_SKIP() << "shared data not present: " << kRoot;
  using namespace gmap::scene;
  {  // 8877: revolute range [-1.5708, -0.0] is closed at the upper end, opening is -axis.
    const auto o = load_partnet_mobility<double>(kRoot + "/8877");
    const auto& J = o.joints[o.joint_index("joint_1")];
    EXPECT_EQ(J.lower, -1.5707963267948966);
    EXPECT_EQ(J.upper, 0.0);
    EXPECT_EQ(closed_position(J), 0.0);
    EXPECT_EQ(opening_sign(J), -1.0);
    EXPECT_EQ(normalized_state(J, -1.5707963267948966), 1.0);
  }
  {  // 12085: prismatic [-0.576, 0.136] straddles zero; axis 0 0 0.9999999999999999 normalized.
    const auto o = load_partnet_mobility<double>(kRoot + "/12085");
    const auto& J = o.joints[o.joint_index("joint_1")];
    EXPECT_EQ(J.type, ArticulationType::prismatic);
    EXPECT_NEAR(J.axis.norm(), 1.0, 4e-16);
    EXPECT_EQ(J.lower, -0.5760000000000001);
    EXPECT_EQ(J.upper, 0.1359999999999999);
    EXPECT_EQ(closed_position(J), 0.1359999999999999);  // the limit nearest 0
    EXPECT_EQ(opening_sign(J), -1.0);                   // opens towards -0.576
    EXPECT_NEAR(normalized_state(J, 0.0), 0.136 / 0.712, 1e-15);
  }
  {  // 7236: the tilted hinge axis is kept.
    const auto o = load_partnet_mobility<double>(kRoot + "/7236");
    const auto& J = o.joints[o.joint_index("joint_0")];
    const Eigen::Vector3d file(-6.936425785312677e-05, -0.9999999975942997, 0);
    EXPECT_LT((J.axis - file.normalized()).norm(), 1e-15);
  }
  {  // 3763 is refused with the file, the joint and the attribute.
    try {
      load_partnet_mobility<double>(kRoot + "/3763");
      ADD_FAILURE() << "3763 loaded";
    } catch (const gmap::runtime_error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("3763/mobility.urdf"), std::string::npos) << m;
      EXPECT_NE(m.find("joint 'joint_2'"), std::string::npos) << m;
      EXPECT_NE(m.find("attribute 'upper'"), std::string::npos) << m;
      EXPECT_NE(m.find("-z0.008000000000000007"), std::string::npos) << m;
    }
  }
}

TEST(PartNetMobility, BatchContinuesPastBadObjects) {
  if (!have_data()) GTEST_SKIP() << "shared data not present: " << kRoot;
  const fs::path tmp = fs::temp_directory_path() / "gmap_test_pm_batch_empty";
  fs::create_directories(tmp);
  std::vector<std::string> folders;
  folders.push_back(kRoot + "/3763");  // first: a bad object must not stop the batch
  for (const auto& e : kObjects) folders.push_back(kRoot + "/" + e.id);
  folders.push_back(kRoot + "/does_not_exist");
  folders.push_back(tmp.string());  // a folder without mobility.urdf
  const auto b = gmap::scene::load_partnet_mobility_batch<float>(folders);
  EXPECT_EQ(b.objects.size(), std::size(kObjects));
  EXPECT_EQ(b.loaded.size(), std::size(kObjects));
  ASSERT_EQ(b.refused.size(), 3u);
  EXPECT_NE(b.refused[0].find("joint 'joint_2'"), std::string::npos) << b.refused[0];
  EXPECT_NE(b.refused[1].find("not a folder"), std::string::npos) << b.refused[1];
  EXPECT_NE(b.refused[2].find("mobility.urdf: no such file"), std::string::npos) << b.refused[2];
  EXPECT_EQ(b.summary.rfind("loaded 12 of 15 PartNet-Mobility objects; refused 3: 3763, "
                            "does_not_exist, ",
                            0),
            0u)
      << b.summary;
  for (std::size_t i = 0; i < b.objects.size(); ++i) EXPECT_EQ(b.objects[i].name, kObjects[i].id);
  fs::remove_all(tmp);
  const auto none = gmap::scene::load_partnet_mobility_batch<float>({});
  EXPECT_EQ(none.summary, "loaded 0 of 0 PartNet-Mobility objects; refused 0");
}

// Moving each movable joint moves its part's vertices exactly as the GMAP ground truth says.
TEST(PartNetMobility, GroundTruthMotionMatchesForwardKinematics) {
  if (!have_data()) GTEST_SKIP() << "shared data not present: " << kRoot;
  using namespace gmap::scene;
  Eigen::Isometry3d T_cam = Eigen::Isometry3d::Identity();
  T_cam.linear() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  T_cam.translation() << 0.2, -0.1, 2.5;
  for (const auto& e : kObjects) {
    SCOPED_TRACE(e.id);
    const auto o = load_partnet_mobility<double>(kRoot + "/" + e.id);
    Eigen::VectorXd s1 = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(o.joints.size()), 0.3);
    const Eigen::VectorXd q1 = joint_positions_from_states(o, s1);
    const auto T1 = forward_kinematics(o, q1);
    std::vector<JointGroundTruth<double>> gt;
    joint_ground_truth(o, q1, T_cam, gt);
    ASSERT_EQ(gt.size(), o.num_movable_joints());
    for (const auto& g : gt) {
      Eigen::VectorXd q2 = q1;
      q2(g.joint) = joint_position_from_state(o.joints[g.joint], 0.9);
      const auto T2 = forward_kinematics(o, q2);
      const Eigen::Isometry3d M = g.params.motion(g.params.state, 0.9);
      const auto& mesh = o.links[g.link].meshes.front();
      for (int v = 0; v < mesh.V.rows(); v += std::max<int>(1, int(mesh.V.rows() / 20))) {
        const Eigen::Vector3d p = mesh.V.row(v).transpose();
        EXPECT_LT((M * (T_cam * (T1[g.link] * p)) - T_cam * (T2[g.link] * p)).norm(), 1e-12);
      }
    }
  }
}

#if defined(GMAP_TEST_HAS_URDFDOM)
// urdfdom insists on <limit effort velocity>, which PartNet-Mobility omits: add them for it.
static urdf::ModelInterfaceSharedPtr parse_with_urdfdom(const std::string& path) {
  std::string text = gmap::scene::read_text_file(path);
  std::string out;
  for (std::size_t i = 0;;) {
    const std::size_t at = text.find("<limit", i);
    if (at == std::string::npos) {
      out += text.substr(i);
      break;
    }
    const std::size_t end = text.find('>', at);
    std::string tag = text.substr(at, end - at);
    if (tag.find("effort") == std::string::npos) tag.insert(6, " effort=\"1\" velocity=\"1\"");
    out += text.substr(i, at - i) + tag;
    i = end;
  }
  return urdf::parseURDF(out);
}

// Independent oracle: urdfdom parses the same URDF; link poses are composed by hand with Eigen
// (origin quaternion · rotation about / translation along the axis) and compared with
// forward_kinematics at random joint states; visual meshes are compared with the OBJ file's
// vertices placed by urdfdom's visual origin.
TEST(PartNetMobility, ForwardKinematicsMatchesUrdfdom) {
  if (!have_data()) GTEST_SKIP() << "shared data not present: " << kRoot;
  using namespace gmap::scene;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  EXPECT_FALSE(parse_with_urdfdom(kRoot + "/3763/mobility.urdf"));  // urdfdom refuses it too
  for (const auto& e : kObjects) {
    SCOPED_TRACE(e.id);
    const std::string path = kRoot + "/" + e.id + "/mobility.urdf";
    const auto model = parse_with_urdfdom(path);
    ASSERT_TRUE(model);
    const auto o = load_partnet_mobility<double>(kRoot + "/" + e.id);
    ASSERT_EQ(model->links_.size(), o.links.size());
    ASSERT_EQ(model->joints_.size(), o.joints.size());
    auto iso = [](const urdf::Pose& p) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                       .normalized()
                       .toRotationMatrix();
      T.translation() << p.position.x, p.position.y, p.position.z;
      return T;
    };
    for (int trial = 0; trial < 5; ++trial) {
      Eigen::VectorXd q(static_cast<Eigen::Index>(o.joints.size()));
      std::map<std::string, double> q_by_name;
      for (std::size_t j = 0; j < o.joints.size(); ++j) {
        const auto uj = model->getJoint(o.joints[j].name);
        ASSERT_TRUE(uj);
        double v = 0;
        if (uj->type == urdf::Joint::REVOLUTE || uj->type == urdf::Joint::PRISMATIC)
          v = uj->limits->lower + U(rng) * (uj->limits->upper - uj->limits->lower);
        q(static_cast<Eigen::Index>(j)) = v;
        q_by_name[o.joints[j].name] = v;
      }
      const auto T = forward_kinematics(o, q);
      // Compose root -> link by hand through urdfdom's tree.
      std::map<std::string, Eigen::Isometry3d> pose;
      std::vector<urdf::LinkConstSharedPtr> stack{model->getRoot()};
      pose[model->getRoot()->name] = Eigen::Isometry3d::Identity();
      while (!stack.empty()) {
        const auto link = stack.back();
        stack.pop_back();
        for (const auto& child : link->child_links) {
          const auto& uj = child->parent_joint;
          const Eigen::Vector3d axis(uj->axis.x, uj->axis.y, uj->axis.z);
          Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
          const double v = q_by_name[uj->name];
          if (uj->type == urdf::Joint::REVOLUTE || uj->type == urdf::Joint::CONTINUOUS)
            motion.linear() = Eigen::AngleAxisd(v, axis.normalized()).toRotationMatrix();
          if (uj->type == urdf::Joint::PRISMATIC) motion.translation() = v * axis.normalized();
          pose[child->name] = pose[link->name] * iso(uj->parent_to_joint_origin_transform) * motion;
          stack.push_back(child);
        }
      }
      for (std::size_t l = 0; l < o.links.size(); ++l)
        EXPECT_LT((T[l].matrix() - pose.at(o.links[l].name).matrix()).cwiseAbs().maxCoeff(), 1e-12)
            << o.links[l].name;
    }
    // Visual meshes: V_link = T_visual · V_file, with V_file from the OBJ and T_visual from
    // urdfdom.
    for (const auto& [name, ul] : model->links_) {
      const auto& link = o.links[o.link_index(name)];
      ASSERT_EQ(link.meshes.size(), ul->visual_array.size()) << name;
      for (std::size_t k = 0; k < ul->visual_array.size(); ++k) {
        const auto mesh = std::dynamic_pointer_cast<urdf::Mesh>(ul->visual_array[k]->geometry);
        ASSERT_TRUE(mesh);
        const std::string file = kRoot + "/" + e.id + "/" + mesh->filename;
        const auto ref = read_obj_minimal<double>(read_text_file(file), file);
        const Eigen::Isometry3d Tv = iso(ul->visual_array[k]->origin);
        ASSERT_EQ(link.meshes[k].V.rows(), ref.V.rows());
        ASSERT_EQ(link.meshes[k].F, ref.F);
        double worst = 0;
        for (int v = 0; v < ref.V.rows(); ++v)
          worst = std::max(worst, (link.meshes[k].V.row(v).transpose() -
                                   Tv * Eigen::Vector3d(ref.V.row(v).transpose()))
                                      .norm());
        // load_obj may parse in float (tinyobjloader): coordinates of order 1.
        EXPECT_LT(worst, 4 * double(gmap::tol<float>::eps())) << file;
      }
    }
  }
}
#endif
