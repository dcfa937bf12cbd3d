// End-to-end test of `gmap plan` (apps/gmap): a plan from a depth image equals the plan from the
// same points as a cloud; a camera pose relates the two plans by exactly that pose; the picture
// shows the contact and the joint axis where the pinhole formula (computed here) puts them; a
// perception written by `gmap perceive` and read back gives the plan the network's gives; the
// user's labels become the parts; a region of interest keeps only its pixels; every bad input
// gets its message and writes nothing.
#include <gtest/gtest.h>
#include <stb_image.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/io/npy.hpp"
#include "png_writer.hpp"

#define GMAP_TOOL_TEST_ROOT "gmap_test_plan_"
#include "tool_fixture.hpp"

using namespace gmap::test::tool;

namespace {

const std::string kCommand = "\"open the microwave\"";

struct Waypoint {
  double t, state, gripper;
  std::string phase;
  Eigen::Vector3d p;
  Eigen::Quaterniond q;
};

struct PlanFile {
  std::string frame, action;
  Part part;
  Eigen::Vector3d contact;
  Eigen::Quaterniond contact_q;
  std::vector<Waypoint> waypoints;
};

Eigen::Quaterniond quat_of(const json::Value& a) {  // [x, y, z, w]
  double v[4];
  for (int k = 0; k < 4; ++k) a.array.at(std::size_t(k)).as_double(v[k]);
  return Eigen::Quaterniond(v[3], v[0], v[1], v[2]);
}

PlanFile plan_of(const fs::path& out) {
  const json::Value root = json::parse(slurp(out / "plan.json"));
  PlanFile f;
  f.frame = root.find("frame")->text;
  f.action = root.find("action")->text;
  f.part = part_of(*root.find("part"));
  f.contact = vec3_of(*root.find("contact")->find("position"));
  f.contact_q = quat_of(*root.find("contact")->find("quaternion"));
  for (const json::Value& w : root.find("waypoints")->array) {
    Waypoint x;
    w.find("t")->as_double(x.t);
    w.find("state")->as_double(x.state);
    w.find("gripper")->as_double(x.gripper);
    x.phase = w.find("phase")->text;
    x.p = vec3_of(*w.find("position"));
    x.q = quat_of(*w.find("quaternion"));
    f.waypoints.push_back(x);
  }
  return f;
}

int plan(const std::string& args, const fs::path& out) {
  return run(GMAP_TOOL_EXE, "plan " + args + " --out \"" + out.string() + "\"", kRoot / "log.txt");
}

/// The sample's points as a depth image of its camera (each point at its pixel, millimetres) and
/// that image's back-projection by the pinhole formula, in the tool's rounding order.
struct DepthScene {
  std::string png, intrinsics;
  gmap::RowMatrix<double> cloud;
};

const DepthScene& depth_scene() {
  static const DepthScene d = [] {
    const auto& r = sample();
    const auto& k = r.camera;
    std::vector<std::uint16_t> units(std::size_t(k.width * k.height), 0);
    for (Eigen::Index i = 0; i < r.points.rows(); ++i) {
      const double x = r.points(i, 0), y = r.points(i, 1), z = r.points(i, 2);
      const long u = std::lround(k.fx * x / z + k.cx), v = std::lround(k.fy * y / z + k.cy);
      if (u < 0 || v < 0 || u >= k.width || v >= k.height) continue;
      auto& d = units[std::size_t(v * k.width + u)];
      const auto mm = std::uint16_t(std::lround(z * 1000));
      if (d == 0 || mm < d) d = mm;
    }
    DepthScene s;
    s.png = (kRoot / "scene.png").string();
    s.intrinsics = (kRoot / "scene.json").string();
    std::ofstream(s.png, std::ios::binary) << gmap::test::depth_png(k.width, k.height, units);
    char js[256];
    std::snprintf(js, sizeof js,
                  R"({"width": %d, "height": %d, "fx": %.17g, "fy": %.17g, "ppx": %.17g, )"
                  R"("ppy": %.17g, "coeffs": [0, 0, 0, 0, 0], "depth_scale": 0.001})",
                  k.width, k.height, k.fx, k.fy, k.cx, k.cy);
    std::ofstream(s.intrinsics) << js;
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u)
        if (const auto du = units[std::size_t(v * k.width + u)]; du != 0) {
          const double z = double(float(du * 0.001));
          s.cloud.conservativeResize(s.cloud.rows() + 1, 3);
          s.cloud.row(s.cloud.rows() - 1) << z * ((u - k.cx) / k.fx), z * ((v - k.cy) / k.fy), z;
        }
    return s;
  }();
  return d;
}

std::string depth_args() {
  const auto& d = depth_scene();
  return "--depth \"" + d.png + "\" --intrinsics \"" + d.intrinsics + "\"";
}

std::string cloud_args() {
  static const std::string a = [] {
    gmap::io::write_npy_matrix(kRoot / "scene.npy", depth_scene().cloud);
    return "--cloud \"" + (kRoot / "scene.npy").string() + "\"";
  }();
  return a;
}

void expect_same_plan(const PlanFile& a, const PlanFile& b, const Eigen::Isometry3d& T,
                      double tol) {
  ASSERT_EQ(a.waypoints.size(), b.waypoints.size());
  EXPECT_EQ(a.action, b.action);
  EXPECT_LT((b.contact - T * a.contact).norm(), tol);
  EXPECT_LT(b.contact_q.angularDistance(Eigen::Quaterniond(T.linear()) * a.contact_q), tol);
  for (std::size_t k = 0; k < a.waypoints.size(); ++k) {
    SCOPED_TRACE(k);
    const auto &x = a.waypoints[k], &y = b.waypoints[k];
    EXPECT_EQ(x.phase, y.phase);
    EXPECT_NEAR(x.t, y.t, tol);
    EXPECT_NEAR(x.state, y.state, tol);
    EXPECT_EQ(x.gripper, y.gripper);
    EXPECT_LT((y.p - T * x.p).norm(), tol);
    EXPECT_LT(y.q.angularDistance(Eigen::Quaterniond(T.linear()) * x.q), tol);
  }
}

}  // namespace

TEST(GmapPlan, ADepthImageAndItsCloudGiveTheSamePlan) {
  ASSERT_EQ(plan(depth_args() + " --command " + kCommand, kRoot / "depth"), 0)
      << slurp(kRoot / "log.txt");
  ASSERT_EQ(plan(cloud_args() + " --command " + kCommand, kRoot / "cloud"), 0)
      << slurp(kRoot / "log.txt");
  const PlanFile a = plan_of(kRoot / "depth"), b = plan_of(kRoot / "cloud");
  EXPECT_EQ(a.frame, "camera");
  expect_same_plan(a, b, Eigen::Isometry3d::Identity(), 1e-9);
  EXPECT_EQ(labels_of(kRoot / "depth"), labels_of(kRoot / "cloud"));
  // The plan itself: approach, articulate, retreat in order and in time; the gripper open
  // before and after, closed while pulling; the approach ends at the contact; the
  // part's joint moves from its state to the target, 1 for "open".
  ASSERT_GE(a.waypoints.size(), 3u);
  std::map<std::string, int> order{{"approach", 0}, {"articulate", 1}, {"retreat", 2}};
  std::size_t first_articulate = a.waypoints.size(), last_approach = 0;
  for (std::size_t k = 0; k < a.waypoints.size(); ++k) {
    const auto& w = a.waypoints[k];
    if (k > 0) {
      EXPECT_GE(order[w.phase], order[a.waypoints[k - 1].phase]) << k;
      EXPECT_GT(w.t, a.waypoints[k - 1].t) << k;
    }
    if (w.phase == "articulate" && first_articulate == a.waypoints.size()) first_articulate = k;
    if (w.phase == "approach") last_approach = k;
    const bool closed = w.phase == "articulate" && a.action == "pull";
    EXPECT_EQ(w.gripper, closed ? 0.0 : 0.08) << k;
  }
  ASSERT_LT(first_articulate, a.waypoints.size());
  EXPECT_EQ(last_approach + 1, first_articulate);
  EXPECT_LT((a.waypoints[last_approach].p - a.contact).norm(), 1e-9);
  EXPECT_NEAR(a.waypoints.back().state, 1.0, 1e-9);
  EXPECT_EQ(a.action, "pull");
}

TEST(GmapPlan, ACameraPoseRelatesThePlansByExactlyThatPose) {
  const Eigen::Quaterniond q(Eigen::AngleAxisd(2.1, Eigen::Vector3d(-0.2, 0.9, 0.4).normalized()));
  const Eigen::Vector3d t(-0.3, 1.1, 0.75);
  char pose[256];
  std::snprintf(pose, sizeof pose, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g", t.x(), t.y(), t.z(),
                q.x(), q.y(), q.z(), q.w());
  ASSERT_EQ(plan(cloud_args() + " --command " + kCommand, kRoot / "cam"), 0)
      << slurp(kRoot / "log.txt");
  ASSERT_EQ(
      plan(cloud_args() + " --command " + kCommand + " --T-base-camera " + pose, kRoot / "base"), 0)
      << slurp(kRoot / "log.txt");
  const PlanFile a = plan_of(kRoot / "cam"), b = plan_of(kRoot / "base");
  EXPECT_EQ(b.frame, "base");
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = q.toRotationMatrix();
  T.translation() = t;
  expect_same_plan(a, b, T, 1e-9);
  EXPECT_LT((b.part.axis - T.linear() * a.part.axis).norm(), 1e-12);
  EXPECT_LT((b.part.origin - T * a.part.origin).norm(), 1e-12);
  // plan.csv holds the same waypoints.
  std::ifstream csv(kRoot / "base" / "plan.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "t,phase,state,x,y,z,qx,qy,qz,qw,gripper");
  std::size_t rows = 0;
  for (; std::getline(csv, line); ++rows) {
    double t_s, s, x, y, z;
    char phase[32];
    ASSERT_EQ(
        std::sscanf(line.c_str(), "%lf,%31[a-z],%lf,%lf,%lf,%lf", &t_s, phase, &s, &x, &y, &z), 6)
        << line;
    const auto& w = b.waypoints.at(rows);
    EXPECT_EQ(phase, w.phase);
    EXPECT_LT((Eigen::Vector3d(x, y, z) - w.p).norm(), 1e-7) << line;
  }
  EXPECT_EQ(rows, b.waypoints.size());
}

TEST(GmapPlan, ThePictureShowsTheContactAndTheAxisWhereTheCameraSeesThem) {
  const fs::path png = kRoot / "picture.png";
  ASSERT_EQ(plan(depth_args() + " --command " + kCommand + " --picture \"" + png.string() + "\"",
                 kRoot / "pic"),
            0)
      << slurp(kRoot / "log.txt");
  int w = 0, h = 0, ch = 0;
  unsigned char* img = stbi_load(png.string().c_str(), &w, &h, &ch, 3);
  ASSERT_NE(img, nullptr) << stbi_failure_reason();
  // plan.json gives the picture's view: the camera's viewpoint (T_view_camera = I for a depth
  // image) with intrinsics zoomed onto the cloud; the picture holds it at its top left.
  const json::Value root = json::parse(slurp(kRoot / "pic" / "plan.json"));
  const json::Value* view = root.find("picture");
  ASSERT_NE(view, nullptr);
  double fx, fy, cx, cy, vw, vh;
  view->find("fx")->as_double(fx), view->find("fy")->as_double(fy);
  view->find("cx")->as_double(cx), view->find("cy")->as_double(cy);
  view->find("width")->as_double(vw), view->find("height")->as_double(vh);
  for (int i = 0; i < 16; ++i) {
    double t = 0;
    view->find("T_view_camera")->array.at(std::size_t(i)).as_double(t);
    EXPECT_EQ(t, i % 5 == 0 ? 1.0 : 0.0) << i;
  }
  ASSERT_GE(w, int(vw));
  ASSERT_GE(h, int(vh));
  const auto& k = sample().camera;
  EXPECT_NEAR(fx / fy, k.fx / k.fy, 1e-12);  // a zoom: one scale for both axes
  auto project = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d(fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy);
  };
  auto colour_near = [&](const Eigen::Vector2d& px, int r, int g, int b) {
    for (int dv = -1; dv <= 1; ++dv)
      for (int du = -1; du <= 1; ++du) {
        const long u = std::lround(px.x()) + du, v = std::lround(px.y()) + dv;
        if (u < 0 || v < 0 || u >= vw || v >= vh) continue;
        const unsigned char* c = img + 3 * (v * w + u);
        if (c[0] == r && c[1] == g && c[2] == b) return true;
      }
    return false;
  };
  const PlanFile f = plan_of(kRoot / "pic");
  // The contact: green (0, 200, 0) at its pixel.
  const Eigen::Vector2d c = project(f.contact);
  EXPECT_TRUE(colour_near(c, 0, 200, 0)) << c.transpose();
  // The hinge: red (220, 20, 20) at the foot of the contact on the axis line.
  ASSERT_EQ(f.part.type, "revolute");
  const Eigen::Vector3d foot =
      f.part.origin + (f.contact - f.part.origin).dot(f.part.axis) * f.part.axis;
  const Eigen::Vector2d a = project(foot);
  EXPECT_TRUE(colour_near(a, 220, 20, 20)) << a.transpose();
  EXPECT_GT((a - c).norm(), 12);  // the two marks are apart: neither hides the other
  // The part colours and the static grey are in the picture; the background is white.
  std::map<std::uint32_t, int> count;
  for (int i = 0; i < w * h; ++i)
    ++count[(std::uint32_t(img[3 * i]) << 16) | (std::uint32_t(img[3 * i + 1]) << 8) |
            img[3 * i + 2]];
  EXPECT_GT(count[0xa5a5a5], 50);         // static
  EXPECT_GT(count[0xffffff], w * h / 4);  // background
  stbi_image_free(img);
}

TEST(GmapPlan, APerceptionReadBackGivesTheNetworksPlan) {
  ASSERT_EQ(perceive(cloud_args(), kRoot / "seen"), 0) << slurp(kRoot / "log.txt");
  ASSERT_EQ(
      plan(cloud_args() + " --command " + kCommand + " --geometric-affordance", kRoot / "net"), 0)
      << slurp(kRoot / "log.txt");
  ASSERT_EQ(plan(cloud_args() + " --command " + kCommand + " --perception \"" +
                     (kRoot / "seen").string() + "\"",
                 kRoot / "read"),
            0)
      << slurp(kRoot / "log.txt");
  expect_same_plan(plan_of(kRoot / "net"), plan_of(kRoot / "read"), Eigen::Isometry3d::Identity(),
                   1e-12);
  EXPECT_EQ(slurp(kRoot / "net" / "perception.json"), slurp(kRoot / "read" / "perception.json"));
}

TEST(GmapPlan, TheUsersLabelsBecomeTheParts) {
  // The renderer's labels, one part renumbered 5 and a gap: parts 1..K in order of the labels.
  const auto& r = sample();
  std::vector<std::int64_t> labels = r.seg_label;
  std::int64_t kmax = 0;
  for (auto& l : labels) kmax = std::max(kmax, l = l == 0 ? 0 : 5 * l);
  gmap::io::write_npy(kRoot / "labels.npy", labels.data(), {std::int64_t(labels.size())});
  gmap::io::write_npy_matrix(kRoot / "raw.npy", gmap::RowMatrix<double>(r.points.cast<double>()));
  ASSERT_EQ(perceive("--cloud \"" + (kRoot / "raw.npy").string() + "\" --labels \"" +
                         (kRoot / "labels.npy").string() + "\"",
                     kRoot / "user"),
            0)
      << slurp(kRoot / "log.txt");
  const auto got = labels_of(kRoot / "user");
  ASSERT_EQ(got.size(), labels.size());
  for (std::size_t i = 0; i < got.size(); ++i) ASSERT_EQ(got[i], labels[i] / 5) << i;
  std::size_t parts = 0;
  for (auto l : r.seg_label) parts = std::max(parts, std::size_t(l));
  EXPECT_EQ(parts_of(kRoot / "user").size(), parts);
}

TEST(GmapPlan, ARegionOfInterestKeepsOnlyItsPixels) {
  const auto& k = sample().camera;
  const int u0 = 0, v0 = k.height / 8, u1 = k.width / 2, v1 = k.height;  // the left half
  const std::string roi = std::to_string(u0) + "," + std::to_string(v0) + "," + std::to_string(u1) +
                          "," + std::to_string(v1);
  ASSERT_EQ(perceive(depth_args() + " --roi " + roi, kRoot / "roi"), 0) << slurp(kRoot / "log.txt");
  ASSERT_EQ(perceive(depth_args(), kRoot / "all"), 0) << slurp(kRoot / "log.txt");
  const auto in = gmap::io::read_npy(kRoot / "roi" / "pixels.npy").values<std::int64_t>();
  const auto all = gmap::io::read_npy(kRoot / "all" / "pixels.npy").values<std::int64_t>();
  std::vector<std::int64_t> expected;
  for (auto p : all)
    if (p % k.width >= u0 && p % k.width < u1 && p / k.width >= v0 && p / k.width < v1)
      expected.push_back(p);
  EXPECT_EQ(in, expected);
  EXPECT_LT(in.size(), all.size());
  // A mask that keeps the same pixels gives the same points.
  std::vector<std::string> rows(std::size_t(k.height), std::string(std::size_t(k.width), '\0'));
  for (int v = v0; v < v1; ++v)
    for (int u = u0; u < u1; ++u) rows[std::size_t(v)][std::size_t(u)] = char(255);
  std::ofstream(kRoot / "mask.png", std::ios::binary)
      << gmap::test::make_png(k.width, k.height, 8, 0, rows);
  ASSERT_EQ(
      perceive(depth_args() + " --mask \"" + (kRoot / "mask.png").string() + "\"", kRoot / "mask"),
      0)
      << slurp(kRoot / "log.txt");
  EXPECT_EQ(gmap::io::read_npy(kRoot / "mask" / "pixels.npy").values<std::int64_t>(), in);
  EXPECT_EQ(labels_of(kRoot / "mask"), labels_of(kRoot / "roi"));
}

TEST(GmapPlan, BadInputFailsWithItsMessageAndWritesNothing) {
  const fs::path out = kRoot / "never";
  const fs::path pic = kRoot / "never.png";
  auto expect_fails = [&](const std::string& verb, const std::string& args, int rc,
                          const std::string& fragment) {
    SCOPED_TRACE(args);
    EXPECT_EQ(run(GMAP_TOOL_EXE, verb + " " + args + " --out \"" + out.string() + "\"",
                  kRoot / "log.txt"),
              rc)
        << slurp(kRoot / "log.txt");
    EXPECT_NE(slurp(kRoot / "log.txt").find(fragment), std::string::npos)
        << slurp(kRoot / "log.txt");
    EXPECT_FALSE(fs::exists(out));
    EXPECT_FALSE(fs::exists(pic));
  };
  const std::string cloud = cloud_args(), cmd = " --command " + kCommand;
  expect_fails("plan", cloud, 106, "--command is required");
  expect_fails("plan", cloud + " --command \"open the gate\"", 1, "accepted forms:");
  expect_fails("plan", cloud + " --command \"open drawer 1\"", 1,
               "[gmap] select_part: no part with at least 50 visible points matches");
  expect_fails("plan", cloud + cmd + " --picture \"" + (kRoot / "p.jpg").string() + "\"", 1,
               "--picture '");
  expect_fails("plan", cloud + cmd + " --perception \"" + (kRoot / "nowhere").string() + "\"", 1,
               "[gmap] gmap --perception: cannot open '" + (kRoot / "nowhere").string());
  // A perception in the base frame without the pose it was written with.
  ASSERT_EQ(perceive(cloud + " --T-base-camera 0,0,1,0,0,0,1", kRoot / "based"), 0)
      << slurp(kRoot / "log.txt");
  expect_fails("plan", cloud + cmd + " --perception \"" + (kRoot / "based").string() + "\"", 1,
               "it is in the base frame; pass the same --T-base-camera as then");
  // A perception of another input (the first 1000 points).
  gmap::io::write_npy_matrix(kRoot / "part.npy",
                             gmap::RowMatrix<double>(depth_scene().cloud.topRows(1000)));
  ASSERT_EQ(perceive("--cloud \"" + (kRoot / "part.npy").string() + "\"", kRoot / "other"), 0)
      << slurp(kRoot / "log.txt");
  expect_fails("plan", cloud + cmd + " --perception \"" + (kRoot / "other").string() + "\"", 1,
               "labels for");
  std::vector<std::int64_t> few(10, 0);
  gmap::io::write_npy(kRoot / "few.npy", few.data(), {10});
  expect_fails("perceive", cloud + " --labels \"" + (kRoot / "few.npy").string() + "\"", 1,
               "has 10 labels for");
  expect_fails("perceive", cloud + " --points -5", 1,
               "[gmap] gmap: --points '-5' is not a non-negative integer; pass e.g. --points 8192");
  expect_fails("perceive", cloud + " --roi 0,0,10,10", 1,
               "--mask, --roi and --intrinsics go with --depth");
  expect_fails("perceive", depth_args() + " --roi 0,0,10", 1, "--roi '0,0,10': pass u0,v0,u1,v1");
  expect_fails("perceive", depth_args() + " --roi 10,0,5,10", 1, "with 0 <= u0 < u1 <=");
  std::ofstream(kRoot / "small_mask.png", std::ios::binary)
      << gmap::test::make_png(4, 4, 8, 0, std::vector<std::string>(4, std::string(4, '\1')));
  expect_fails("perceive", depth_args() + " --mask \"" + (kRoot / "small_mask.png").string() + "\"",
               1, "is 4×4, the depth image");
}

TEST(GmapPlan, TheNetworkRunsOnAtMostPointsAndEveryPointGetsALabel) {
  const fs::path log = kRoot / "points.txt";
  ASSERT_EQ(run(GMAP_TOOL_EXE,
                "perceive " + cloud_args() + " --points 500 --json --out \"" +
                    (kRoot / "p500").string() + "\"",
                log),
            0)
      << slurp(log);
  const json::Value out = json::parse(slurp(log));
  double network = 0, valid = 0;
  out.find("network_points")->as_double(network);
  out.find("valid")->as_double(valid);
  EXPECT_EQ(network, 500);
  EXPECT_EQ(valid, double(depth_scene().cloud.rows()));
  const auto labels = labels_of(kRoot / "p500");
  ASSERT_EQ(labels.size(), std::size_t(depth_scene().cloud.rows()));
  const std::size_t parts = parts_of(kRoot / "p500").size();
  for (auto l : labels) {
    EXPECT_GE(l, 0);
    EXPECT_LE(l, std::int64_t(parts));
  }
  // Fewer points than --points: the network sees them all, as with --points 0.
  ASSERT_EQ(perceive(cloud_args() + " --points 0", kRoot / "p0"), 0) << slurp(kRoot / "log.txt");
  ASSERT_EQ(perceive(cloud_args(), kRoot / "pdef"), 0) << slurp(kRoot / "log.txt");
  EXPECT_EQ(labels_of(kRoot / "p0"), labels_of(kRoot / "pdef"));
}
