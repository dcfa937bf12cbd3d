// End-to-end test of gmap-demo's refusals: each bad option, category, command, weights file or
// output folder ends the demo with exit status 1 and a message on stderr that starts with the
// tool's prefix (or the refusing function's) and says what to fix; a run that plans writes its
// files with exit status 0 and leaves no temporary; a command that cannot be executed safely
// exits with status 2. The demo's main job runs in the ctests demo_gmap* (apps/demo).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;

namespace {

const fs::path kRoot =
    fs::temp_directory_path() / ("gmap_test_gmap_demo_" + std::to_string(::getpid()));

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

struct DemoRun {
  int rc = -1;
  std::string out, err;
};

// Runs gmap-demo with `args`; its exit status, stdout and stderr.
DemoRun demo(const std::string& args) {
  fs::create_directories(kRoot);
  const fs::path out = kRoot / "stdout.txt", err = kRoot / "stderr.txt";
  const std::string cmd = std::string("\"") + GMAP_DEMO_EXE + "\" " + args + " >\"" + out.string() +
                          "\" 2>\"" + err.string() + "\"";
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
}

// gmap-demo refuses `args`: exit status 1, stderr starts with `prefix` and holds `fragment`.
void expect_refused(const std::string& args, const std::string& prefix,
                    const std::string& fragment) {
  SCOPED_TRACE("gmap-demo " + args);
  const DemoRun r = demo(args);
  EXPECT_EQ(r.rc, 1) << r.err;
  EXPECT_EQ(r.err.rfind(prefix, 0), 0u) << r.err;
  EXPECT_NE(r.err.find(fragment), std::string::npos) << r.err;
}

// The ground-truth perception on a small cloud: no network, a run takes about 0.1 s.
const std::string kFast = "--ground-truth --points 1024";

struct Cleanup : ::testing::Environment {
  void TearDown() override { fs::remove_all(kRoot); }
};
const auto* const kCleanup = ::testing::AddGlobalTestEnvironment(new Cleanup);

}  // namespace

TEST(GmapDemo, BadOptionsAreRefusedWithTheirFix) {
  const std::string demo_prefix = "[gmap] gmap-demo: ";
  expect_refused("--seed", demo_prefix, "--seed needs a value");
  expect_refused("--ground-truth --command", demo_prefix, "--command needs a value");
  expect_refused("--bogus", demo_prefix, "unknown option '--bogus'; see --help");
  // --seed and --points take the whole argument as an integer (std::stoul/std::stol once
  // printed "stoul", took "12x" as 12 and "-1" as 2^64 - 1).
  expect_refused("--seed abc", demo_prefix,
                 "--seed 'abc' is not a non-negative integer; pass e.g. --seed 7");
  expect_refused("--seed -1", demo_prefix, "--seed '-1' is not a non-negative integer");
  expect_refused("--seed 99999999999999999999999", demo_prefix,
                 "--seed '99999999999999999999999' is out of range for a non-negative integer");
  expect_refused("--points 12x", demo_prefix,
                 "--points '12x' is not an integer; pass e.g. --points 8192");
  expect_refused("--points ''", demo_prefix, "--points '' is not an integer");
  expect_refused("--points 99999999999999999999999", demo_prefix,
                 "--points '99999999999999999999999' is out of range for an integer");
}

TEST(GmapDemo, BadCategoryCommandPointsOrWeightsAreRefused) {
  expect_refused("--category sofa", "[gmap] scene::parse_category: ",
                 "unknown category 'sofa'; use one of storage_furniture");
  expect_refused(kFast + " --command dance", "[gmap] Command::parse: ", "cannot parse \"dance\"");
  expect_refused("--ground-truth --points 0",
                 "[gmap] scene::sample_point_cloud: ", "N = 0; ask for at least one point");
  const fs::path missing = kRoot / "missing.safetensors";
  expect_refused("--points 1024 --weights " + missing.string(), "[gmap] gmap-demo: ",
                 "no weights at '" + missing.string() +
                     "'; pass --weights FILE (gmap-train export) or --ground-truth");
  // A file that is not a safetensors file: read_safetensors's message.
  const fs::path text = kRoot / "weights.txt";
  fs::create_directories(kRoot);
  std::ofstream(text) << "not weights\n";
  expect_refused("--points 1024 --weights " + text.string(),
                 "[gmap] read_safetensors: ", text.string());
}

TEST(GmapDemo, ExitCodes) {
  // 0: a collision-free plan, written as the PLY and the CSV, no temporary left.
  const fs::path ok = kRoot / "ok";
  DemoRun r = demo(kFast + " --out " + ok.string());
  ASSERT_EQ(r.rc, 0) << r.out << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  EXPECT_TRUE(fs::exists(ok / "gmap_demo.ply"));
  EXPECT_EQ(slurp(ok / "gmap_demo_plan.csv").rfind("t,phase,s,x,y,z,qw,qx,qy,qz\n", 0), 0u);
  EXPECT_FALSE(fs::exists(ok / "gmap_demo_plan.csv.tmp"));
  // 2: no collision-free contact. Found by trying categories and seeds with the ground truth:
  // closing microwave 3's door (ajar at s = 0.1) leaves no candidate whose approach is free at
  // 1024 points. It depends on the renderer and the contact search; if they change, find another
  // case (with --points 2048 the same command plans).
  const fs::path blocked = kRoot / "blocked";
  r = demo(kFast + " --category microwave --seed 3 --command \"close the door to 0%\" --out " +
           blocked.string());
  EXPECT_EQ(r.rc, 2) << r.out << r.err;
  EXPECT_NE(r.out.find("no collision-free contact: the command cannot be executed safely"),
            std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(blocked / "gmap_demo_plan.csv"));
}

TEST(GmapDemo, UnwritableOutputIsAClearError) {
  // --out is a file: the folder cannot be created (it once escaped as std::filesystem's
  // "filesystem error: cannot create directories", without the tool's prefix).
  const fs::path file = kRoot / "a_file";
  fs::create_directories(kRoot);
  std::ofstream(file) << "x";
  expect_refused(kFast + " --out " + file.string(),
                 "[gmap] gmap-demo: ", "cannot create " + file.string() + " (");
  // The plan's name is taken by a folder: the rename fails (it once escaped as an uncaught-looking
  // std::filesystem::filesystem_error) and the temporary is removed.
  const fs::path taken = kRoot / "taken";
  fs::create_directories(taken / "gmap_demo_plan.csv" / "x");
  expect_refused(kFast + " --out " + taken.string(), "[gmap] gmap-demo: ",
                 "cannot rename " + (taken / "gmap_demo_plan.csv.tmp").string() + " onto " +
                     (taken / "gmap_demo_plan.csv").string() + " (");
  EXPECT_FALSE(fs::exists(taken / "gmap_demo_plan.csv.tmp"));
  EXPECT_TRUE(fs::exists(taken / "gmap_demo_plan.csv" / "x"));
  // The temporary's name is taken by a folder: the CSV cannot be written.
  const fs::path tmp_taken = kRoot / "tmp_taken";
  fs::create_directories(tmp_taken / "gmap_demo_plan.csv.tmp" / "x");
  expect_refused(
      kFast + " --out " + tmp_taken.string(), "[gmap] gmap-demo: ",
      "cannot write " + (tmp_taken / "gmap_demo_plan.csv.tmp").string() + "; check --out");
  EXPECT_FALSE(fs::exists(tmp_taken / "gmap_demo_plan.csv"));
}
