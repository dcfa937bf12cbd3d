// End-to-end test of the gmap-train tool on a micro network and 8 generated samples (gmap-data):
// `seg` trains (log.csv rows, the loss falls), a run stopped at step 4 and resumed to 8 gives the
// bytes of an uninterrupted run (whatever the thread count), `export` turns a checkpoint into a
// weights file that Gmap::from_file loads with the run's weights (exactly in F32, to F16 rounding
// in F16), `eval` writes both reports, and bad input (a sample without its cloud, a truncated
// label file, a checkpoint of another config, a folder that cannot be written, files that are not
// checkpoints) fails with a message and leaves no partial file; `pretrain` on shapes of every
// format writes weights that `seg --init` loads (and refuses at another width).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "apps/kill.hpp"
#include "gmap/io/npy.hpp"
#include "gmap/io/safetensors.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/training_state.hpp"
#include "model/model_check.hpp"

namespace fs = std::filesystem;

namespace {

const fs::path kRoot =
    fs::temp_directory_path() / ("gmap_test_gmap_train_" + std::to_string(::getpid()));
const fs::path kData = kRoot / "ds";

// The micro network of the model tests at 256 points: a training step takes milliseconds.
gmap::model::Config micro() {
  gmap::model::Config c = gmap::test_model::micro_config();
  c.points = 256;
  c.scales = {{32, 16, 16}, {16, 8, 16}, {8, 4, 16}};
  return c;
}
gmap::model::Config micro_other() {
  gmap::model::Config c = micro();
  c.head_hidden = 16;
  return c;
}

// Runs `env exe args` with stdout discarded and stderr in `log`; returns the exit status.
int run(const std::string& exe, const std::string& args, const fs::path& log,
        const std::string& env = "GMAP_NUM_THREADS=2") {
  const std::string cmd =
      env + " \"" + exe + "\" " + args + " >/dev/null 2>\"" + log.string() + "\"";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}
int train(const std::string& args, const fs::path& log,
          const std::string& env = "GMAP_NUM_THREADS=2") {
  return run(GMAP_TRAIN_EXE, args, log, env);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// The common arguments of a micro run on the test dataset.
std::string seg_args(const fs::path& out, int steps, const gmap::model::Config& c = micro(),
                     const fs::path& data = kData) {
  return "seg --data " + data.string() + " --split all --config \"" + c.to_string() +
         "\" --steps " + std::to_string(steps) +
         " --warmup 2 --batch 4 --lr 3e-3 --seed 7 --checkpoint-every 2 --quiet --out " +
         out.string();
}

// log.csv as rows of numbers (the header checked, every row as wide as it).
constexpr const char* kSegHeader =
    "step,lr,loss,movable,part,offset,type,orientation,position,state,range,grad_norm,"
    "samples_per_s";
std::vector<std::vector<double>> read_log(const fs::path& p,
                                          const std::string& header = kSegHeader) {
  std::istringstream in(slurp(p));
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, header);
  const auto columns = std::size_t(std::count(header.begin(), header.end(), ',') + 1);
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::vector<double> r;
    std::istringstream cells(line);
    std::string cell;
    while (std::getline(cells, cell, ',')) r.push_back(std::stod(cell));
    EXPECT_EQ(r.size(), columns) << line;
    rows.push_back(r);
  }
  return rows;
}

// Two runs of `steps` steps ended with the same bytes, and their logs hold every step once with
// the same values in every column but the last (samples_per_s, a timing).
void expect_same_run(const fs::path& a, const fs::path& b, std::size_t steps) {
  EXPECT_EQ(slurp(a / "model.safetensors"), slurp(b / "model.safetensors"));
  EXPECT_EQ(slurp(a / "checkpoint.safetensors"), slurp(b / "checkpoint.safetensors"));
  const auto la = read_log(a / "log.csv"), lb = read_log(b / "log.csv");
  ASSERT_EQ(la.size(), steps);
  ASSERT_EQ(lb.size(), steps);
  for (std::size_t i = 0; i < la.size(); ++i)
    for (std::size_t c = 0; c + 1 < la[i].size(); ++c)
      EXPECT_EQ(la[i][c], lb[i][c]) << "step " << i + 1 << " column " << c;
}

// Names of temporary files (".tmp" anywhere in the name) under `dir`.
std::vector<std::string> temporaries(const fs::path& dir) {
  std::vector<std::string> v;
  if (!fs::is_directory(dir)) return v;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().filename().string().find(".tmp") != std::string::npos)
      v.push_back(e.path().string());
  return v;
}

std::string train_run(const fs::path& ckpt) {
  gmap::io::Metadata meta;
  gmap::io::read_safetensors(ckpt, &meta);
  return meta["train.run"];
}

// `exe args` fails with exit status 1 and a stderr that starts with `prefix` and holds `fragment`.
void expect_refused(const std::string& exe, const std::string& args, const std::string& prefix,
                    const std::string& fragment) {
  SCOPED_TRACE(args);
  const fs::path log = kRoot / "refused.log";
  EXPECT_EQ(run(exe, args, log), 1) << slurp(log);
  const std::string err = slurp(log);
  EXPECT_EQ(err.rfind(prefix, 0), 0u) << err;
  EXPECT_NE(err.find(fragment), std::string::npos) << err;
}

// A copy of the checkpoint `from` at `to` with the metadata `key` set to `value` (or removed when
// `value` is empty).
void rewrite_metadata(const fs::path& from, const fs::path& to, const std::string& key,
                      const std::string& value) {
  gmap::io::Metadata meta;
  const auto t = gmap::io::read_safetensors(from, &meta);
  if (value.empty())
    meta.erase(key);
  else
    meta[key] = value;
  fs::create_directories(to.parent_path());
  gmap::io::write_safetensors(to, t, meta);
}

class GmapTrain : public ::testing::Test {
 protected:
  // 2 categories × 2 instances × 2 states of 256 points, made once.
  static void SetUpTestSuite() {
    fs::remove_all(kRoot);
    fs::create_directories(kRoot);
    const int rc = run(GMAP_DATA_EXE,
                       "generate --categories microwave,storage_furniture --instances 2 --states 2 "
                       "--points 256 --width 160 --height 120 --seed 3 --quiet --out " +
                           kData.string(),
                       kRoot / "generate.log", "");
    ASSERT_EQ(rc, 0) << slurp(kRoot / "generate.log");
  }
  static void TearDownTestSuite() { fs::remove_all(kRoot); }
  void SetUp() override { ASSERT_TRUE(fs::exists(kData / "train.txt")); }
};

}  // namespace

TEST_F(GmapTrain, SegTrainsAndTheLossFalls) {
  const fs::path out = kRoot / "seg", log = kRoot / "seg.log";
  // No augmentation and a short warm-up: with the default warm-up (50 steps) 12 steps never reach
  // the peak learning rate.
  ASSERT_EQ(train(seg_args(out, 12) + " --no-augment", log), 0) << slurp(log);
  for (const char* f : {"checkpoint.safetensors", "model.safetensors", "log.csv"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  EXPECT_TRUE(temporaries(out).empty());
  const auto rows = read_log(out / "log.csv");
  ASSERT_EQ(rows.size(), 12u);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i][0], double(i + 1));
    for (double x : rows[i]) EXPECT_TRUE(std::isfinite(x)) << "row " << i + 1;
  }
  const double first = (rows[0][2] + rows[1][2] + rows[2][2]) / 3;
  const double last = (rows[9][2] + rows[10][2] + rows[11][2]) / 3;
  EXPECT_LT(last, first) << "mean loss of steps 1-3 " << first << ", of steps 10-12 " << last;
  const auto m = gmap::model::Gmap<float>::from_file(out / "model.safetensors");
  EXPECT_EQ(m.config(), micro());
}

TEST_F(GmapTrain, ResumedRunMatchesAnUninterruptedOne) {
  // With augmentation (the default): it too is a function of (seed, step).
  const fs::path A = kRoot / "A", B = kRoot / "B", C = kRoot / "C", log = kRoot / "resume.log";
  ASSERT_EQ(train(seg_args(A, 8), log), 0) << slurp(log);
  ASSERT_EQ(train(seg_args(B, 8) + " --stop-at 4", log), 0) << slurp(log);
  EXPECT_EQ(read_log(B / "log.csv").size(), 4u);
  {
    gmap::io::Metadata meta;
    gmap::io::read_safetensors(B / "checkpoint.safetensors", &meta);
    EXPECT_EQ(meta["train.step"], "4");
  }
  // The same folder without --resume is refused (it would overwrite the run).
  EXPECT_NE(train(seg_args(B, 8), log), 0);
  EXPECT_NE(slurp(log).find("--resume"), std::string::npos) << slurp(log);
  ASSERT_EQ(train(seg_args(B, 8) + " --resume", log), 0) << slurp(log);
  EXPECT_NE(slurp(log).find("resumed at step 4"), std::string::npos) << slurp(log);
  // The resumed log has every step once, with the uninterrupted run's values (but the timing).
  expect_same_run(A, B, 8);
  // One thread instead of two: the same bytes. (On AVX-512 hosts GELU's rows split per thread
  // once sent different elements through Eigen's packet and scalar erf, which this caught.)
  ASSERT_EQ(train(seg_args(C, 8), log, "GMAP_NUM_THREADS=1"), 0) << slurp(log);
  EXPECT_EQ(slurp(A / "model.safetensors"), slurp(C / "model.safetensors"));
}

// Crash safety: gmap-train killed with SIGKILL at seeded random moments leaves a checkpoint that
// is either absent or complete (written then renamed) and a log whose rows a resume keeps; the
// run resumed after the kills ends with the bytes and log values of an uninterrupted one.
TEST_F(GmapTrain, SigkillAtRandomMomentsThenResumeGivesTheSameBytes) {
  const fs::path A = kRoot / "kill_A", K = kRoot / "kill_K", log = kRoot / "kill.log";
  const std::string args_a = seg_args(A, 12), args_k = seg_args(K, 12);
  long long full = 0;
  full = gmap::test::time_ms([&] { ASSERT_EQ(train(args_a, log), 0) << slurp(log); });
  std::mt19937 rng(23);
  // Each resumed run has less left to do, so the kill times are fractions of the uninterrupted
  // run's time from 2% to 60%, drawn until three kills have interrupted a run (at most 12 tries).
  std::uniform_real_distribution<double> fraction(0.02, 0.6);
  int interrupted = 0;
  for (int k = 0; k < 12 && interrupted < 3; ++k) {
    const auto delay = std::chrono::milliseconds(std::max(5LL, (long long)(fraction(rng) * full)));
    interrupted +=
        gmap::test::run_and_kill("env GMAP_NUM_THREADS=2 \"" + std::string(GMAP_TRAIN_EXE) + "\" " +
                                     args_k + " --resume >/dev/null 2>&1",
                                 delay);
    SCOPED_TRACE("after kill " + std::to_string(k));
    if (fs::exists(K / "checkpoint.safetensors")) {
      gmap::io::Metadata meta;
      EXPECT_NO_THROW(gmap::io::read_safetensors(K / "checkpoint.safetensors", &meta));
    }
  }
  EXPECT_GE(interrupted, 3) << "the kills came too late to interrupt (run took " << full << " ms)";
  ASSERT_EQ(train(args_k + " --resume", log), 0) << slurp(log);
  expect_same_run(A, K, 12);
}

TEST_F(GmapTrain, ExportLoadsWithTheRunsWeights) {
  const fs::path R = kRoot / "E", log = kRoot / "export.log";
  ASSERT_EQ(train(seg_args(R, 6), log), 0) << slurp(log);
  const fs::path w32 = kRoot / "E32.safetensors", w16 = kRoot / "out" / "E16.safetensors";
  const std::string ckpt = (R / "checkpoint.safetensors").string();
  ASSERT_EQ(run(GMAP_TRAIN_EXE, "export --checkpoint " + ckpt + " --out " + w32.string(), log), 0)
      << slurp(log);
  ASSERT_EQ(run(GMAP_TRAIN_EXE,
                "export --checkpoint " + ckpt + " --out " + w16.string() + " --dtype f16", log),
            0)
      << slurp(log);
  EXPECT_TRUE(temporaries(kRoot / "out").empty());
  const gmap::io::TensorMap truth = gmap::io::read_safetensors(R / "model.safetensors");
  for (const auto& [path, f16] : {std::pair{w32, false}, std::pair{w16, true}}) {
    SCOPED_TRACE(path.string());
    gmap::io::Metadata meta;
    gmap::io::read_safetensors(path, &meta);
    EXPECT_EQ(meta["train.step"], "6");
    EXPECT_EQ(meta["train.run"], train_run(R / "checkpoint.safetensors"));
    EXPECT_EQ(meta["gmap.config"], micro().to_string());
    auto net = gmap::model::Gmap<float>::from_file(path);
    EXPECT_EQ(net.config(), micro());
    const gmap::io::TensorMap got = net.state_dict();
    ASSERT_EQ(got.size(), truth.size());
    for (const auto& [name, t] : truth) {
      ASSERT_TRUE(got.count(name)) << name;
      const auto& g = got.at(name);
      EXPECT_EQ(g.shape, t.shape) << name;
      ASSERT_EQ(g.values.size(), t.values.size()) << name;
      std::size_t bad = 0;
      for (std::size_t i = 0; i < t.values.size(); ++i) {
        const double a = g.values[i], b = t.values[i];
        // F16 rounds to nearest: within half an ulp, 2^-11 relative (2^-25 absolute for the
        // subnormals below 2^-14).
        const bool ok =
            f16 ? std::abs(a - b) <= std::ldexp(std::abs(b), -11) + std::ldexp(1.0, -25) : a == b;
        if (!ok && bad++ < 3) ADD_FAILURE() << name << "[" << i << "]: " << a << " vs " << b;
      }
      EXPECT_EQ(bad, 0u) << name;
    }
  }
  // F32 writes exactly what the run's own model.safetensors holds (same tensors and metadata).
  EXPECT_EQ(slurp(w32), slurp(R / "model.safetensors"));
  EXPECT_LT(fs::file_size(w16), fs::file_size(w32));
}

TEST_F(GmapTrain, EvalWritesBothReports) {
  const fs::path R = kRoot / "V", log = kRoot / "eval.log", rep = kRoot / "reports" / "REPORT";
  ASSERT_EQ(train(seg_args(R, 4), log), 0) << slurp(log);
  ASSERT_EQ(run(GMAP_TRAIN_EXE,
                "eval --weights " + (R / "model.safetensors").string() + " --data " +
                    kData.string() + " --split all --title Micro --out " + rep.string(),
                log),
            0)
      << slurp(log);
  const std::string md = slurp(rep.string() + ".md"), csv = slurp(rep.string() + ".csv");
  EXPECT_EQ(md.rfind("# Micro\n", 0), 0u) << md;
  EXPECT_NE(md.find("| set | samples | mIoU % | rev. ori ° | rev. pos | rev. state ° | "
                    "pris. ori ° | pris. state | type acc % | afford acc % | afford top-1 % | "
                    "plan success % |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("(training step 4)"), std::string::npos) << md;
  EXPECT_NE(md.find("\n| all | 8 | "), std::string::npos) << md;
  EXPECT_EQ(csv.rfind("set,samples,miou,rev_ori_deg,rev_pos,rev_state_deg,pris_ori_deg,pris_state,"
                      "type_acc,afford_acc,afford_top1,plan_success\nall,8,",
                      0),
            0u)
      << csv;
  EXPECT_NE(csv.find("\nMicrowave,4,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\nStorageFurniture,4,"), std::string::npos) << csv;
  // The affordance columns: percentages, the top-1 and base rates of labelled contacts.
  {
    std::istringstream rows(csv);
    std::string line, cell;
    std::getline(rows, line);
    std::getline(rows, line);
    std::vector<double> v;
    std::istringstream cells(line);
    std::getline(cells, cell, ',');
    while (std::getline(cells, cell, ',')) v.push_back(std::stod(cell));
    ASSERT_EQ(v.size(), 11u) << line;
    for (int k : {8, 9, 10}) {
      EXPECT_GE(v[std::size_t(k)], 0.0) << line;
      EXPECT_LE(v[std::size_t(k)], 100.0) << line;
    }
  }
  EXPECT_TRUE(temporaries(kRoot / "reports").empty());
  // --categories that match no sample: refused, no report (it once wrote a table of 0 samples).
  expect_refused(GMAP_TRAIN_EXE,
                 "eval --weights " + (R / "model.safetensors").string() + " --data " +
                     kData.string() + " --split all --categories Sofa --out " +
                     (kRoot / "reports" / "NONE").string(),
                 "gmap-train eval: ",
                 "no sample of --categories Sofa; the data has Microwave,StorageFurniture");
  EXPECT_FALSE(fs::exists(kRoot / "reports" / "NONE.md"));
}

TEST_F(GmapTrain, BadDataFailsAndLeavesNoRunFolder) {
  const fs::path log = kRoot / "bad.log";
  // A listed sample without its point cloud: refused before anything is written.
  const fs::path D1 = kRoot / "no_cloud", R1 = kRoot / "R1";
  fs::copy(kData, D1, fs::copy_options::recursive);
  fs::remove(D1 / "microwave_0001_00" / "point_cloud.npy");
  EXPECT_EQ(train(seg_args(R1, 8, micro(), D1), log), 1);
  EXPECT_NE(slurp(log).find("microwave_0001_00"), std::string::npos) << slurp(log);
  EXPECT_NE(slurp(log).find("point_cloud.npy"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(R1));
  // A truncated label file: found when the loader reads it (two epochs read every sample), and
  // the run folder made for it is removed (no checkpoint was written yet).
  const fs::path D2 = kRoot / "bad_labels", R2 = kRoot / "R2";
  fs::copy(kData, D2, fs::copy_options::recursive);
  const fs::path labels = D2 / "storage_furniture_0000_01" / "seg_label.npy";
  const std::string bytes = slurp(labels);
  std::ofstream(labels, std::ios::binary | std::ios::trunc) << bytes.substr(0, 100);
  const std::string args2 = "seg --data " + D2.string() + " --split all --config \"" +
                            micro().to_string() + "\" --steps 8 --batch 2 --quiet --out " +
                            R2.string();
  EXPECT_EQ(train(args2, log), 1);
  EXPECT_NE(slurp(log).find("storage_furniture_0000_01"), std::string::npos) << slurp(log);
  EXPECT_NE(slurp(log).find("seg_label.npy"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(R2));
  // eval of that dataset: the same message, no report.
  const fs::path R = kRoot / "W";
  ASSERT_EQ(train(seg_args(R, 2), log), 0) << slurp(log);
  EXPECT_EQ(run(GMAP_TRAIN_EXE,
                "eval --weights " + (R / "model.safetensors").string() + " --data " + D2.string() +
                    " --split all --out " + (kRoot / "bad_report" / "REPORT").string(),
                log),
            1);
  EXPECT_NE(slurp(log).find("seg_label.npy"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(kRoot / "bad_report" / "REPORT.md"));
  EXPECT_FALSE(fs::exists(kRoot / "bad_report" / "REPORT.csv"));
  EXPECT_TRUE(temporaries(kRoot / "bad_report").empty());
}

TEST_F(GmapTrain, ResumeWithAnotherConfigIsRefused) {
  const fs::path R = kRoot / "X", log = kRoot / "other.log";
  ASSERT_EQ(train(seg_args(R, 8) + " --stop-at 4", log), 0) << slurp(log);
  const std::string ckpt = slurp(R / "checkpoint.safetensors"), csv = slurp(R / "log.csv");
  EXPECT_EQ(train(seg_args(R, 8, micro_other()) + " --resume", log), 1);
  EXPECT_NE(slurp(log).find("belongs to another run"), std::string::npos) << slurp(log);
  EXPECT_NE(slurp(log).find("head_hidden=8"), std::string::npos) << slurp(log);
  // Nothing of the run changed.
  EXPECT_EQ(slurp(R / "checkpoint.safetensors"), ckpt);
  EXPECT_EQ(slurp(R / "log.csv"), csv);
  EXPECT_TRUE(temporaries(R).empty());
  // A checkpoint without train.run (as save_training_state writes it), and one whose train.step
  // is damaged: both refused before the log is touched.
  const fs::path Q = kRoot / "X_bare", S = kRoot / "X_step";
  rewrite_metadata(R / "checkpoint.safetensors", Q / "checkpoint.safetensors", "train.run", "");
  expect_refused(GMAP_TRAIN_EXE, seg_args(Q, 8) + " --resume", "gmap-train: ",
                 (Q / "checkpoint.safetensors").string() +
                     " has no train.run metadata (not a gmap-train checkpoint); use another --out");
  rewrite_metadata(R / "checkpoint.safetensors", S / "checkpoint.safetensors", "train.step", "4x");
  expect_refused(GMAP_TRAIN_EXE, seg_args(S, 8) + " --resume", "gmap-train: ",
                 (S / "checkpoint.safetensors").string() +
                     ": train.step '4x' is not a step; the checkpoint is damaged");
  EXPECT_FALSE(fs::exists(Q / "log.csv"));
  EXPECT_FALSE(fs::exists(S / "log.csv"));
}

TEST_F(GmapTrain, UnwritableOutputFailsWithoutPartialFiles) {
  const fs::path log = kRoot / "unwritable.log";
  const fs::path R = kRoot / "U";
  ASSERT_EQ(train(seg_args(R, 2), log), 0) << slurp(log);
  // A read-only folder; root ignores permissions, so there a folder under /proc (where nothing
  // can be created) stands in for it.
  fs::path dir = kRoot / "read_only";
  const bool root = ::geteuid() == 0;
  if (root) {
    dir = "/proc";
  } else {
    fs::create_directories(dir);
    ASSERT_EQ(::chmod(dir.c_str(), 0555), 0);
  }
  const std::string tag = "gmap_no_such_dir_" + std::to_string(::getpid());
  auto leftovers = [&] {
    std::vector<std::string> v;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.path().filename().string().rfind("gmap_", 0) == 0) v.push_back(e.path().string());
    return v;
  };
  const fs::path run_out = dir / tag;
  EXPECT_EQ(train(seg_args(run_out, 2), log), 1);
  EXPECT_NE(slurp(log).find("pass a writable --out"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(run_out));
  const fs::path w = dir / (tag + ".safetensors");
  EXPECT_EQ(
      run(GMAP_TRAIN_EXE,
          "export --checkpoint " + (R / "checkpoint.safetensors").string() + " --out " + w.string(),
          log),
      1);
  EXPECT_EQ(slurp(log).rfind("gmap-train export:", 0), 0u) << slurp(log);
  EXPECT_NE(slurp(log).find("pass a writable --out"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(w));
  EXPECT_EQ(run(GMAP_TRAIN_EXE,
                "eval --weights " + (R / "model.safetensors").string() + " --data " +
                    kData.string() + " --split all --out " + (dir / tag).string(),
                log),
            1);
  EXPECT_NE(slurp(log).find("pass a writable --out"), std::string::npos) << slurp(log);
  EXPECT_TRUE(leftovers().empty());  // no folder, no weights, no .tmp of either
  if (!root) ::chmod(dir.c_str(), 0755);
  // Outputs under a file, or whose names are taken by folders (these fail for root too).
  const std::string T = GMAP_TRAIN_EXE;
  const fs::path file = kRoot / "a_file", taken = kRoot / "taken";
  std::ofstream(file) << "x";
  const std::string eval = "eval --weights " + (R / "model.safetensors").string() + " --data " +
                           kData.string() + " --split all --out ";
  expect_refused(T, eval + (file / "REPORT").string(),
                 "gmap-train eval: ", "cannot create " + file.string() + " (");
  fs::create_directories(taken / "REPORT.md" / "x");
  expect_refused(T, eval + (taken / "REPORT").string(), "gmap-train eval: ",
                 "cannot rename the reports onto " + (taken / "REPORT").string() + ".{md,csv} (");
  EXPECT_FALSE(fs::exists(taken / "REPORT.csv"));
  EXPECT_TRUE(temporaries(taken).empty());
  expect_refused(T,
                 "export --checkpoint " + (R / "checkpoint.safetensors").string() + " --out " +
                     (file / "sub" / "w.safetensors").string(),
                 "gmap-train export: ", "cannot create " + (file / "sub").string() + " (");
  // log.csv: its temporary's name, or its own, taken by a folder. Nothing is left but the folders.
  const fs::path L1 = kRoot / "log_tmp_taken", L2 = kRoot / "log_taken";
  fs::create_directories(L1 / "log.csv.tmp" / "x");
  expect_refused(T, seg_args(L1, 2), "gmap-train: ",
                 "cannot write " + (L1 / "log.csv.tmp").string() + "; pass a writable --out");
  EXPECT_FALSE(fs::exists(L1 / "checkpoint.safetensors"));
  fs::remove_all(L1);  // its .tmp folder would count as a leftover in the later tests
  fs::create_directories(L2 / "log.csv" / "x");
  expect_refused(T, seg_args(L2, 2), "gmap-train: ",
                 "cannot rename " + (L2 / "log.csv.tmp").string() + " onto " +
                     (L2 / "log.csv").string() + " (");
  EXPECT_FALSE(fs::exists(L2 / "log.csv.tmp"));  // removed (it was once left behind)
  EXPECT_FALSE(fs::exists(L2 / "checkpoint.safetensors"));
  EXPECT_TRUE(fs::exists(L2 / "log.csv" / "x"));
}

TEST_F(GmapTrain, ExportRefusesFilesThatAreNotCheckpoints) {
  const fs::path R = kRoot / "N", log = kRoot / "notckpt.log", out = kRoot / "nw.safetensors";
  ASSERT_EQ(train(seg_args(R, 2), log), 0) << slurp(log);
  // A training state without train.run (written by save_training_state, not gmap-train).
  const fs::path bare = kRoot / "bare.safetensors";
  {
    gmap::model::Gmap<float> net(micro());
    gmap::nn::AdamW<float> adamw(net.parameters());
    gmap::nn::save_training_state(bare, net.parameters(), adamw);
  }
  auto expect_refused = [&](const fs::path& file, const std::string& what) {
    SCOPED_TRACE(file.string());
    EXPECT_EQ(
        run(GMAP_TRAIN_EXE, "export --checkpoint " + file.string() + " --out " + out.string(), log),
        1);
    const std::string err = slurp(log);
    EXPECT_EQ(err.rfind("gmap-train export:", 0), 0u) << err;
    EXPECT_NE(err.find(what), std::string::npos) << err;
    EXPECT_NE(err.find("pass --checkpoint RUN/checkpoint.safetensors"), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(out));
  };
  expect_refused(bare, "no train.run");
  expect_refused(R / "model.safetensors", "not a training state");
  expect_refused(R / "log.csv", "not a readable safetensors file");
  expect_refused(kRoot / "missing.safetensors", "not a file");
  // Copies of a real checkpoint with one metadata entry changed.
  const fs::path ckpt = R / "checkpoint.safetensors", edited = kRoot / "edited" / "c.safetensors";
  rewrite_metadata(ckpt, edited, "gmap.format", "other.v1");
  expect_refused(edited, "is not a training state (gmap.format = 'other.v1', expected ");
  rewrite_metadata(ckpt, edited, "train.run", "points=abc|seed=7");
  expect_refused(edited, ": train.run does not start with a valid Config (");
  rewrite_metadata(ckpt, edited, "train.step", "two");
  expect_refused(edited, ": step 'two' is not an integer");
  rewrite_metadata(ckpt, edited, "train.run", micro_other().to_string() + "|seed=7");
  expect_refused(edited, ": its model.* tensors do not fit its train.run Config (");
  EXPECT_NE(run(GMAP_TRAIN_EXE,
                "export --checkpoint " + (R / "checkpoint.safetensors").string() + " --out " +
                    out.string() + " --dtype bf16",
                log),
            0);
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(temporaries(kRoot).empty());
}

// `pretrain` on unlabelled shapes of every format (an OFF with its header merged, a PSB-style OBJ
// with `f a//a` faces and trailing spaces, ModelNet points) and the generated dataset's clouds:
// log rows, a model file with msfe.* and pretrain.* tensors and gmap.config, a stopped and
// resumed run equal to an uninterrupted one, `seg --init` loading the msfe.* tensors by name,
// and a pre-trained file of another width refused as mis-shaped.
TEST_F(GmapTrain, PretrainWritesWeightsThatSegInitLoads) {
  const fs::path S = kRoot / "shapes";
  fs::create_directories(S / "sub");
  {
    std::ofstream off(S / "box.off");
    off << "OFF8 6 0\n";
    for (int i = 0; i < 8; ++i)
      off << (i & 1 ? 2.0 : -2.0) << ' ' << (i & 2 ? 1.0 : -1.0) << ' ' << (i & 4 ? 0.5 : -0.5)
          << '\n';
    off << "4 0 1 3 2\n4 4 6 7 5\n4 0 4 5 1\n4 2 3 7 6\n4 0 2 6 4\n4 1 5 7 3\n";
    std::ofstream obj(S / "sub" / "m1.obj");
    obj << "####\n# OBJ File Generated by Meshlab\n####\nvn 3 0 0\nvn 0 3 0\nvn 0 0 3\nvn 1 1 1\n";
    obj << "v 0 0 0 \nv 10 0 0 \nv 0 10 0 \nv 0 0 10 \n";
    obj << "f 1//1 3//3 2//2\nf 1//1 2//2 4//4\nf 1//1 4//4 3//3\nf 2//2 3//3 4//4\n";
    std::ofstream txt(S / "sub" / "points.txt");
    for (int i = 0; i < 300; ++i)
      txt << std::cos(0.1 * i) << ',' << std::sin(0.1 * i) << ',' << 0.01 * i << ",0,0,1\n";
  }
  const std::string shapes = "--shapes " + S.string() + " --shapes " + kData.string() + "@all";
  auto pre_args = [&](const fs::path& out, const gmap::model::Config& c) {
    return "pretrain " + shapes + " --config \"" + c.to_string() +
           "\" --steps 6 --warmup 1 --batch 2 --seed 1 --checkpoint-every 2 --quiet --out " +
           out.string();
  };
  const fs::path P = kRoot / "pre", log = kRoot / "pre.log";
  ASSERT_EQ(train(pre_args(P, micro()), log), 0) << slurp(log);
  EXPECT_NE(slurp(log).find("pretrain: 11 shapes"), std::string::npos) << slurp(log);  // 3 + 8
  const std::string full_log = slurp(P / "log.csv");
  EXPECT_EQ(full_log.rfind("step,lr,loss,grad_norm,samples_per_s\n", 0), 0u) << full_log;
  EXPECT_EQ(std::count(full_log.begin(), full_log.end(), '\n'), 7);
  gmap::io::Metadata meta;
  const auto t = gmap::io::read_safetensors(P / "model.safetensors", &meta);
  EXPECT_EQ(meta["gmap.format"], "gmap.pretrain.v1");
  EXPECT_EQ(meta["gmap.config"], micro().to_string());
  EXPECT_TRUE(t.count("msfe.patch_embeds.0.first_conv.0.weight"));
  EXPECT_TRUE(t.count("msfe.encoders.0.norm.weight"));
  EXPECT_TRUE(t.count("pretrain.mask_token"));
  EXPECT_FALSE(t.count("msfe.encoders.1.norm.weight"));
  // Stopped at step 2 and resumed: the log's losses are those of the uninterrupted run.
  const fs::path R = kRoot / "pre_resumed";
  ASSERT_EQ(train(pre_args(R, micro()) + " --stop-at 2", log), 0) << slurp(log);
  ASSERT_EQ(train(pre_args(R, micro()) + " --resume", log), 0) << slurp(log);
  auto losses = [](const std::string& csv) {
    std::istringstream in(csv);
    std::string line, out;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::istringstream cells(line);
      std::string c[3];
      for (auto& x : c) std::getline(cells, x, ',');
      out += c[0] + ":" + c[2] + " ";
    }
    return out;
  };
  EXPECT_EQ(losses(slurp(R / "log.csv")), losses(full_log));
  // seg --init loads the pre-trained trunk by name.
  std::size_t scale0 = 0;
  for (const auto& [name, x] : t) scale0 += name.rfind("msfe.", 0) == 0;
  const fs::path F = kRoot / "seg_from_pre";
  ASSERT_EQ(train(seg_args(F, 2) + " --init " + (P / "model.safetensors").string(), log), 0)
      << slurp(log);
  EXPECT_NE(slurp(log).find("init: " + std::to_string(scale0) + " tensors"), std::string::npos)
      << slurp(log);
  // Another width: every scale-0 tensor is mis-shaped, and seg refuses the file.
  gmap::model::Config wide = micro();
  for (auto& s : wide.scales) s.dim = 32;
  const fs::path W = kRoot / "pre_wide";
  ASSERT_EQ(train(pre_args(W, wide) + " --stop-at 1", log), 0) << slurp(log);
  EXPECT_NE(
      train(seg_args(kRoot / "seg_wide", 2) + " --init " + (W / "model.safetensors").string(), log),
      0);
  EXPECT_NE(slurp(log).find("mis-shaped"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(kRoot / "seg_wide"));
}

TEST_F(GmapTrain, AffordTrainsTheHeadsOnAFrozenTrunkAndResumes) {
  const fs::path S = kRoot / "afford_seg", log = kRoot / "afford.log";
  ASSERT_EQ(train(seg_args(S, 4), log), 0) << slurp(log);
  const fs::path init = S / "model.safetensors";
  auto afford_args = [&](const fs::path& out) {
    return "afford --data " + kData.string() + " --split all --init " + init.string() +
           " --steps 8 --warmup 1 --batch 4 --contacts 8 --proposals 4 --lr 3e-3 --seed 5 "
           "--checkpoint-every 2 --quiet --out " +
           out.string();
  };
  const fs::path A = kRoot / "afford_A", B = kRoot / "afford_B";
  ASSERT_EQ(train(afford_args(A), log), 0) << slurp(log);
  // The log: every step, finite, rates and accuracies in [0, 1]; both outcomes occur.
  const auto rows = read_log(A / "log.csv",
                             "step,lr,loss,score_bce,proposal_angle,success_rate,score_accuracy,"
                             "grad_norm,samples_per_s");
  for (const auto& r : rows) {
    ASSERT_EQ(r.size(), 9u);
    for (double x : r) EXPECT_TRUE(std::isfinite(x));
    for (int k : {5, 6}) {
      EXPECT_GE(r[std::size_t(k)], 0.0);
      EXPECT_LE(r[std::size_t(k)], 1.0);
    }
  }
  ASSERT_EQ(rows.size(), 8u);
  double successes = 0;
  for (const auto& r : rows) successes += r[5];
  EXPECT_GT(successes, 0.0) << "no contact of 8 steps succeeded: the labels carry nothing";
  EXPECT_LT(successes, 8.0) << "every contact succeeded: the labels carry nothing";
  // The trunk and the other heads are the init's, bit for bit; Afford-Net's tensors changed.
  const auto before = gmap::io::read_safetensors(init);
  const auto after = gmap::io::read_safetensors(A / "model.safetensors");
  ASSERT_EQ(before.size(), after.size());
  std::size_t changed = 0;
  for (const auto& [name, t] : before) {
    ASSERT_TRUE(after.count(name)) << name;
    const bool same = t.values == after.at(name).values;
    if (name.rfind("afford.", 0) == 0)
      changed += !same;
    else
      EXPECT_TRUE(same) << name << " changed; the trunk must stay frozen";
  }
  EXPECT_GT(changed, 0u);
  // Stopped at 4 and resumed: the same bytes as the uninterrupted run.
  ASSERT_EQ(train(afford_args(B) + " --stop-at 4", log), 0) << slurp(log);
  ASSERT_EQ(train(afford_args(B) + " --resume", log), 0) << slurp(log);
  EXPECT_EQ(slurp(A / "model.safetensors"), slurp(B / "model.safetensors"));
  EXPECT_EQ(slurp(A / "checkpoint.safetensors"), slurp(B / "checkpoint.safetensors"));
  // Its checkpoint exports like a seg run's, and loads.
  const fs::path w = kRoot / "afford16.safetensors";
  ASSERT_EQ(run(GMAP_TRAIN_EXE,
                "export --checkpoint " + (A / "checkpoint.safetensors").string() + " --out " +
                    w.string() + " --dtype f16",
                log),
            0)
      << slurp(log);
  EXPECT_EQ(gmap::model::Gmap<float>::from_file(w).config(), micro());
  {
    gmap::io::Metadata meta;
    gmap::io::read_safetensors(w, &meta);
    EXPECT_EQ(meta["train.step"], "8");
    EXPECT_EQ(meta["train.trunk_step"], "4");  // the seg run's step, carried through
  }
  // Without an init, or with a file that is not weights: a clear error and no run folder.
  const fs::path C = kRoot / "afford_C";
  EXPECT_NE(train("afford --data " + kData.string() + " --quiet --init " +
                      (kRoot / "missing.safetensors").string() + " --out " + C.string(),
                  log),
            0);
  EXPECT_NE(slurp(log).find("gmap-train"), std::string::npos) << slurp(log);
  EXPECT_FALSE(fs::exists(C));
}

// Option checks: each subcommand refuses a bad --config, a count < 1 or a negative --warmup
// (exit status 1, a message naming every bounded option) before it makes a run folder.
TEST_F(GmapTrain, BadOptionsAreRefusedBeforeAnyFolder) {
  const fs::path out = kRoot / "never";
  const std::string T = GMAP_TRAIN_EXE, tail = " --quiet --out " + out.string();
  const std::string data = " --data " + kData.string() + " --split all" + tail;
  const std::string shapes = " --shapes " + kData.string() + "@all" + tail;
  expect_refused(T, "seg" + data + " --config bogus",
                 "gmap-train: Config::parse: ", "'bogus' is not key=value");
  expect_refused(T, "pretrain" + shapes + " --config points=abc",
                 "gmap-train: Config::parse: ", "'abc' is not a list of integers");
  for (const std::string bad :
       {"seg --steps 0", "para --batch 0", "seg --checkpoint-every 0", "para --warmup -1"})
    expect_refused(T, bad + data, "gmap-train: ",
                   "--steps, --batch and --checkpoint-every must be >= 1, --warmup >= 0");
  const std::string init = " --init " + (kRoot / "missing.safetensors").string();
  for (const std::string bad : {"--steps 0", "--batch 0", "--proposals 0", "--contacts 0",
                                "--checkpoint-every 0", "--warmup -1"})
    expect_refused(T, "afford " + bad + init + data, "gmap-train afford: ",
                   "--steps, --batch, --proposals, --contacts and --checkpoint-every must be >= "
                   "1, --warmup >= 0");
  for (const std::string bad :
       {"--steps 0", "--batch 0", "--decoder-depth 0", "--checkpoint-every 0", "--warmup -1"})
    expect_refused(T, "pretrain " + bad + shapes, "gmap-train pretrain: ",
                   "--steps, --batch, --decoder-depth and --checkpoint-every must be >= 1, "
                   "--warmup >= 0");
  EXPECT_FALSE(fs::exists(out));
}

// Data that yields no training example: a missing split file, --categories that match nothing,
// no samples at all, a sample whose part labels exceed its parts or whose cloud is empty. Exit
// status 1 and no run folder left behind.
TEST_F(GmapTrain, DataThatYieldsNoExampleIsRefused) {
  const fs::path out = kRoot / "never_data";
  const std::string T = GMAP_TRAIN_EXE;
  const std::string tail =
      " --config \"" + micro().to_string() + "\" --steps 2 --batch 2 --quiet --out " + out.string();
  const std::string no_split =
      (kData / "nosuch.txt").string() +
      " does not exist; pass a folder written by gmap-data (with train/val/test.txt)";
  expect_refused(T, "seg --data " + kData.string() + " --split nosuch" + tail,
                 "gmap-train: list_samples: ", no_split);
  expect_refused(T,
                 "afford --data " + kData.string() + " --split nosuch --init " +
                     (kRoot / "missing.safetensors").string() + " --quiet --out " + out.string(),
                 "gmap-train: list_samples: ", no_split);
  expect_refused(T, "para --data " + kData.string() + " --split all --categories Sofa,Oven" + tail,
                 "gmap-train: filter_categories: ",
                 "no sample of --categories Sofa,Oven; the data has Microwave,StorageFurniture");
  // A folder without split files, read as --split all: no samples (found once the run folder is
  // made, which is then removed).
  const fs::path empty = kRoot / "empty_ds";
  fs::create_directories(empty);
  expect_refused(T, "seg --data " + empty.string() + " --split all" + tail,
                 "gmap-train: Loader: ", "no samples; check --data and --split");
  EXPECT_FALSE(fs::exists(out));
  // Datasets of one sample (listed in train.txt) that make_example refuses.
  auto one_sample = [&](const fs::path& d) {
    fs::create_directories(d);
    fs::copy(kData / "microwave_0000_00", d / "microwave_0000_00", fs::copy_options::recursive);
    std::ofstream(d / "train.txt") << "microwave_0000_00\n";
    return d / "microwave_0000_00";
  };
  const fs::path labelled = one_sample(kRoot / "bad_part_label");
  {
    std::string json = slurp(labelled / "joint_params.json");
    const auto at = json.find("{\"label\": 1,");
    ASSERT_NE(at, std::string::npos) << json;
    json.replace(at, 12, "{\"label\": 9,");
    std::ofstream(labelled / "joint_params.json", std::ios::trunc) << json;
  }
  expect_refused(T, "seg --data " + labelled.parent_path().string() + " --split train" + tail,
                 "gmap-train: Loader: cannot read the sample " + labelled.string(),
                 "make_example: sample microwave_0000 has a part labelled 9");
  EXPECT_FALSE(fs::exists(out));
  const fs::path empty_cloud = one_sample(kRoot / "empty_cloud");
  {
    const float f = 0;
    const std::int64_t i = 0;
    gmap::io::write_npy(empty_cloud / "point_cloud.npy", &f, {0, 3});
    gmap::io::write_npy(empty_cloud / "seg_label.npy", &i, {0});
    gmap::io::write_npy(empty_cloud / "movable_label.npy", &i, {0});
  }
  expect_refused(T, "seg --data " + empty_cloud.parent_path().string() + " --split train" + tail,
                 "gmap-train: Loader: cannot read the sample " + empty_cloud.string(),
                 "make_example: sample microwave_0000 has 0 points and 0 labels");
  EXPECT_FALSE(fs::exists(out));
}

// pretrain's shape folders: a missing or empty folder, and each kind of bad shape file (named in
// the message); all found before the run folder is made.
TEST_F(GmapTrain, PretrainRefusesBadShapes) {
  const fs::path out = kRoot / "never_pre";
  const std::string T = GMAP_TRAIN_EXE;
  auto pre = [&](const fs::path& shapes) {
    return "pretrain --shapes " + shapes.string() + " --config \"" + micro().to_string() +
           "\" --steps 2 --batch 2 --quiet --out " + out.string();
  };
  expect_refused(T, pre(kRoot / "no_such_folder"), "gmap-train: list_shape_files: ",
                 (kRoot / "no_such_folder").string() + " is not a folder; pass --shapes DIR");
  const fs::path none = kRoot / "no_shapes";
  fs::create_directories(none / "sub");
  std::ofstream(none / "sub" / "notes.md") << "not a shape\n";
  expect_refused(T, pre(none), "gmap-train: list_shape_files: ",
                 none.string() + " holds no .obj, .off, .txt or point_cloud.npy shapes");
  // One folder per bad file, next to a good shape (so the bad one is what is refused).
  int k = 0;
  auto bad_shape = [&](const std::string& name, const std::string& text, bool link = false) {
    const fs::path d = kRoot / ("bad_shape_" + std::to_string(k++));
    fs::create_directories(d);
    std::ofstream(d / "a_good.txt") << "0,0,0\n1,0,0\n0,1,0\n";
    if (link)
      fs::create_symlink(d / "nowhere", d / name);
    else
      std::ofstream(d / name) << text;
    return d;
  };
  auto refused = [&](const fs::path& d, const std::string& name, const std::string& what) {
    expect_refused(T, pre(d), "gmap-train: read_shape: ", (d / name).string() + what);
  };
  fs::path d = bad_shape("dangling.off", "", true);
  refused(d, "dangling.off", "");
  EXPECT_NE(
      slurp(kRoot / "refused.log").find("cannot open '" + (d / "dangling.off").string() + "'"),
      std::string::npos);
  d = bad_shape("m.off", "OFX\n3 1 0\n");
  refused(d, "m.off", ": no OFF header; expected an OFF mesh");
  d = bad_shape("m.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n");
  refused(d, "m.off", ": fewer lines than the header's counts; expected an OFF mesh");
  d = bad_shape("p.txt", "0,0,0\n1,2\n");
  refused(d, "p.txt", ":2: not 'x,y,z[,nx,ny,nz]'; a .txt under --shapes must be a point file");
  d = bad_shape("p.txt", "# only a comment\n");
  refused(d, "p.txt", " has no points or non-finite coordinates");
  d = bad_shape("flat.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n");
  refused(d, "flat.off", ": the mesh has zero surface area");
  EXPECT_FALSE(fs::exists(out));
}
