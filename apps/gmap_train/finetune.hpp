/// @file
/// gmap-train's fine-tuning loop (`seg`, `para`): Seg-Net's eq. 8 (+ instance offsets) and
/// Para-Net's eq. 13 (+ range) through one shared MSFE + PFE trunk, so one trunk serves every
/// head (the paper transfers Seg-Net's trunk to Para-Net; training them jointly gives the same
/// transfer without a second trunk). AdamW, cosine schedule with warm-up, gradient clipping,
/// a CSV log, atomic resumable checkpoints and a clean stop on SIGINT/SIGTERM.
#pragma once

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "data_loader.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/model/objectives.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/optim/clip_grad_norm.hpp"
#include "gmap/nn/optim/cosine_schedule.hpp"
#include "gmap/nn/training_state.hpp"

namespace gmap_train {

inline std::atomic<bool> g_stop{false};
inline void on_signal(int) { g_stop = true; }

/// Settings of a fine-tuning run.
struct FinetuneOptions {
  std::vector<std::string> data;  ///< dataset folders
  std::string split = "train";
  std::filesystem::path out;   ///< run folder: checkpoint, log.csv, model.safetensors
  std::filesystem::path init;  ///< optional weights to start from (e.g. pre-trained)
  gmap::model::Config config = gmap::model::Config::tiny();
  bool seg = true, para = true;  ///< which objectives
  std::int64_t steps = 1000, warmup = 50, checkpoint_every = 50;
  std::int64_t stop_at = -1;  ///< stop (checkpointed, resumable) after this step; -1: at `steps`
  Eigen::Index batch = 8;
  double lr = 1e-3, min_lr = 1e-5, weight_decay = 0.05, clip = 1.0;
  std::uint64_t seed = 0;
  bool resume = false, progress = true;
  Augment augment;
};

inline std::string fmt(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", x);
  return b;
}

/// Runs (or resumes) a fine-tuning run; returns the last step done.
/// @throws gmap::runtime_error for unreadable data, a checkpoint of another config or seed (on
///   --resume), a folder that already holds a checkpoint (without --resume), or a failed write
///   (the previous checkpoint stays intact). Everything but an unreadable sample is found before
///   the run folder is made; until the first checkpoint, a failure removes what this call made.
inline std::int64_t finetune(const FinetuneOptions& o) {
  namespace fs = std::filesystem;
  using gmap::model::Gmap;
  const fs::path ckpt = o.out / "checkpoint.safetensors", log_path = o.out / "log.csv";
  // Everything that can be checked without writing is checked first, so that a bad dataset,
  // config or checkpoint leaves no run folder behind.
  const auto samples = list_samples(o.data, o.split);
  if (o.steps < 1 || o.batch < 1 || o.checkpoint_every < 1 || o.warmup < 0)
    gmap::detail::raise<gmap::runtime_error>("gmap-train",
                                             "--steps, --batch and "
                                             "--checkpoint-every must be >= 1, --warmup >= 0");
  const std::string run_id = o.config.to_string() + "|seed=" + std::to_string(o.seed) +
                             "|batch=" + std::to_string(o.batch) + "|seg=" + std::to_string(o.seg) +
                             "|para=" + std::to_string(o.para);
  const bool resuming = o.resume && fs::exists(ckpt);
  if (resuming) {
    // The run's identity before the tensors: a checkpoint of another config would otherwise fail
    // on its shapes, with a message that does not say why.
    gmap::io::Metadata meta;
    gmap::io::read_safetensors(ckpt, &meta);
    const auto it = meta.find("train.run");
    if (it == meta.end())
      gmap::detail::raise<gmap::runtime_error>(
          "gmap-train", ckpt.string(),
          " has no train.run metadata (not a gmap-train checkpoint); use another --out");
    if (it->second != run_id)
      gmap::detail::raise<gmap::runtime_error>(
          "gmap-train", ckpt.string(), " belongs to another run (", it->second,
          ") but this one is (", run_id,
          "); resume with the same config, seed, batch and heads, or use another --out");
  } else if (o.resume) {
    std::fprintf(stderr, "no %s: starting at step 0\n", ckpt.c_str());
  } else if (fs::exists(ckpt)) {
    gmap::detail::raise<gmap::runtime_error>(
        "gmap-train", o.out.string(),
        " already holds a run (checkpoint.safetensors); pass --resume to continue it, or another "
        "--out (or delete the folder) to start again");
  }
  Gmap<float> net(o.config, o.seed);
  if (!o.init.empty()) {
    auto init = gmap::io::read_safetensors(o.init);
    auto ps = net.parameters();
    // Pre-trained files hold the trunk (msfe.*): load what the file has, by name.
    const auto report = gmap::nn::load_state_dict(ps, init, gmap::nn::LoadMode::Lenient);
    if (!report.mismatched.empty())
      gmap::detail::raise<gmap::runtime_error>("gmap-train", o.init.string(), ": ",
                                               report.to_string());
    std::fprintf(stderr, "init: %zu tensors from %s\n", report.loaded.size(), o.init.c_str());
  }
  auto params = net.parameters();
  gmap::nn::AdamWOptions ao;
  ao.lr = o.lr;
  ao.weight_decay = o.weight_decay;
  gmap::nn::AdamW<float> adamw(params, ao);
  gmap::nn::CosineScheduleOptions so;
  so.base_lr = o.lr;
  so.min_lr = o.min_lr;
  so.total_steps = o.steps;
  so.warmup_steps = std::min(o.warmup, o.steps);
  const gmap::nn::CosineSchedule schedule(so);
  std::int64_t start = 0;
  if (resuming) {
    gmap::io::Metadata extra;
    gmap::nn::load_training_state(ckpt, params, adamw, &extra);
    const std::string& s = extra["train.step"];
    std::size_t used = 0;
    try {
      start = std::stoll(s, &used);
    } catch (const std::exception&) {
      used = std::string::npos;
    }
    if (used != s.size() || start < 0)
      gmap::detail::raise<gmap::runtime_error>("gmap-train", ckpt.string(), ": train.step '", s,
                                               "' is not a step; the checkpoint is damaged");
    std::fprintf(stderr, "resumed at step %lld\n", static_cast<long long>(start));
  }
  // The first writes. Until the first checkpoint, a failure (an unreadable sample, say) removes
  // what this call created: the run folder if it made it, else the log.
  const bool made_folder = !fs::exists(o.out);
  const bool made_log = !fs::exists(log_path);
  {
    std::error_code ec;
    fs::create_directories(o.out, ec);
    if (ec)
      gmap::detail::raise<gmap::runtime_error>("gmap-train", "cannot create the run folder ",
                                               o.out.string(), " (", ec.message(),
                                               "); pass a writable --out");
  }
  bool saved = false;
  struct Undo {
    const bool& saved;
    bool folder, log;
    const fs::path &out, &log_path;
    ~Undo() {
      if (saved) return;
      std::error_code ignored;
      if (folder)
        fs::remove_all(out, ignored);
      else if (log)
        fs::remove(log_path, ignored);
    }
  } undo{saved, made_folder, made_log && !resuming, o.out, log_path};
  // The log keeps the rows of the steps the checkpoint has seen.
  {
    std::vector<std::string> rows;
    std::ifstream in(log_path);
    std::string line;
    while (start > 0 && std::getline(in, line)) {
      // A row of a step the checkpoint has seen; the header and a torn last line are dropped.
      long long row_step = -1;
      const auto comma = line.find(',');
      auto [ptr, ec] =
          std::from_chars(line.data(), line.data() + std::min(comma, line.size()), row_step);
      if (ec == std::errc() && comma != std::string::npos && ptr == line.data() + comma &&
          row_step >= 1 && row_step <= start && std::count(line.begin(), line.end(), ',') == 12)
        rows.push_back(line);
    }
    std::ofstream out(log_path, std::ios::trunc);
    out << "step,lr,loss,movable,part,offset,type,orientation,position,state,range,grad_norm,"
           "samples_per_s\n";
    for (auto& r : rows) out << r << "\n";
  }
  std::ofstream log(log_path, std::ios::app);
  if (!log)
    gmap::detail::raise<gmap::runtime_error>("gmap-train", "cannot write ", log_path.string(),
                                             "; pass a writable --out");
  Loader loader(samples, o.batch, o.config, o.augment, o.seed, start);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  auto save = [&](std::int64_t step) {
    gmap::io::Metadata extra{{"train.run", run_id}, {"train.step", std::to_string(step)}};
    gmap::nn::save_training_state(ckpt, params, adamw, extra);
    saved = true;
  };
  net.train(true);
  Gmap<float>::Cache cache;
  const auto t0 = std::chrono::steady_clock::now();
  std::int64_t step = start;
  const std::int64_t end = o.stop_at >= 0 ? std::min(o.stop_at, o.steps) : o.steps;
  for (; step < end && !g_stop; ++step) {
    const auto ts = std::chrono::steady_clock::now();
    const std::vector<Example> batch = loader.next_batch();
    net.zero_grad();
    double L[10] = {0};
    const float inv = 1.0f / float(batch.size());
    for (const Example& ex : batch) {
      const Mf& F = net.features(ex.Y, ex.Y, cache);
      Mf dF = Mf::Zero(F.rows(), F.cols());
      if (o.seg) {
        const auto so_ = net.seg().forward(F, cache.seg);
        auto sl = gmap::model::seg_loss(so_, ex.seg);
        sl.dmovable *= inv, sl.dpart *= inv, sl.doffset *= inv;
        dF += net.seg().backward(sl.dmovable, sl.dpart, sl.doffset, cache.seg);
        L[0] += sl.total, L[1] += sl.movable, L[2] += sl.part, L[3] += sl.offset;
      }
      if (o.para && !ex.kappas.empty()) {
        const auto po = net.para().forward(F, ex.labels, ex.kappas, cache.para);
        auto pl = gmap::model::para_loss(po, ex.para);
        for (auto* g : {&pl.grad.type_logit, &pl.grad.direction, &pl.grad.position, &pl.grad.state,
                        &pl.grad.range})
          *g *= inv;
        dF += net.para().backward(pl.grad, cache.para);
        L[0] += pl.total, L[4] += pl.joint.type, L[5] += pl.joint.orientation;
        L[6] += pl.joint.position, L[7] += pl.joint.state, L[8] += pl.range;
      }
      net.features_backward(dF, cache);
    }
    const double gn = gmap::nn::clip_grad_norm(params, o.clip);
    schedule.apply(adamw, step);
    adamw.step();
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    log << step + 1 << ',' << fmt(schedule(step));
    for (int k = 0; k < 9; ++k) log << ',' << fmt(L[k] / double(batch.size()));
    log << ',' << fmt(gn) << ',' << fmt(double(batch.size()) / dt) << '\n';
    log.flush();
    if (o.progress) {
      const double el =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double rate = double(step + 1 - start) / el;
      std::fprintf(stderr, "\rstep %lld/%lld  loss %.4f  %.2f samples/s  ETA %.0f min   ",
                   static_cast<long long>(step + 1), static_cast<long long>(o.steps),
                   L[0] / double(batch.size()), rate * double(o.batch),
                   double(o.steps - step - 1) / rate / 60.0);
    }
    if ((step + 1) % o.checkpoint_every == 0) save(step + 1);
  }
  if (o.progress) std::fputc('\n', stderr);
  save(step);
  net.train(false);
  gmap::io::Metadata meta{{"train.step", std::to_string(step)}, {"train.run", run_id}};
  net.save(o.out / "model.safetensors", gmap::io::DType::F32, meta);
  return step;
}

}  // namespace gmap_train
