// End-to-end test of the gmap-data tool: `generate` and `render` on tiny sizes produce the GMAP
// layout for every category and every shared PartNet-Mobility object, the files read back with
// gmap::io, splits are by instance, the same seed gives the same bytes (whatever the thread
// count), an interrupted run resumes, and bad arguments fail.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>

#include "apps/kill.hpp"
#include "gmap/io/dataset.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kRoot = fs::temp_directory_path() / ("gmap_test_apps_" + std::to_string(::getpid()));
const std::string kTiny = " --points 512 --width 160 --height 120 --quiet";

int run(const std::string& args, const fs::path& log = {}) {
  std::string cmd = std::string("\"") + GMAP_DATA_EXE + "\" " + args;
  if (!log.empty()) cmd += " 2>\"" + log.string() + "\"";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::vector<std::string> sample_dirs(const fs::path& d) {
  std::vector<std::string> v;
  for (const auto& e : fs::directory_iterator(d))
    if (e.is_directory()) v.push_back(e.path().filename().string());
  std::sort(v.begin(), v.end());
  return v;
}

// Checks one dataset folder; returns the number of samples.
std::size_t check_layout(const fs::path& d, std::size_t points, bool ply) {
  const auto names = sample_dirs(d);
  std::map<std::string, std::string> split_of_sample;
  for (const char* f : {"train.txt", "val.txt", "test.txt"})
    for (const auto& n : gmap::io::read_split(d / f)) split_of_sample[n] = f;
  EXPECT_EQ(split_of_sample.size(), names.size());
  std::map<std::string, std::set<std::string>> splits_of_instance;
  for (const auto& n : names) {
    SCOPED_TRACE(n);
    EXPECT_EQ(n.find(".tmp"), std::string::npos);
    const auto r = gmap::io::read_sample(d / n);
    EXPECT_EQ(std::size_t(r.points.rows()), points);
    EXPECT_TRUE(r.points.allFinite());
    EXPECT_GT(r.points.col(2).minCoeff(), 0.f);  // in front of the camera
    EXPECT_GE(r.parts.size(), 1u);
    std::int64_t max_label = 0;
    for (std::size_t i = 0; i < r.seg_label.size(); ++i) {
      EXPECT_EQ(r.movable_label[i], r.seg_label[i] > 0 ? 1 : 0);
      max_label = std::max(max_label, r.seg_label[i]);
    }
    EXPECT_LE(max_label, std::int64_t(r.parts.size()));
    for (const auto& p : r.parts) {
      EXPECT_NEAR(p.axis.norm(), 1.0, 1e-9);
      EXPECT_GE(p.state, 0.0);
      EXPECT_LE(p.state, 1.0);
      EXPECT_GT(p.range, 0.0);
      EXPECT_FALSE(p.link_name.empty());
    }
    // T_camera_object is a rigid transform.
    const Eigen::Matrix3d R = r.camera.T_camera_object.topLeftCorner<3, 3>();
    EXPECT_TRUE((R.transpose() * R).isIdentity(1e-9));
    EXPECT_EQ(r.camera.width, 160);
    EXPECT_EQ(ply, fs::exists(d / n / "cloud.ply"));
    EXPECT_TRUE(split_of_sample.count(n));
    splits_of_instance[r.instance].insert(split_of_sample[n]);
  }
  for (const auto& [inst, files] : splits_of_instance) EXPECT_EQ(files.size(), 1u) << inst;
  return names.size();
}

void expect_same_bytes(const fs::path& a, const fs::path& b) {
  const auto na = sample_dirs(a), nb = sample_dirs(b);
  ASSERT_EQ(na, nb);
  for (const auto& n : na)
    for (const char* f :
         {"point_cloud.npy", "seg_label.npy", "movable_label.npy", "joint_params.json"})
      EXPECT_EQ(slurp(a / n / f), slurp(b / n / f)) << n << "/" << f;
  for (const char* f : {"train.txt", "val.txt", "test.txt"})
    EXPECT_EQ(slurp(a / f), slurp(b / f)) << f;
}

// Removes the scratch folders when the test program ends.
struct Cleanup : ::testing::Environment {
  void TearDown() override { fs::remove_all(kRoot); }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new Cleanup);

}  // namespace

TEST(GmapData, GenerateAllCategoriesDeterministicAndResumable) {
  fs::remove_all(kRoot);
  const fs::path A = kRoot / "A", B = kRoot / "B", C = kRoot / "C";
  const std::string base = "generate --categories all --instances 2 --states 2 --seed 5" + kTiny;
  ASSERT_EQ(run(base + " --ply --threads 2 --out " + A.string()), 0);
  EXPECT_EQ(check_layout(A, 512, true), 8u * 2 * 2);
  ASSERT_EQ(run(base + " --ply --threads 1 --out " + B.string()), 0);
  expect_same_bytes(A, B);
  // Interrupted run: a sample is missing and a half-written one is left as .tmp.
  const std::string victim = "oven_0001_01";
  fs::remove_all(B / victim);
  fs::create_directories(B / (victim + ".tmp"));
  std::ofstream(B / (victim + ".tmp") / "point_cloud.npy") << "partial";
  fs::remove(B / "safe_0000_00" / "cloud.ply");
  const fs::path log = kRoot / "resume.log";
  ASSERT_EQ(
      run("generate --categories all --instances 2 --states 2 --seed 5 --points 512 --width 160 "
          "--height 120 --ply --out " +
              B.string(),
          log),
      0);
  EXPECT_NE(slurp(log).find("already present, resuming"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(B / (victim + ".tmp")));
  EXPECT_TRUE(fs::exists(B / "safe_0000_00" / "cloud.ply"));
  expect_same_bytes(A, B);
  // Another seed: other bytes; a category subset.
  ASSERT_EQ(run("generate --categories microwave,table --instances 3 --states 1 --seed 6" + kTiny +
                " --no-noise --out " + C.string()),
            0);
  EXPECT_EQ(check_layout(C, 512, false), 6u);
  EXPECT_NE(slurp(C / "microwave_0000_00" / "point_cloud.npy"),
            slurp(A / "microwave_0000_00" / "point_cloud.npy"));
}

// Crash safety: gmap-data killed with SIGKILL at seeded random moments leaves only complete
// samples (anything half-written is a .tmp folder, which a resumed run replaces), and the run
// resumed after the kills writes the bytes of an uninterrupted one.
TEST(GmapData, SigkillAtRandomMomentsThenResumeGivesTheSameBytes) {
  const fs::path A = kRoot / "kill_A", K = kRoot / "kill_K";
  fs::remove_all(A);
  fs::remove_all(K);
  const std::string base =
      "generate --categories all --instances 2 --states 2 --seed 9 --threads 2" + kTiny;
  const long long full =
      gmap::test::time_ms([&] { ASSERT_EQ(run(base + " --out " + A.string()), 0); });
  std::mt19937 rng(19);
  // Each resumed run has less left to do, so the kill times are fractions of the uninterrupted
  // run's time from 2% to 60%, drawn until three kills have interrupted a run (at most 12 tries).
  std::uniform_real_distribution<double> fraction(0.02, 0.6);
  int interrupted = 0;
  for (int k = 0; k < 12 && interrupted < 3; ++k) {
    const auto delay = std::chrono::milliseconds(std::max(5LL, (long long)(fraction(rng) * full)));
    interrupted += gmap::test::run_and_kill(
        "\"" + std::string(GMAP_DATA_EXE) + "\" " + base + " --out " + K.string() + " 2>/dev/null",
        delay);
    if (!fs::exists(K)) continue;
    for (const auto& name : sample_dirs(K)) {
      if (name.find(".tmp") != std::string::npos) continue;  // a resumed run replaces it
      SCOPED_TRACE("after kill " + std::to_string(k) + ": " + name);
      EXPECT_TRUE(gmap::io::sample_exists(K, name));
      EXPECT_NO_THROW(gmap::io::read_sample(K / name));  // complete, never half-written
    }
  }
  EXPECT_GE(interrupted, 3) << "the kills came too late to interrupt (run took " << full << " ms)";
  ASSERT_EQ(run(base + " --out " + K.string()), 0);
  for (const auto& name : sample_dirs(K)) EXPECT_EQ(name.find(".tmp"), std::string::npos) << name;
  expect_same_bytes(A, K);
}

TEST(GmapData, RenderEverySharedPartNetMobilityObject) {
  const fs::path shared = fs::path(GMAP_SOURCE_DIR) / ".." / "shared" / "data" / "partnet_mobility";
  if (!fs::exists(shared)) GTEST_SKIP() << "no shared PartNet-Mobility objects at " << shared;
  std::string urdfs;
  std::size_t n = 0;
  for (const auto& e : fs::directory_iterator(shared))
    if (e.is_directory() && fs::exists(e.path() / "mobility.urdf"))
      urdfs += " --urdf " + e.path().string(), ++n;
  ASSERT_EQ(n, 13u);
  const fs::path D = kRoot / "R", log = kRoot / "render.log";
  // 3763's malformed limit is refused (exit status 1) and the batch goes on.
  EXPECT_EQ(run("render" + urdfs + " --states 2 --seed 1" + kTiny + " --out " + D.string(), log),
            1);
  const std::string err = slurp(log);
  EXPECT_NE(err.find("3763"), std::string::npos) << err;
  EXPECT_NE(err.find("upper"), std::string::npos) << err;
  EXPECT_NE(err.find("12 objects loaded, 1 refused"), std::string::npos) << err;
  EXPECT_EQ(check_layout(D, 512, false), 12u * 2);
  EXPECT_TRUE(gmap::io::sample_exists(D, "7128_00"));
  EXPECT_EQ(gmap::io::read_sample(D / "7128_00").instance, "7128");
}

// `args` fails with exit status `rc` and `fragment` on stderr.
void expect_fails(const std::string& args, int rc, const std::string& fragment) {
  SCOPED_TRACE("gmap-data " + args);
  fs::create_directories(kRoot);
  const fs::path log = kRoot / "bad.log";
  EXPECT_EQ(run(args, log), rc) << slurp(log);
  EXPECT_NE(slurp(log).find(fragment), std::string::npos) << slurp(log);
}

TEST(GmapData, BadArgumentsFail) {
  const std::string out = " --out " + (kRoot / "X").string();
  // Command-line syntax: CLI11's messages and exit codes (CLI::ExitCodes: RequiredError 106,
  // ValidationError 105, ExtrasError 109).
  expect_fails("generate --instances 1", 106, "--out is required");
  expect_fails("render" + out, 106, "--urdf is required");
  expect_fails("", 106, "A subcommand is required");
  expect_fails("generate --bogus" + out, 109, "The following argument was not expected: --bogus");
  expect_fails("generate --points 0" + out, 105, "--points: Value 0 not in range 1 to 10000000");
  expect_fails("generate --states 0" + out, 105, "--states: Value 0 not in range 1 to 100000");
  expect_fails("generate --width 7" + out, 105, "--width: Value 7 not in range 8 to 16384");
  expect_fails("render --urdf x --height 16385" + out, 105,
               "--height: Value 16385 not in range 8 to 16384");
  expect_fails("generate --instances 0" + out, 105,
               "--instances: Value 0 not in range 1 to 1000000");
  // Refused before anything is written: exit status 2.
  expect_fails("generate --categories microwave,sofa" + out, 2,
               "gmap-data: [gmap] scene::parse_category: unknown category 'sofa'; use one of "
               "storage_furniture");
  // Camera intrinsics (a non-positive value means the default; an infinite one is refused).
  expect_fails("generate --categories microwave --fx inf" + kTiny + out, 2,
               "gmap-data: [gmap] gmap-data: focal lengths (inf, ");
  expect_fails("generate --categories microwave --cy inf" + kTiny + out, 2,
               "must be positive and the principal point finite");
  EXPECT_FALSE(fs::exists(kRoot / "X"));
  // Any other exception: exit status 2 (here --out is a file, so the folder cannot be made).
  const fs::path file = kRoot / "a_file";
  std::ofstream(file) << "x";
  expect_fails(
      "generate --categories microwave --instances 1 --states 1" + kTiny + " --out " +
          file.string(),
      2, "gmap-data: [gmap] gmap-data: cannot create the folder --out '" + file.string() + "'");
  EXPECT_EQ(slurp(kRoot / "bad.log").rfind("gmap-data: ", 0), 0u) << slurp(kRoot / "bad.log");
  EXPECT_EQ(slurp(file), "x");
}

// A sample or an object that fails is reported, the run goes on, and the exit status is 1.
TEST(GmapData, FailedSamplesAndObjectsExitOne) {
  const std::string one = "generate --categories microwave --instances 1 --states 1" + kTiny;
  // A principal point far outside the image: every ray misses the object from every viewpoint.
  const fs::path D = kRoot / "miss";
  expect_fails(one + " --cx 1e6 --out " + D.string(), 1,
               "gmap-data: microwave_0000_00: no viewpoint saw the object; skipped");
  EXPECT_FALSE(fs::exists(D / "microwave_0000_00"));
  EXPECT_TRUE(fs::exists(D / "train.txt"));  // the splits are still written
  // A sample that exists but is damaged, read back to add its missing cloud.ply.
  const fs::path E = kRoot / "damaged";
  ASSERT_EQ(run(one + " --out " + E.string()), 0);
  std::ofstream(E / "microwave_0000_00" / "joint_params.json", std::ios::trunc) << "{";
  expect_fails(one + " --ply --out " + E.string(), 1,
               "gmap-data: microwave_0000_00: [gmap] read_sample: '" +
                   (E / "microwave_0000_00" / "joint_params.json").string() +
                   "' is not valid JSON");
  EXPECT_FALSE(fs::exists(E / "microwave_0000_00" / "cloud.ply"));
  // render: an object that does not load is refused, and nothing is rendered.
  const fs::path R = kRoot / "refused";
  expect_fails("render --urdf " + (kRoot / "no_such_object" / "mobility.urdf").string() + kTiny +
                   " --out " + R.string(),
               1,
               "gmap-data: refused " + (kRoot / "no_such_object" / "mobility.urdf").string() +
                   ": [gmap] scene::load_partnet_mobility: ");
  EXPECT_NE(slurp(kRoot / "bad.log").find("gmap-data: 0 objects loaded, 1 refused"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(R));
}
