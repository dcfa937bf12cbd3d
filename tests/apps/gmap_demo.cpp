// End-to-end test of `gmap demo`'s refusals: each bad category, command, weights file or output
// folder ends the demo with exit status 1 and a message on stderr that starts with the refusing
// function's prefix and says what to fix (a malformed option: CLI11's message and code); a run
// that plans writes gmap plan's files and the picture with exit status 0 and leaves no temporary;
// a command that cannot be executed safely exits with status 3, writing nothing. The demo's main
// job runs in the ctests demo_gmap* (apps/gmap/CMakeLists.txt).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "gmap/io/detail/json.hpp"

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

// Runs `gmap demo` with `args`; its exit status, stdout and stderr.
DemoRun demo(const std::string& args) {
  fs::create_directories(kRoot);
  const fs::path out = kRoot / "stdout.txt", err = kRoot / "stderr.txt";
  const std::string cmd = std::string("\"") + GMAP_TOOL_EXE + "\" demo " + args + " >\"" +
                          out.string() + "\" 2>\"" + err.string() + "\"";
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
}

// `gmap demo` refuses `args`: exit status rc, stderr starts with `prefix` and holds `fragment`.
void expect_refused(const std::string& args, const std::string& prefix, const std::string& fragment,
                    int rc = 1) {
  SCOPED_TRACE("gmap demo " + args);
  const DemoRun r = demo(args);
  EXPECT_EQ(r.rc, rc) << r.err;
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
  // CLI11's refusals of the command line: its message, a nonzero code other than 1.
  for (const char* args : {"--seed", "--bogus"}) {
    const DemoRun r = demo(args);
    EXPECT_NE(r.rc, 0) << args;
    EXPECT_NE(r.rc, 1) << args;
    EXPECT_NE(r.err.find(args), std::string::npos) << r.err;
  }
  // --seed and --points take the whole argument as an integer (std::stoul/std::stol once
  // printed "stoul", took "12x" as 12 and "-1" as 2^64 - 1; CLI11's own conversion takes "-1"
  // for an unsigned option and saturates out-of-range values, so the tool parses them itself).
  const std::string prefix = "[gmap] gmap: ";
  expect_refused("--seed abc", prefix,
                 "--seed 'abc' is not a non-negative integer; pass e.g. --seed 7");
  expect_refused("--seed -1", prefix, "--seed '-1' is not a non-negative integer");
  expect_refused("--seed 99999999999999999999999", prefix,
                 "--seed '99999999999999999999999' is out of range for a non-negative integer");
  expect_refused("--points 12x", prefix,
                 "--points '12x' is not an integer; pass e.g. --points 8192");
  expect_refused("--points ''", prefix, "--points '' is not an integer");
  expect_refused("--points 99999999999999999999999", prefix,
                 "--points '99999999999999999999999' is out of range for an integer");
}

TEST(GmapDemo, BadCategoryCommandPointsOrWeightsAreRefused) {
  expect_refused("--category sofa", "[gmap] scene::parse_category: ",
                 "unknown category 'sofa'; use one of storage_furniture");
  expect_refused(kFast + " --command dance", "[gmap] Command::parse: ", "cannot parse \"dance\"");
  expect_refused("--ground-truth --points 0",
                 "[gmap] scene::sample_point_cloud: ", "N = 0; ask for at least one point");
  const fs::path missing = kRoot / "missing.safetensors";
  expect_refused("--points 1024 --weights " + missing.string(), "[gmap] gmap demo: ",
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
  // 0: a collision-free plan, written as gmap plan's files and the picture, no temporary left.
  const fs::path ok = kRoot / "ok";
  DemoRun r = demo(kFast + " --out " + ok.string());
  ASSERT_EQ(r.rc, 0) << r.out << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  for (const char* f : {"plan.json", "perception.json", "labels.npy", "labels.ply"})
    EXPECT_TRUE(fs::exists(ok / f)) << f;
  EXPECT_EQ(fs::exists(ok / "picture.png"), bool(GMAP_TOOL_HAS_STB));  // stb draws it
  EXPECT_EQ(slurp(ok / "plan.csv").rfind("t,phase,state,x,y,z,qx,qy,qz,qw,gripper\n", 0), 0u);
  for (const auto& e : fs::directory_iterator(ok))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
  // --json: one JSON object on stdout (the text on stderr) holding plan.json.
  const fs::path js = kRoot / "json";
  r = demo(kFast + " --json --out " + js.string());
  ASSERT_EQ(r.rc, 0) << r.out << r.err;
  const auto report = gmap::detail::json::parse(r.out);
  EXPECT_EQ(report.find("perception")->text, "ground truth");
  EXPECT_TRUE(report.find("vs_ground_truth")->is_null());
  EXPECT_EQ(report.find("plan")->find("waypoints")->array.size(),
            gmap::detail::json::parse(slurp(ok / "plan.json")).find("waypoints")->array.size());
  EXPECT_NE(r.err.find("[4] command"), std::string::npos) << r.err;
  // --no-picture: the same files but the picture.
  const fs::path plain = kRoot / "plain";
  r = demo(kFast + " --no-picture --out " + plain.string());
  ASSERT_EQ(r.rc, 0) << r.out << r.err;
  EXPECT_EQ(slurp(plain / "plan.csv"), slurp(ok / "plan.csv"));
  EXPECT_FALSE(fs::exists(plain / "picture.png"));
  // 3: no collision-free contact. Found by trying categories and seeds with the ground truth:
  // closing microwave 3's door (ajar at s = 0.1) leaves no candidate whose approach is free at
  // 1024 points. It depends on the renderer and the contact search; if they change, find another
  // case (with --points 2048 the same command plans).
  const fs::path blocked = kRoot / "blocked";
  r = demo(kFast + " --category microwave --seed 3 --command \"close the door to 0%\" --out " +
           blocked.string());
  EXPECT_EQ(r.rc, 3) << r.out << r.err;
  EXPECT_NE(r.out.find("no collision-free contact: the command cannot be executed safely"),
            std::string::npos)
      << r.out;
  EXPECT_FALSE(fs::exists(blocked));
}

TEST(GmapDemo, UnwritableOutputIsAClearError) {
  // --out is a file: the folder cannot be created (it once escaped as std::filesystem's
  // "filesystem error: cannot create directories", without the tool's prefix).
  const fs::path file = kRoot / "a_file";
  fs::create_directories(kRoot);
  std::ofstream(file) << "x";
  expect_refused(kFast + " --out " + file.string(),
                 "[gmap] gmap: ", "cannot create the folder --out '" + file.string() + "'");
  // The plan's name is taken by a folder: the rename fails (it once escaped as an uncaught-looking
  // std::filesystem::filesystem_error), the folder stays and no temporary is left.
  const fs::path taken = kRoot / "taken";
  fs::create_directories(taken / "plan.csv" / "x");
  expect_refused(kFast + " --out " + taken.string(),
                 "[gmap] gmap plan: ", (taken / "plan.csv").string());
  EXPECT_TRUE(fs::exists(taken / "plan.csv" / "x"));
  for (const auto& e : fs::directory_iterator(taken))
    EXPECT_EQ(e.path().string().find(".tmp"), std::string::npos) << e.path();
}
