#include "gmap/scene/urdf_loader.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <type_traits>
#include <vector>

#include "error_check.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "scene/object_fixtures.hpp"

template <class T>
class UrdfLoaderTest : public ::testing::Test {};
using Scalars = ::testing::Types<float, double>;
TYPED_TEST_SUITE(UrdfLoaderTest, Scalars);

template class gmap::scene::UrdfModel<float>;
template class gmap::scene::UrdfModel<double>;

template <class F>
std::string runtime_error_of(F&& f) {
  try {
    f();
  } catch (const gmap::runtime_error& e) {
    return e.what();
  }
  return "";
}

// PartNet-Mobility quirks in one file: joints listed before their links, a helper link without
// geometry, a continuous joint, <limit> without effort/velocity, "-0.0", repeated visual names,
// relative and package:// mesh paths, an unnormalized axis, comments and entities.
static const char* kQuirky = R"(<?xml version="1.0" ?>
<!-- a comment -->
<robot name="quirky &amp; co">
  <joint name="joint_0" type="revolute">
    <origin rpy="0.1 -0.2 0.3" xyz="0.5 -0.25 1.0"/>
    <axis xyz="0 0 2"/>
    <child link="door"/>
    <parent link="body"/>
    <limit lower="-0.0" upper="1.5707963267948966"/>
  </joint>
  <link name="door">
    <visual name="panel"><origin xyz="0.1 0 0"/><geometry><mesh filename="textured_objs/a.obj"/></geometry></visual>
    <visual name="panel"><geometry><mesh filename="package://pkg/textured_objs/b.obj" scale="2 2 2"/></geometry></visual>
    <collision><geometry><mesh filename="ignored.obj"/></geometry></collision>
  </link>
  <link name="base"/>
  <link name="body">
    <visual><origin rpy="0 0 1.5707963267948966"/><geometry><box size="1 2 3"/></geometry></visual>
  </link>
  <joint name="joint_1" type="fixed">
    <axis xyz="0 0 0"/>
    <limit lower="zz" upper="??"/>
    <child link="body"/>
    <parent link="base"/>
  </joint>
  <link name="lid_helper"/>
  <link name="lid"><visual><geometry><cylinder radius="0.1" length="0.2"/></geometry></visual></link>
  <joint name="joint_2" type="prismatic">
    <origin xyz="0 0 +0.5"/>
    <axis xyz="0 1 0"/>
    <child link="lid_helper"/><parent link="body"/>
    <limit lower="-0.1" upper="0.2" effort="1" velocity="2"/>
  </joint>
  <joint name="joint_3" type="continuous">
    <origin xyz="0 0.1 0"/>
    <axis xyz="0 1 0"/>
    <child link="lid"/><parent link="lid_helper"/>
  </joint>
</robot>)";

TYPED_TEST(UrdfLoaderTest, ParsesPartNetMobilityQuirks) {
  using S = TypeParam;
  using namespace gmap::scene;
  const std::string path = "/data/obj/mobility.urdf";
  const UrdfModel<S> m = parse_urdf<S>(kQuirky, path);
  const auto& o = m.object;
  EXPECT_EQ(o.name, "quirky & co");
  ASSERT_EQ(o.links.size(), 5u);
  ASSERT_EQ(o.joints.size(), 4u);
  EXPECT_EQ(o.links[0].name, "base");  // the root comes first whatever the document order
  EXPECT_NO_THROW(validate(o));
  // Parent-first order: every joint's parent precedes its child.
  for (const auto& J : o.joints) EXPECT_LT(J.parent, J.child);
  const auto& door = o.joints[o.joint_index("joint_0")];
  EXPECT_EQ(door.type, ArticulationType::revolute);
  EXPECT_EQ(door.lower, S(0));
  EXPECT_FALSE(std::signbit(door.lower));
  EXPECT_EQ(door.upper, S(1.5707963267948966));
  EXPECT_EQ(door.axis, (Eigen::Matrix<S, 3, 1>(0, 0, 1)));
  EXPECT_EQ(o.links[door.parent].name, "body");
  EXPECT_EQ(o.links[door.child].name, "door");
  const auto& fixed = o.joints[o.joint_index("joint_1")];
  EXPECT_EQ(fixed.type, ArticulationType::fixed);  // its bad <limit> and zero axis are ignored
  const auto& slide = o.joints[o.joint_index("joint_2")];
  EXPECT_EQ(slide.type, ArticulationType::prismatic);
  EXPECT_EQ(slide.lower, S(-0.1));
  EXPECT_EQ(slide.upper, S(0.2));
  EXPECT_EQ(slide.T_parent_joint.translation().z(), S(0.5));
  const auto& spin = o.joints[o.joint_index("joint_3")];
  EXPECT_EQ(spin.type, ArticulationType::continuous);
  EXPECT_EQ(spin.lower, -gmap::constants<S>::pi());
  EXPECT_EQ(spin.upper, gmap::constants<S>::pi());
  EXPECT_EQ(o.links[spin.parent].name, "lid_helper");
  // Origin: xyz and URDF rpy (Rz·Ry·Rx), against plain trigonometry.
  const Eigen::Matrix<S, 3, 3> R = gmap_test::rpy_matrix<S>(S(0.1), S(-0.2), S(0.3));
  EXPECT_LT((door.T_parent_joint.linear() - R).cwiseAbs().maxCoeff(), 8 * gmap::tol<S>::eps());
  EXPECT_EQ(door.T_parent_joint.translation(), (Eigen::Matrix<S, 3, 1>(0.5, -0.25, 1.0)));
  // Visuals: repeated names kept, paths resolved against the URDF folder, collisions ignored.
  ASSERT_EQ(m.visuals.size(), 4u);
  const int door_link = o.link_index("door");
  std::vector<std::string> files;
  for (const auto& v : m.visuals)
    if (v.link == door_link) files.push_back(v.filename);
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0], "/data/obj/textured_objs/a.obj");
  EXPECT_EQ(files[1], "/data/obj/textured_objs/b.obj");
  EXPECT_EQ(m.visuals[0].name, "panel");
  EXPECT_EQ(m.visuals[1].name, "panel");
  EXPECT_EQ(m.visuals[1].scale, (Eigen::Matrix<S, 3, 1>(2, 2, 2)));
  EXPECT_EQ(m.visuals[0].T_link_visual.translation().x(), S(0.1));
}

// Mesh placement and FK composed by hand: a visual at T_link_visual with scale, loaded through
// a stub loader (one triangle), posed by forward_kinematics.
TYPED_TEST(UrdfLoaderTest, LoadUrdfPlacesMeshesAndComposesOrigins) {
  using S = TypeParam;
  using namespace gmap::scene;
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "gmap_test_urdf_loader";
  fs::create_directories(dir);
  const fs::path urdf = dir / "quirky.urdf";
  { std::ofstream(urdf) << kQuirky; }
  std::vector<std::string> requested;
  auto stub = [&](const std::string& p) {
    requested.push_back(p);
    TriangleMesh<S> t;
    t.V.resize(3, 3);
    t.V << 1, 0, 0, 0, 1, 0, 0, 0, 1;
    t.F.resize(1, 3);
    t.F << 0, 1, 2;
    return t;
  };
  const ArticulatedObject<S> o = load_urdf<S>(urdf.string(), stub);
  ASSERT_EQ(requested.size(), 2u);
  EXPECT_EQ(requested[0], (dir / "textured_objs/a.obj").string());
  const auto& door = o.links[o.link_index("door")];
  ASSERT_EQ(door.meshes.size(), 2u);
  EXPECT_EQ(door.meshes[0].V.row(0), (Eigen::Matrix<S, 1, 3>(1.1, 0, 0)));  // xyz 0.1 0 0
  EXPECT_EQ(door.meshes[1].V.row(1), (Eigen::Matrix<S, 1, 3>(0, 2, 0)));    // scale 2
  EXPECT_TRUE(o.links[o.link_index("base")].meshes.empty());
  EXPECT_TRUE(o.links[o.link_index("lid_helper")].meshes.empty());
  const auto& body = o.links[o.link_index("body")];
  ASSERT_EQ(body.meshes.size(), 1u);
  EXPECT_EQ(body.meshes[0].F.rows(), 12);
  // The box 1×2×3 turned by 90° about z spans 2 in x and 1 in y.
  const Eigen::Matrix<S, 1, 3> ext =
      body.meshes[0].V.colwise().maxCoeff() - body.meshes[0].V.colwise().minCoeff();
  EXPECT_NEAR(ext(0), S(2), 8 * gmap::tol<S>::eps());
  EXPECT_NEAR(ext(1), S(1), 8 * gmap::tol<S>::eps());
  EXPECT_NEAR(ext(2), S(3), 8 * gmap::tol<S>::eps());

  // FK of the lid (chain body -> lid_helper (prismatic) -> lid (continuous)) by hand.
  Eigen::Matrix<S, Eigen::Dynamic, 1> q = rest_state(o);
  const S d = S(0.15), a = S(2.0), th = S(0.7);
  q(o.joint_index("joint_2")) = d;
  q(o.joint_index("joint_3")) = a;
  q(o.joint_index("joint_0")) = th;
  const auto T = forward_kinematics(o, q);
  using M4 = Eigen::Matrix<double, 4, 4>;
  auto H = [](const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    M4 h = M4::Identity();
    h.topLeftCorner<3, 3>() = R;
    h.topRightCorner<3, 1>() = t;
    return h;
  };
  auto Ry = [](double x) {
    Eigen::Matrix3d r;
    r << std::cos(x), 0, std::sin(x), 0, 1, 0, -std::sin(x), 0, std::cos(x);
    return r;
  };
  auto Rz = [](double x) {
    Eigen::Matrix3d r;
    r << std::cos(x), -std::sin(x), 0, std::sin(x), std::cos(x), 0, 0, 0, 1;
    return r;
  };
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const M4 lid = H(I, Eigen::Vector3d(0, 0, 0.5)) * H(I, Eigen::Vector3d(0, double(d), 0)) *
                 H(I, Eigen::Vector3d(0, 0.1, 0)) * H(Ry(double(a)), Eigen::Vector3d::Zero());
  const M4 door_T =
      H(gmap_test::rpy_matrix<double>(0.1, -0.2, 0.3), Eigen::Vector3d(0.5, -0.25, 1)) *
      H(Rz(double(th)), Eigen::Vector3d::Zero());
  const double tol = 64 * double(gmap::tol<S>::eps());
  EXPECT_LT((T[o.link_index("lid")].matrix().template cast<double>() - lid).cwiseAbs().maxCoeff(),
            tol);
  EXPECT_LT(
      (T[o.link_index("door")].matrix().template cast<double>() - door_T).cwiseAbs().maxCoeff(),
      tol);

  // A failing mesh loader is reported with the URDF, the link and the mesh.
  auto failing = [](const std::string& p) -> TriangleMesh<S> {
    gmap::detail::raise<gmap::runtime_error>("stub", p, ": broken");
  };
  const std::string e = runtime_error_of([&] { load_urdf<S>(urdf.string(), failing); });
  EXPECT_NE(e.find(urdf.string()), std::string::npos) << e;
  EXPECT_NE(e.find("link 'door'"), std::string::npos) << e;
  EXPECT_NE(e.find("a.obj"), std::string::npos) << e;
  EXPECT_NE(runtime_error_of([&] {
              load_urdf<S>((dir / "missing.urdf").string(), stub);
            }).find("cannot open"),
            std::string::npos);
  fs::remove_all(dir);
}

TYPED_TEST(UrdfLoaderTest, PrimitivesHaveTheRightSize) {
  using S = TypeParam;
  using namespace gmap::scene;
  UrdfVisual<S> v;
  v.geometry = UrdfGeometry::cylinder;
  v.radius = S(0.5);
  v.length = S(2);
  auto c = primitive_mesh(v, 16);
  EXPECT_EQ(c.F.rows(), 64);
  for (int i = 0; i < c.V.rows(); ++i) {
    const S r = std::hypot(c.V(i, 0), c.V(i, 1));
    EXPECT_TRUE(std::abs(r - S(0.5)) < 8 * gmap::tol<S>::eps() || r == S(0));
    EXPECT_NEAR(std::abs(c.V(i, 2)), S(1), 8 * gmap::tol<S>::eps());
  }
  v.geometry = UrdfGeometry::sphere;
  auto s = primitive_mesh(v, 12);
  EXPECT_NO_THROW(validate(ArticulatedObject<S>{"s", "", {Link<S>{"l", "", {s}}}, {}}));
  for (int i = 0; i < s.V.rows(); ++i)
    EXPECT_NEAR(s.V.row(i).norm(), S(0.5), 8 * gmap::tol<S>::eps());
  v.radius = S(0);
  EXPECT_THROW(primitive_mesh(v), gmap::invalid_argument);
  EXPECT_THROW(primitive_mesh(v, 2), gmap::invalid_argument);
  v.geometry = UrdfGeometry::mesh;
  EXPECT_THROW(primitive_mesh(v), gmap::invalid_argument);
}

// Sizes of a primitive built by hand (not read from a file) are argument errors.
TYPED_TEST(UrdfLoaderTest, PrimitiveMeshRefusesBadSizes) {
  using S = TypeParam;
  using namespace gmap::scene;
  using gmap::test::expect_error;
  const std::string fn = "scene::primitive_mesh";
  UrdfVisual<S> v;
  v.geometry = UrdfGeometry::box;
  v.size << S(1), S(2), S(3);
  EXPECT_NO_THROW(primitive_mesh(v));
  expect_error([&] { primitive_mesh(v, 2); }, fn, "segments = 2 < 3");
  for (int c = 0; c < 3; ++c)
    for (S bad : {S(0), S(-1), std::numeric_limits<S>::quiet_NaN()}) {
      UrdfVisual<S> b = v;
      b.size(c) = bad;
      expect_error([&] { primitive_mesh(b); }, fn, "box size must be positive");
    }
  v.geometry = UrdfGeometry::cylinder;
  v.radius = S(0.5);
  v.length = S(2);
  EXPECT_NO_THROW(primitive_mesh(v));
  for (S bad : {S(0), S(-1), std::numeric_limits<S>::quiet_NaN()}) {
    UrdfVisual<S> r = v, l = v;
    r.radius = bad;
    l.length = bad;
    expect_error([&] { primitive_mesh(r); }, fn, "cylinder radius and length must be positive");
    expect_error([&] { primitive_mesh(l); }, fn, "cylinder radius and length must be positive");
  }
  v.geometry = UrdfGeometry::sphere;
  v.radius = S(0);
  expect_error([&] { primitive_mesh(v); }, fn, "sphere radius must be positive");
  v.geometry = UrdfGeometry::mesh;
  expect_error([&] { primitive_mesh(v); }, fn, "a mesh visual is not a primitive; load its file");
}

// Each malformed input is refused with the file, the element and the attribute.
TYPED_TEST(UrdfLoaderTest, RefusesMalformedFiles) {
  using S = TypeParam;
  using gmap::scene::parse_urdf;
  const std::string f = "x/bad.urdf";
  auto urdf = [](const std::string& joint_body, const std::string& type = "prismatic") {
    return "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"" +
           type + "\"><parent link=\"a\"/><child link=\"b\"/>" + joint_body + "</joint></robot>";
  };
  auto replaced = [](std::string t, const std::string& from, const std::string& to) {
    return t.replace(t.find(from), from.size(), to);
  };
  auto nested = [](int n) {  // n unclosed elements, each inside the previous one
    std::string t;
    for (int k = 0; k < n; ++k) t += "<a>";
    return t;
  };
  struct Case {
    std::string text;
    std::vector<std::string> must_contain;
  };
  const std::vector<Case> cases = {
      {urdf("<limit lower=\"-0.108\" upper=\"-z0.008000000000000007\"/>"),
       {"x/bad.urdf", "joint 'j'", "attribute 'upper'", "<limit>", "-z0.008000000000000007",
        "not a finite number"}},
      {urdf("<limit lower=\"nan\" upper=\"1\"/>"), {"attribute 'lower'", "not a finite number"}},
      {urdf("<limit lower=\"0\" upper=\"1e999\"/>"), {"attribute 'upper'"}},
      // Finite as a double, not as a float: refused for float, accepted for double.
      {urdf(std::is_same_v<S, float> ? "<limit lower=\"0\" upper=\"1e300\"/>"
                                     : "<limit lower=\"0\" upper=\"1e999\"/>"),
       {"attribute 'upper'", "not a finite number"}},
      {urdf("<limit lower=\"0\" upper=\"1 2\"/>"), {"attribute 'upper'", "more than 1"}},
      {urdf("<origin xyz=\"1 2\"/><limit/>"), {"attribute 'xyz'", "2 numbers"}},
      {urdf("<origin rpy=\"0 0 0x1\"/><limit/>"), {"attribute 'rpy'", "0x1"}},
      {urdf("<axis xyz=\"0 0 0\"/><limit/>"), {"joint 'j'", "axis"}},
      {urdf(""), {"joint 'j'", "no <limit>"}},
      {urdf("<limit lower=\"1\" upper=\"0\"/>"), {"joint 'j'", "lower", "upper"}},
      {urdf("", "floating"), {"joint 'j'", "floating"}},
      {"<robot><link name=\"a\"/><joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child "
       "link=\"zz\"/></joint></robot>",
       {"joint 'j'", "zz"}},
      {"<robot><link name=\"a\"/><link name=\"a\"/></robot>", {"link 'a'", "twice"}},
      {"<robot><link name=\"a\"/><link name=\"b\"/></robot>", {"'a' and 'b'", "no parent joint"}},
      {"<robot><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>"
       "<joint name=\"j1\" type=\"fixed\"><parent link=\"b\"/><child link=\"c\"/></joint>"
       "<joint name=\"j2\" type=\"fixed\"><parent link=\"c\"/><child link=\"b\"/></joint></robot>",
       {"not connected", "cycle"}},
      {"<robot><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>"
       "<joint name=\"j1\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>"
       "<joint name=\"j2\" type=\"fixed\"><parent link=\"c\"/><child link=\"b\"/></joint></robot>",
       {"joint 'j2'", "already the child"}},
      {"<robot><link name=\"a\"><visual><geometry><capsule/></geometry></visual></link></robot>",
       {"link 'a'", "capsule"}},
      {"<robot><link name=\"a\"><visual></visual></link></robot>", {"no <geometry>"}},
      // Primitive sizes are file content: refused as runtime_error, with the line.
      {"<robot><link name=\"a\"><visual><geometry><box size=\"0 1 1\"/></geometry></visual>"
       "</link></robot>",
       {"link 'a'", "<box> (line 1)", "not positive"}},
      {"<robot><link name=\"a\"><visual><geometry><cylinder radius=\"-1\" length=\"1\"/>"
       "</geometry></visual></link></robot>",
       {"<cylinder>", "not positive"}},
      {"<robot><link name=\"a\"><visual><geometry><cylinder radius=\"1\" length=\"0\"/>"
       "</geometry></visual></link></robot>",
       {"<cylinder>", "not positive"}},
      {"<robot><link name=\"a\"><visual><geometry><sphere radius=\"0\"/></geometry></visual>"
       "</link></robot>",
       {"<sphere>", "not positive"}},
      {"<robot><link name=\"a\"><visual><geometry><mesh/></geometry></visual></link></robot>",
       {"'filename'"}},
      {"<robot><link/></robot>", {"'name'"}},
      {"<robot></robot>", {"no <link>"}},
      {"<model/>", {"<model>", "not <robot>"}},
      {"<robot><link name=\"a\"></robot>", {"parse_xml", "x/bad.urdf:1", "</robot> closes <link>"}},
      {"<robot name=\"a\" name=\"b\"/>", {"repeated"}},
      {"<robot name=\"&bogus;\"/>", {"unknown entity"}},
      {"<robot name=\"a\"", {"unterminated"}},
      {"<robot/><robot/>", {"after the root"}},
      {"<!-- open", {"unterminated comment"}},
      // Tree structure.
      {"<robot><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>"
       "<joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>"
       "<joint name=\"j\" type=\"fixed\"><parent link=\"a\"/><child link=\"c\"/></joint></robot>",
       {"[gmap] scene::load_urdf: x/bad.urdf: joint 'j': the joint name is used twice; rename"}},
      {replaced(urdf("<limit/>"), "<parent link=\"a\"/>", ""),
       {"[gmap] scene::load_urdf: x/bad.urdf: joint 'j': no <parent>; add <parent link="}},
      {replaced(urdf("<limit/>"), "<child link=\"b\"/>", ""),
       {"[gmap] scene::load_urdf: x/bad.urdf: joint 'j': no <child>; add <child link="}},
      {replaced(urdf("<limit/>"), "<child link=\"b\"/>", "<child link=\"a\"/>"),
       {"[gmap] scene::load_urdf: x/bad.urdf: joint 'j': parent and child are the same link"}},
      {"<robot><link name=\"a\"/><link name=\"b\"/>"
       "<joint name=\"j1\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>"
       "<joint name=\"j2\" type=\"fixed\"><parent link=\"b\"/><child link=\"a\"/></joint></robot>",
       {"[gmap] scene::load_urdf: x/bad.urdf: every link has a parent joint (a cycle); remove"}},
      {"<robot><link name=\"a\"/><link name=\"b\"/>\n<joint name=\"j\"><parent link=\"a\"/>"
       "<child link=\"b\"/></joint></robot>",
       {"[gmap] scene::load_urdf: x/bad.urdf: joint 'j': <joint> (line 2) has no attribute "
        "'type'"}},
      // XML level: each reason of the reader, with the line it was found on.
      {"<?xml version=\"1.0\"\n<robot/>",
       {"[gmap] parse_xml: x/bad.urdf:1: unterminated processing instruction; the file is not "
        "well-formed XML"}},
      {"<!DOCTYPE robot [<!ELEMENT robot ANY>\n<robot/>",
       {"[gmap] parse_xml: x/bad.urdf:2: unterminated DOCTYPE"}},
      {"<robot>\n<![CDATA[text</robot>",
       {"[gmap] parse_xml: x/bad.urdf:2: unterminated CDATA section"}},
      {"<robot>< link name=\"a\"/></robot>", {"[gmap] parse_xml: x/bad.urdf:1: expected a name"}},
      {"<robot name=\"a &amp b\"/>",
       {"[gmap] parse_xml: x/bad.urdf:1: unterminated entity reference"}},
      {"<robot name=\"&#x;\"/>", {"[gmap] parse_xml: x/bad.urdf:1: empty character reference"}},
      {"<robot name=\"&#x110000;\"/>",
       {"[gmap] parse_xml: x/bad.urdf:1: bad character reference &#x110000;"}},
      {"<robot name=\"&#1114112;\"/>",
       {"[gmap] parse_xml: x/bad.urdf:1: bad character reference &#1114112;"}},
      {"<robot name=\"&#xZ1;\"/>",
       {"[gmap] parse_xml: x/bad.urdf:1: bad character reference &#xZ1;"}},
      {"<robot name=r/>", {"[gmap] parse_xml: x/bad.urdf:1: expected a quoted attribute value"}},
      {"<robot name=\"r/>\n", {"[gmap] parse_xml: x/bad.urdf:2: unterminated attribute value"}},
      {"<robot>" + nested(257),
       {"[gmap] parse_xml: x/bad.urdf:1: elements nested deeper than 256"}},
      {"<robot name \"r\"/>",
       {"[gmap] parse_xml: x/bad.urdf:1: expected '=' after attribute name"}},
      {"<robot>\n<link name=\"a\"/>\n",
       {"[gmap] parse_xml: x/bad.urdf:3: element <robot> is not closed"}},
      {"<robot><link name=\"a\"/>\n</robot",
       {"[gmap] parse_xml: x/bad.urdf:2: expected '>' after </robot"}},
      {"<robot><link name=\"a\"/></robot x>",
       {"[gmap] parse_xml: x/bad.urdf:1: expected '>' after </robot"}},
  };
  for (const auto& c : cases) {
    const std::string e = runtime_error_of([&] { parse_urdf<S>(c.text, f); });
    ASSERT_FALSE(e.empty()) << c.text;
    EXPECT_EQ(e.rfind("[gmap] ", 0), 0u) << e;
    EXPECT_NE(e.find(f), std::string::npos) << e;
    for (const auto& s : c.must_contain)
      EXPECT_NE(e.find(s), std::string::npos) << e << "\n  wants: " << s;
  }
}

TEST(Xml, EntitiesCdataAndText) {
  const auto root = gmap::detail::parse_xml(
      "<?xml version='1.0'?><!DOCTYPE r [<!ELEMENT r ANY>]><r a='&lt;&#65;&#x42;&quot;&apos;&gt;'>"
      "t1<![CDATA[<raw>]]><c/>t2<!-- x --></r>",
      "mem");
  EXPECT_EQ(root.name, "r");
  ASSERT_NE(root.attribute("a"), nullptr);
  EXPECT_EQ(*root.attribute("a"), "<AB\"'>");
  EXPECT_EQ(root.text, "t1<raw>t2");
  ASSERT_EQ(root.children.size(), 1u);
  EXPECT_EQ(root.child("c")->name, "c");
  EXPECT_EQ(root.child("d"), nullptr);
  EXPECT_THROW(gmap::detail::parse_xml("<r a='1'b='2'/>", "mem"), gmap::runtime_error);
  EXPECT_THROW(gmap::detail::parse_xml("<r a='<'/>", "mem"), gmap::runtime_error);
  EXPECT_THROW(gmap::detail::parse_xml("<r>&#0;</r>", "mem"), gmap::runtime_error);
  EXPECT_THROW(gmap::detail::parse_xml("", "mem"), gmap::runtime_error);
}

// The nesting limit is exactly 256 levels below the root: one more is refused.
TEST(Xml, NestingLimitIsExact) {
  std::string open, close;
  for (int k = 0; k < 256; ++k) {
    open += "<a>";
    close += "</a>";
  }
  EXPECT_NO_THROW(gmap::detail::parse_xml("<r>" + open + close + "</r>", "mem"));
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::detail::parse_xml("<r><a>" + open + close + "</a></r>", "mem"); }, "parse_xml",
      "mem:1: elements nested deeper than 256");
}

// The shared PartNet-Mobility object 3763 carries upper="-z0.008…": refused precisely.
TYPED_TEST(UrdfLoaderTest, Refuses3763) {
  using S = TypeParam;
  const std::string path = GMAP_SOURCE_DIR "/../shared/data/partnet_mobility/3763/mobility.urdf";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data not present: " << path;
  const std::string e = runtime_error_of(
      [&] { gmap::scene::parse_urdf<S>(gmap::scene::read_text_file(path), path); });
  EXPECT_NE(e.find(path), std::string::npos) << e;
  EXPECT_NE(e.find("joint 'joint_2'"), std::string::npos) << e;
  EXPECT_NE(e.find("attribute 'upper'"), std::string::npos) << e;
}

// Robustness: seeded truncations and byte mutations of a real URDF either parse or are refused
// with gmap::runtime_error (never another exception, never a crash).
TEST(UrdfLoaderRobustness, MutatedFilesParseOrThrowRuntimeError) {
  const std::string path = GMAP_SOURCE_DIR "/../shared/data/partnet_mobility/40147/mobility.urdf";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "shared data not present";
  const std::string text = gmap::scene::read_text_file(path);
  std::mt19937 rng(2024);
  const char alphabet[] = "<>/=\"' -.0123456789eEznab&;#!?[]\n";
  int parsed = 0, refused = 0;
  for (int trial = 0; trial < 400; ++trial) {
    std::string t = text;
    if (trial % 2 == 0) {
      t.resize(std::uniform_int_distribution<std::size_t>(0, t.size())(rng));
    } else {
      for (int k = 0; k < 3; ++k)
        t[std::uniform_int_distribution<std::size_t>(0, t.size() - 1)(rng)] =
            alphabet[std::uniform_int_distribution<std::size_t>(0, sizeof(alphabet) - 2)(rng)];
    }
    try {
      const auto m = gmap::scene::parse_urdf<double>(t, "mutated.urdf");
      gmap::scene::validate(m.object);  // anything that parses is a valid tree
      ++parsed;
    } catch (const gmap::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("mutated.urdf"), std::string::npos) << e.what();
      ++refused;
    }
  }
  EXPECT_GT(refused, 0);
  EXPECT_EQ(parsed + refused, 400);
}
