// End-to-end test of `gmap perceive` (apps/gmap): the same cloud as .npy, .ply and .pcd gives the
// same files; labels.npy, perception.json and labels.ply agree with each other; a camera pose
// moves the axes and origins by exactly that pose and leaves the labels alone; a depth PNG with
// its intrinsics gives what its back-projection (computed here by the pinhole formula) gives as
// a cloud; and every bad input fails with its message, writing nothing.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "gmap/io/npy.hpp"
#include "gmap/io/pcd.hpp"
#include "gmap/io/ply.hpp"
#include "png_writer.hpp"

#define GMAP_TOOL_TEST_ROOT "gmap_test_tool_"
#include "tool_fixture.hpp"

using namespace gmap::test::tool;

TEST(GmapTool, EveryCloudFormatGivesTheSameFiles) {
  const auto& r = sample();
  const gmap::RowMatrix<double> P = r.points.cast<double>();
  gmap::io::write_npy_matrix(kRoot / "c.npy", P);
  gmap::io::write_ply((kRoot / "c.ply").string(), P);
  gmap::io::write_pcd(kRoot / "c.pcd", P);
  for (const char* f : {"c.npy", "c.ply", "c.pcd"}) {
    SCOPED_TRACE(f);
    ASSERT_EQ(
        perceive("--cloud \"" + (kRoot / f).string() + "\"", kRoot / (std::string(f) + ".out")), 0)
        << slurp(kRoot / "log.txt");
  }
  for (const char* f : {"c.ply.out", "c.pcd.out"}) {
    EXPECT_EQ(slurp(kRoot / f / "labels.npy"), slurp(kRoot / "c.npy.out" / "labels.npy")) << f;
    EXPECT_EQ(slurp(kRoot / f / "perception.json"), slurp(kRoot / "c.npy.out" / "perception.json"))
        << f;
  }
  // The three files agree: one label per point in [0, K], every part used, the PLY coloured by
  // label (static grey 165, parts not grey), axes unit, states in [0, 1].
  const fs::path out = kRoot / "c.npy.out";
  const auto labels = labels_of(out);
  const auto parts = parts_of(out);
  ASSERT_EQ(labels.size(), std::size_t(P.rows()));
  std::vector<int> used(parts.size() + 1, 0);
  for (auto l : labels) {
    ASSERT_GE(l, 0);
    ASSERT_LE(l, std::int64_t(parts.size()));
    used[std::size_t(l)] = 1;
  }
  for (std::size_t k = 1; k < used.size(); ++k) EXPECT_TRUE(used[k]) << k;
  for (std::size_t k = 0; k < parts.size(); ++k) {
    EXPECT_EQ(parts[k].label, int(k) + 1);
    EXPECT_NEAR(parts[k].axis.norm(), 1.0, 1e-12);
    EXPECT_GE(parts[k].state, 0.0);
    EXPECT_LE(parts[k].state, 1.0);
    EXPECT_TRUE(parts[k].type == "revolute" || parts[k].type == "prismatic");
  }
  const auto ply = gmap::io::read_ply<double>((out / "labels.ply").string());
  ASSERT_EQ(ply.points.rows(), P.rows());
  EXPECT_TRUE(ply.points.isApprox(P, 1e-12));
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const bool grey = ply.colors(i, 0) == 165 && ply.colors(i, 1) == 165 && ply.colors(i, 2) == 165;
    EXPECT_EQ(grey, labels[std::size_t(i)] == 0) << i;
  }
}

TEST(GmapTool, ACameraPoseMovesAxesAndOriginsByExactlyThatPose) {
  const auto& r = sample();
  gmap::io::write_npy_matrix(kRoot / "p.npy", gmap::RowMatrix<double>(r.points.cast<double>()));
  const std::string cloud = "--cloud \"" + (kRoot / "p.npy").string() + "\"";
  ASSERT_EQ(perceive(cloud, kRoot / "cam"), 0) << slurp(kRoot / "log.txt");
  // x, y, z, qx, qy, qz, qw: a camera 1.2 m up, looking down and sideways.
  const Eigen::Quaterniond q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.3, -1, 0.5).normalized()) *
                               Eigen::Quaterniond::Identity();
  const Eigen::Vector3d t(0.4, -0.25, 1.2);
  char pose[256];
  std::snprintf(pose, sizeof pose, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g", t.x(), t.y(), t.z(),
                q.x(), q.y(), q.z(), q.w());
  ASSERT_EQ(perceive(cloud + " --T-base-camera " + pose, kRoot / "base"), 0)
      << slurp(kRoot / "log.txt");
  EXPECT_EQ(labels_of(kRoot / "cam"), labels_of(kRoot / "base"));
  const auto a = parts_of(kRoot / "cam"), b = parts_of(kRoot / "base");
  ASSERT_EQ(a.size(), b.size());
  const Eigen::Matrix3d R = q.toRotationMatrix();
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_LT((b[k].axis - R * a[k].axis).norm(), 1e-12);
    EXPECT_LT((b[k].origin - (R * a[k].origin + t)).norm(), 1e-12);
    EXPECT_EQ(b[k].state, a[k].state);
    EXPECT_EQ(b[k].range, a[k].range);
  }
  // The same pose as a 4×4 matrix gives the same result.
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = R;
  M.topRightCorner<3, 1>() = t;
  std::string m;
  for (int i = 0; i < 16; ++i) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%s%.17g", i ? "," : "", M(i / 4, i % 4));
    m += buf;
  }
  ASSERT_EQ(perceive(cloud + " --T-base-camera " + m, kRoot / "base4"), 0)
      << slurp(kRoot / "log.txt");
  const auto c = parts_of(kRoot / "base4");
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_LT((c[k].axis - b[k].axis).norm(), 1e-12);
}

TEST(GmapTool, ADepthImageGivesWhatItsBackProjectionGives) {
  if (!GMAP_TOOL_HAS_DEPTH) GTEST_SKIP() << "the gmap tool was built without stb (libstb-dev)";
  fs::create_directories(kRoot);
  // A box in front of a wall, 64 × 48 pixels, with a hole (0 = no measurement).
  const int w = 64, h = 48;
  const double fx = 50, fy = 52, cx = 31.5, cy = 23.5, scale = 0.0005;
  std::vector<std::uint16_t> units(std::size_t(w * h));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const bool box = u > 16 && u < 48 && v > 10 && v < 40;
      const bool hole = u > 28 && u < 34 && v > 20 && v < 26;
      units[std::size_t(v * w + u)] = hole ? 0 : std::uint16_t(box ? 1600 + 3 * u : 2400);
    }
  std::ofstream(kRoot / "d.png", std::ios::binary) << gmap::test::depth_png(w, h, units);
  std::ofstream(kRoot / "k.json") << R"({"width": 64, "height": 48, "fx": 50, "fy": 52, "ppx": 31.5,
      "ppy": 23.5, "coeffs": [0, 0, 0, 0, 0], "depth_scale": 0.0005})";
  gmap::RowMatrix<double> P;
  std::vector<std::int64_t> pixels;
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u)
      if (const auto d = units[std::size_t(v * w + u)]; d != 0) {
        const double z = double(float(d * scale));  // the tool keeps depths as float metres
        P.conservativeResize(P.rows() + 1, 3);
        // z · ((u − cx)/fx, (v − cy)/fy, 1), rounded in this order: on a regular grid FPS meets
        // exact ties, so a one-ulp difference could pick other centres.
        P.row(P.rows() - 1) << z * ((u - cx) / fx), z * ((v - cy) / fy), z;
        pixels.push_back(v * w + u);
      }
  gmap::io::write_npy_matrix(kRoot / "bp.npy", P);
  ASSERT_EQ(perceive("--depth \"" + (kRoot / "d.png").string() + "\" --intrinsics \"" +
                         (kRoot / "k.json").string() + "\"",
                     kRoot / "depth"),
            0)
      << slurp(kRoot / "log.txt");
  ASSERT_EQ(perceive("--cloud \"" + (kRoot / "bp.npy").string() + "\"", kRoot / "bp"), 0)
      << slurp(kRoot / "log.txt");
  EXPECT_EQ(gmap::io::read_npy(kRoot / "depth" / "pixels.npy").values<std::int64_t>(), pixels);
  EXPECT_EQ(labels_of(kRoot / "depth"), labels_of(kRoot / "bp"));
  const auto a = parts_of(kRoot / "depth"), b = parts_of(kRoot / "bp");
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_LT((a[k].origin - b[k].origin).norm(), 1e-9);
}

TEST(GmapTool, BadInputFailsWithItsMessageAndWritesNothing) {
  const auto& r = sample();
  gmap::io::write_npy_matrix(kRoot / "b.npy", gmap::RowMatrix<double>(r.points.cast<double>()));
  std::ofstream(kRoot / "cloud.xyz") << "0 0 0\n";
  std::ofstream(kRoot / "bad.ply") << "ply\nformat ascii 1.0\nelement vertex 9\nend_header\n";
  const std::string ok = "--cloud \"" + (kRoot / "b.npy").string() + "\"";
  const fs::path out = kRoot / "never";
  auto expect_fails = [&](const std::string& args, int rc, const std::string& fragment) {
    SCOPED_TRACE(args);
    EXPECT_EQ(perceive(args, out), rc) << slurp(kRoot / "log.txt");
    EXPECT_NE(slurp(kRoot / "log.txt").find(fragment), std::string::npos)
        << slurp(kRoot / "log.txt");
    EXPECT_FALSE(fs::exists(out));
  };
  expect_fails("", 1, "[gmap] gmap: pass either --cloud FILE or --depth PNG --intrinsics JSON");
  expect_fails(ok + " --depth x.png", 1, "pass either --cloud FILE or --depth");
  expect_fails("--depth x.png", 1, "--depth needs --intrinsics JSON");
  expect_fails("--cloud \"" + (kRoot / "cloud.xyz").string() + "\"", 1,
               "unknown extension '.xyz'; pass a .ply, .pcd or .npy (N×3)");
  expect_fails("--cloud \"" + (kRoot / "missing.npy").string() + "\"", 1,
               "[gmap] read_npy: cannot open '");
  expect_fails("--cloud \"" + (kRoot / "bad.ply").string() + "\"", 1, "[gmap] read_ply: '");
  expect_fails(ok + " --T-base-camera 1,2,3", 1,
               "--T-base-camera: 3 numbers; pass 16 (row-major 4×4) or 7 (x,y,z,qx,qy,qz,qw)");
  expect_fails(ok + " --T-base-camera 0,0,0,0,0,0,2", 1,
               "the quaternion (qx, qy, qz, qw) has norm 2");
  expect_fails(ok + " --T-base-camera 0,0,0,0,0,0,one", 1, "'one' is not a finite number");
  expect_fails(ok + " --T-base-camera 2,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1", 1,
               "the 4×4 matrix is not a rigid transform");
  expect_fails(ok + " --weights \"" + (kRoot / "none.safetensors").string() + "\"", 1,
               "is not a file; pass a gmap-train export");
  std::ofstream(kRoot / "small.json")
      << R"({"width": 32, "height": 48, "fx": 50, "fy": 50, "cx": 16, "cy": 24})";
  std::ofstream(kRoot / "flat.png", std::ios::binary)
      << gmap::test::depth_png(64, 48, std::vector<std::uint16_t>(64 * 48, 2000));
  expect_fails("--depth \"" + (kRoot / "flat.png").string() + "\" --intrinsics \"" +
                   (kRoot / "small.json").string() + "\"",
               1,
               GMAP_TOOL_HAS_DEPTH ? "is 64×48 but --intrinsics" : "needs a gmap built with stb");
  EXPECT_NE(run(GMAP_TOOL_EXE, "perceive " + ok, kRoot / "log.txt"), 0);  // --out is required
  EXPECT_NE(slurp(kRoot / "log.txt").find("--out is required"), std::string::npos);
}
