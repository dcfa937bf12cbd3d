// Tests of gmap/io/dataset.hpp: a sample folder round-trips, writes are atomic (a stale .tmp is
// never taken for a sample), splits are 9:1:1 by instance and never split an instance, and bad
// input / bad files raise the documented errors.
#include "gmap/io/dataset.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>

#include "../error_check.hpp"
#include "../file_size_limit.hpp"

namespace fs = std::filesystem;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("gmap_test_dataset_" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

gmap::io::SampleRecord make_record(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> U(-1.f, 1.f);
  gmap::io::SampleRecord r;
  r.instance = "microwave_0003";
  r.category = "Microwave";
  r.points.resize(n, 3);
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) r.points(i, k) = U(rng);
  for (int i = 0; i < n; ++i) {
    r.seg_label.push_back(i % 3);
    r.movable_label.push_back(i % 3 > 0 ? 1 : 0);
  }
  for (int k = 1; k <= 2; ++k) {
    gmap::io::PartRecord p;
    p.label = k;
    p.link_name = "link_" + std::to_string(k);
    p.joint_name = "joint \"" + std::to_string(k) + "\"\\";  // escapes survive
    p.semantic = k == 1 ? "door" : "drawer";
    p.type = k == 1 ? gmap::JointType::revolute : gmap::JointType::prismatic;
    p.axis = Eigen::Vector3d(U(rng), U(rng), U(rng)).normalized();
    p.position = Eigen::Vector3d(U(rng), U(rng), U(rng));
    p.state = 0.1 * k + 1e-17;
    p.range = 1.0 / 3.0;
    r.parts.push_back(p);
  }
  r.camera.T_camera_object.topLeftCorner<3, 3>() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  r.camera.T_camera_object.topRightCorner<3, 1>() = Eigen::Vector3d(0.1, -0.2, 1.7);
  r.camera.fx = 614.9;
  r.valid_pixels = 12345;
  r.with_replacement = true;
  r.joint_state_q = {0.25, -0.0, 1e-300};
  return r;
}

}  // namespace

TEST(Dataset, SampleRoundTripsExactly) {
  const fs::path dir = fresh_dir("rt");
  const auto r = make_record(100, 1);
  gmap::io::write_sample(dir, "s0", r);
  EXPECT_TRUE(gmap::io::sample_exists(dir, "s0"));
  EXPECT_FALSE(fs::exists(dir / "s0.tmp"));
  for (const char* f :
       {"point_cloud.npy", "seg_label.npy", "movable_label.npy", "joint_params.json"})
    EXPECT_TRUE(fs::is_regular_file(dir / "s0" / f)) << f;
  const auto b = gmap::io::read_sample(dir / "s0");
  EXPECT_EQ(b.instance, r.instance);
  EXPECT_EQ(b.category, r.category);
  EXPECT_TRUE(b.points == r.points);
  EXPECT_EQ(b.seg_label, r.seg_label);
  EXPECT_EQ(b.movable_label, r.movable_label);
  ASSERT_EQ(b.parts.size(), r.parts.size());
  for (std::size_t k = 0; k < r.parts.size(); ++k) {
    EXPECT_EQ(b.parts[k].label, r.parts[k].label);
    EXPECT_EQ(b.parts[k].link_name, r.parts[k].link_name);
    EXPECT_EQ(b.parts[k].joint_name, r.parts[k].joint_name);
    EXPECT_EQ(b.parts[k].semantic, r.parts[k].semantic);
    EXPECT_EQ(b.parts[k].type, r.parts[k].type);
    // Shortest round-trip formatting: exact.
    EXPECT_EQ(b.parts[k].axis, r.parts[k].axis);
    EXPECT_EQ(b.parts[k].position, r.parts[k].position);
    EXPECT_EQ(b.parts[k].state, r.parts[k].state);
    EXPECT_EQ(b.parts[k].range, r.parts[k].range);
    const auto j = b.parts[k].joint<double>();
    EXPECT_EQ(j.axis, r.parts[k].axis);
  }
  EXPECT_EQ(b.camera.T_camera_object, r.camera.T_camera_object);
  EXPECT_EQ(b.camera.fx, r.camera.fx);
  EXPECT_EQ(b.camera.width, 640);
  EXPECT_EQ(b.valid_pixels, 12345);
  EXPECT_TRUE(b.with_replacement);
  EXPECT_EQ(b.joint_state_q, r.joint_state_q);
  // The label files are NumPy int64 vectors and the cloud float32 N×3 (read back with npy).
  const auto seg = gmap::io::read_npy(dir / "s0" / "seg_label.npy");
  EXPECT_EQ(seg.dtype, gmap::io::NpyDType::i64);
  EXPECT_EQ(seg.shape, (std::vector<std::int64_t>{100}));
  const auto pc = gmap::io::read_npy(dir / "s0" / "point_cloud.npy");
  EXPECT_EQ(pc.dtype, gmap::io::NpyDType::f32);
  EXPECT_EQ(pc.shape, (std::vector<std::int64_t>{100, 3}));
}

TEST(Dataset, StaleTemporaryIsNotASampleAndIsReplaced) {
  const fs::path dir = fresh_dir("tmp");
  fs::create_directories(dir / "s1.tmp");
  std::ofstream(dir / "s1.tmp" / "point_cloud.npy") << "half";
  EXPECT_FALSE(gmap::io::sample_exists(dir, "s1"));
  gmap::io::write_sample(dir, "s1", make_record(5, 2));
  EXPECT_TRUE(gmap::io::sample_exists(dir, "s1"));
  EXPECT_FALSE(fs::exists(dir / "s1.tmp"));
  // Rewriting replaces the old sample.
  gmap::io::write_sample(dir, "s1", make_record(7, 3));
  EXPECT_EQ(gmap::io::read_sample(dir / "s1").points.rows(), 7);
}

TEST(Dataset, SplitIsByInstanceAndNineOneOne) {
  std::vector<std::string> inst;
  for (int i = 0; i < 110; ++i) inst.push_back("obj_" + std::to_string(i));
  const auto s = gmap::io::split_instances(inst, 42);
  EXPECT_EQ(s[0].size(), 90u);
  EXPECT_EQ(s[1].size(), 10u);
  EXPECT_EQ(s[2].size(), 10u);
  std::set<std::string> all;
  for (const auto& part : s) all.insert(part.begin(), part.end());
  EXPECT_EQ(all.size(), 110u);  // disjoint and complete
  // Deterministic and independent of the input order.
  std::vector<std::string> rev(inst.rbegin(), inst.rend());
  EXPECT_EQ(gmap::io::split_instances(rev, 42), s);
  EXPECT_NE(gmap::io::split_instances(inst, 43), s);
  // Small sets still get every split.
  const auto s3 = gmap::io::split_instances({"a", "b", "c"}, 1);
  EXPECT_EQ(s3[0].size() + s3[1].size() + s3[2].size(), 3u);
  EXPECT_EQ(s3[1].size(), 1u);
  EXPECT_EQ(s3[2].size(), 1u);
  EXPECT_EQ(gmap::io::split_instances({"a", "b"}, 1)[0].size(), 2u);
}

TEST(Dataset, SplitFilesNeverSeparateAnInstance) {
  const fs::path dir = fresh_dir("splits");
  std::map<std::string, std::vector<std::string>> by;
  for (int i = 0; i < 22; ++i)
    for (int s = 0; s < 5; ++s)
      by["inst" + std::to_string(i)].push_back("inst" + std::to_string(i) + "_" +
                                               std::to_string(s));
  gmap::io::write_splits(dir, by, 9);
  std::map<std::string, std::string> file_of_instance;
  std::size_t total = 0;
  for (const char* f : {"train.txt", "val.txt", "test.txt"}) {
    const auto names = gmap::io::read_split(dir / f);
    total += names.size();
    for (const auto& n : names) {
      const std::string inst = n.substr(0, n.find('_'));
      auto [it, inserted] = file_of_instance.emplace(inst, f);
      EXPECT_EQ(it->second, f) << n << " is in two split files";
    }
  }
  EXPECT_EQ(total, 110u);
  EXPECT_EQ(gmap::io::read_split(dir / "val.txt").size(), 10u);  // 2 instances × 5
  EXPECT_THROW(gmap::io::read_split(dir / "nope.txt"), gmap::runtime_error);
}

TEST(Dataset, WriteRejectsBadInput) {
  const fs::path dir = fresh_dir("bad_in");
  auto r = make_record(4, 4);
  EXPECT_THROW(gmap::io::write_sample(dir, "", r), gmap::invalid_argument);
  EXPECT_THROW(gmap::io::write_sample(dir, "a/b", r), gmap::invalid_argument);
  EXPECT_THROW(gmap::io::write_sample(dir, "..", r), gmap::invalid_argument);
  r.seg_label.pop_back();
  EXPECT_THROW(gmap::io::write_sample(dir, "x", r), gmap::invalid_argument);
  EXPECT_FALSE(fs::exists(dir / "x"));
}

TEST(Dataset, ReadRejectsBadFiles) {
  const fs::path dir = fresh_dir("bad_files");
  gmap::io::write_sample(dir, "s", make_record(6, 5));
  const fs::path json = dir / "s" / "joint_params.json";
  const std::string good = [&] {
    std::ifstream in(json);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }();
  auto expect_bad = [&](const std::string& text, const char* what) {
    std::ofstream(json, std::ios::trunc) << text;
    try {
      gmap::io::read_sample(dir / "s");
      ADD_FAILURE() << "no throw for " << what;
    } catch (const gmap::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("joint_params.json"), std::string::npos) << e.what();
    }
  };
  expect_bad("", "empty");
  expect_bad("{", "unterminated");
  expect_bad("[1, 2]", "not an object");
  expect_bad(good + "x", "trailing");
  std::string t = good;
  t.replace(t.find("\"revolute\""), 10, "\"spherical\"");
  expect_bad(t, "bad type");
  t = good;
  t.replace(t.find("\"instance\""), 10, "\"instanse\"");
  expect_bad(t, "missing key");
  t = good;
  t.replace(t.find("\"range\": "), 9, "\"range\": \"1\", \"x\": ");
  expect_bad(t, "wrong type");
  // Whole numbers are range-checked before they are converted (UB before the fix).
  auto replace_value = [&](const std::string& key, const std::string& value) {
    std::string u = good;
    const std::size_t k = u.find("\"" + key + "\": ");
    EXPECT_NE(k, std::string::npos) << key;
    const std::size_t b = k + key.size() + 4;
    const std::size_t e = u.find_first_of(",}\n", b);
    return u.replace(b, e - b, value);
  };
  for (const char* v : {"1e300", "-1e300", "2.5", "0", "-7", "70000"})
    expect_bad(replace_value("width", v), "bad width");
  for (const char* v : {"1e300", "-1", "0.5"}) expect_bad(replace_value("valid_pixels", v), v);
  for (const char* v : {"1e300", "0", "1.5", "-3"}) expect_bad(replace_value("label", v), v);
  // The same text parses from memory, and names what the caller calls it.
  gmap::io::SampleRecord from_text;
  gmap::io::parse_joint_params(good, from_text, "mine.json");
  EXPECT_EQ(from_text.parts.size(), 2u);
  try {
    gmap::io::parse_joint_params(replace_value("height", "1e300"), from_text, "mine.json");
    ADD_FAILURE() << "a height of 1e300 was accepted";
  } catch (const gmap::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("mine.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("'height'"), std::string::npos) << e.what();
  }
  std::ofstream(json, std::ios::trunc) << good;
  EXPECT_NO_THROW(gmap::io::read_sample(dir / "s"));
  // Label files must match the cloud.
  const std::vector<std::int64_t> short_labels(5, 0);
  gmap::io::write_npy(dir / "s" / "seg_label.npy", short_labels.data(), {5});
  EXPECT_THROW(gmap::io::read_sample(dir / "s"), gmap::runtime_error);
  const std::vector<float> float_labels(6, 0.f);
  gmap::io::write_npy(dir / "s" / "seg_label.npy", float_labels.data(), {6});
  EXPECT_THROW(gmap::io::read_sample(dir / "s"), gmap::runtime_error);
  fs::remove(dir / "s" / "point_cloud.npy");
  EXPECT_THROW(gmap::io::read_sample(dir / "s"), gmap::runtime_error);
}

TEST(Dataset, JointParamsDefectsAreNamed) {
  gmap::io::SampleRecord r = make_record(4, 9);
  const std::string good = gmap::io::joint_params_json(r);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const std::size_t k = t.find(from);
    EXPECT_NE(k, std::string::npos) << from;
    return k == std::string::npos ? t : t.replace(k, from.size(), to);
  };
  auto expect_bad = [&](const std::string& text, const std::string& what) {
    gmap::io::SampleRecord out;
    gmap::test::expect_error<gmap::runtime_error>(
        [&] { gmap::io::parse_joint_params(text, out, "jp.json"); }, "read_sample",
        "'jp.json': " + what + "; the file must be a joint_params.json");
  };
  gmap::io::SampleRecord back;
  gmap::io::parse_joint_params(good, back, "jp.json");  // the unchanged text is accepted
  ASSERT_EQ(back.parts.size(), 2u);
  const std::string fx = "\"fx\": 614.9";
  expect_bad(replaced(fx, "\"fx\": 1e400"), "key 'fx' (1e400) is out of double's range");
  const std::string T = "\"T_camera_object\": [";
  expect_bad(replaced(T, T + "[1, 0, 0, 0], "), "T_camera_object must be 4×4");
  expect_bad(replaced(T, T.substr(0, T.size() - 1) +
                             "[[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 0]], \"x\": ["),
             "T_camera_object must be 4×4");
  expect_bad(
      replaced(T, T.substr(0, T.size() - 1) +
                      "[[\"1\", 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], \"x\": ["),
      "T_camera_object must hold numbers");
  expect_bad(replaced("\"parts\": [", "\"parts\": [7, "), "each part must be an object");
  expect_bad(replaced("\"axis\": [", "\"axis\": [1, "), "key 'axis' must hold 3 numbers");
  expect_bad(replaced("\"axis\": [", "\"axis\": [\"1\", "), "key 'axis' must hold 3 numbers");
  expect_bad(replaced("\"position\": [", "\"position\": [1, "),
             "key 'position' must hold 3 numbers");
}

TEST(Dataset, FailedWritesKeepThePreviousSample) {
  const fs::path dir = fresh_dir("failed_write");
  const auto small = make_record(5, 3);
  gmap::io::write_sample(dir, "s", small);
  const auto big = make_record(20000, 4);
  {
    gmap::test::FileSizeLimit limit(8192);  // the point cloud's write fails as on a full disk
    gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::write_sample(dir, "s", big); },
                                                  "write_npy", "failed; is the disk full?");
  }
  const auto back = gmap::io::read_sample(dir / "s");
  EXPECT_EQ(back.points, small.points);
  EXPECT_EQ(back.seg_label, small.seg_label);
  // A folder that cannot be created (its parent is a file) is named with the reason.
  std::ofstream(dir / "plain_file") << "x";
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::write_sample(dir / "plain_file" / "sub", "s", small); }, "write_sample",
      "cannot create '" + (dir / "plain_file" / "sub").string() + "': ");
  // joint_params.json missing, or a folder where it should be.
  fs::remove(dir / "s" / "joint_params.json");
  gmap::test::expect_error<gmap::runtime_error>(
      [&] { gmap::io::read_sample(dir / "s"); }, "read_sample",
      "cannot open '" + (dir / "s" / "joint_params.json").string() + "'");
  fs::create_directories(dir / "s" / "joint_params.json");
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::read_sample(dir / "s"); },
                                                "read_sample", "is a folder, not a file");
  gmap::test::expect_error<gmap::runtime_error>([&] { gmap::io::read_split(dir); }, "read_split",
                                                "is a folder, not a file");
}
