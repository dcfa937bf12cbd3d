/// @file
/// gmap-train's pre-training loop (`pretrain`): Point-MAE masked point modelling of the MSFE's
/// first scale (gmap::model::MaskedPointModel) on unlabelled shapes (shapes.hpp), with the
/// machinery of the fine-tuning loop: AdamW, cosine schedule with warm-up, gradient clipping, a
/// CSV log, atomic resumable checkpoints and a clean stop on SIGINT/SIGTERM. At the end
/// RUN/model.safetensors holds the msfe.* (scale 0) and pretrain.* tensors with gmap.config
/// metadata; `gmap-train seg --init RUN/model.safetensors` loads the msfe.* ones by name.
#pragma once

#include <algorithm>
#include <charconv>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "finetune.hpp"
#include "gmap/model/pretrain.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/optim/clip_grad_norm.hpp"
#include "gmap/nn/optim/cosine_schedule.hpp"
#include "gmap/nn/training_state.hpp"
#include "shapes.hpp"

namespace gmap_train {

/// The `__metadata__["gmap.format"]` of a pre-trained weights file.
inline constexpr const char* pretrain_format = "gmap.pretrain.v1";

/// Settings of a pre-training run.
struct PretrainOptions {
  std::vector<std::string> shapes;  ///< folders of shapes (shapes.hpp)
  std::filesystem::path out;        ///< run folder: checkpoint, log.csv, model.safetensors
  gmap::model::Config config = gmap::model::Config::tiny();
  std::int64_t steps = 1000, warmup = 50, checkpoint_every = 50;
  std::int64_t stop_at = -1;  ///< stop (checkpointed, resumable) after this step; -1: at `steps`
  Eigen::Index batch = 16;
  Eigen::Index decoder_depth = 2;
  double mask_ratio = 0.6;
  double lr = 1e-3, min_lr = 1e-5, weight_decay = 0.05, clip = 1.0;
  std::uint64_t seed = 0;
  bool resume = false, progress = true, augment = true;
};

/// Runs (or resumes) a pre-training run; returns the last step done.
/// @throws gmap::runtime_error for unreadable shapes, a checkpoint of another run, or a failed
///   write (the previous checkpoint stays intact)
inline std::int64_t pretrain(const PretrainOptions& o) {
  namespace fs = std::filesystem;
  using Model = gmap::model::MaskedPointModel<float>;
  const fs::path ckpt = o.out / "checkpoint.safetensors", log_path = o.out / "log.csv";
  if (o.steps < 1 || o.batch < 1 || o.checkpoint_every < 1 || o.warmup < 0 || o.decoder_depth < 1)
    gmap::detail::raise<gmap::runtime_error>("gmap-train pretrain",
                                             "--steps, --batch, --decoder-depth and "
                                             "--checkpoint-every must be >= 1, --warmup >= 0");
  gmap::model::random_patch_mask(o.config.scales.at(0).centers, o.mask_ratio, 0);  // checks it
  // Everything that can be checked without writing is checked first.
  const ShapeSet data(o.shapes, o.batch, o.config.points, o.augment, o.seed);
  std::fprintf(stderr, "pretrain: %zu shapes\n", data.size());
  const std::string run_id =
      "pretrain|" + o.config.to_string() + "|seed=" + std::to_string(o.seed) +
      "|batch=" + std::to_string(o.batch) + "|mask=" + fmt(o.mask_ratio) +
      "|decoder=" + std::to_string(o.decoder_depth) + "|shapes=" + std::to_string(data.size()) +
      "|augment=" + std::to_string(o.augment);
  const bool resuming = o.resume && fs::exists(ckpt);
  if (resuming) {
    gmap::io::Metadata meta;
    gmap::io::read_safetensors(ckpt, &meta);
    const auto it = meta.find("train.run");
    if (it == meta.end())
      gmap::detail::raise<gmap::runtime_error>(
          "gmap-train pretrain", ckpt.string(),
          " has no train.run metadata (not a gmap-train checkpoint); use another --out");
    if (it->second != run_id)
      gmap::detail::raise<gmap::runtime_error>(
          "gmap-train pretrain", ckpt.string(), " belongs to another run (", it->second,
          ") but this one is (", run_id,
          "); resume with the same config, seed, batch, mask ratio and shapes, or use another "
          "--out");
  } else if (o.resume) {
    std::fprintf(stderr, "no %s: starting at step 0\n", ckpt.c_str());
  } else if (fs::exists(ckpt)) {
    gmap::detail::raise<gmap::runtime_error>(
        "gmap-train pretrain", o.out.string(),
        " already holds a run (checkpoint.safetensors); pass --resume to continue it, or another "
        "--out (or delete the folder) to start again");
  }
  Model net(o.config, o.decoder_depth, o.seed);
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
      gmap::detail::raise<gmap::runtime_error>("gmap-train pretrain", ckpt.string(),
                                               ": train.step '", s,
                                               "' is not a step; the checkpoint is damaged");
    std::fprintf(stderr, "resumed at step %lld\n", static_cast<long long>(start));
  }
  // The first writes; until the first checkpoint a failure removes what this call created.
  const bool made_folder = !fs::exists(o.out);
  const bool made_log = !fs::exists(log_path);
  {
    std::error_code ec;
    fs::create_directories(o.out, ec);
    if (ec)
      gmap::detail::raise<gmap::runtime_error>("gmap-train pretrain",
                                               "cannot create the run folder ", o.out.string(),
                                               " (", ec.message(), "); pass a writable --out");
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
  static constexpr const char* header = "step,lr,loss,grad_norm,samples_per_s";
  {
    // Keep the rows of the steps the checkpoint has seen (header and a torn line dropped).
    std::vector<std::string> rows;
    std::ifstream in(log_path);
    std::string line;
    while (start > 0 && std::getline(in, line)) {
      long long row_step = -1;
      const auto comma = line.find(',');
      auto [ptr, ec] =
          std::from_chars(line.data(), line.data() + std::min(comma, line.size()), row_step);
      if (ec == std::errc() && comma != std::string::npos && ptr == line.data() + comma &&
          row_step >= 1 && row_step <= start && std::count(line.begin(), line.end(), ',') == 4)
        rows.push_back(line);
    }
    std::ofstream out(log_path, std::ios::trunc);
    out << header << "\n";
    for (auto& r : rows) out << r << "\n";
  }
  std::ofstream log(log_path, std::ios::app);
  if (!log)
    gmap::detail::raise<gmap::runtime_error>("gmap-train pretrain", "cannot write ",
                                             log_path.string(), "; pass a writable --out");
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  auto save = [&](std::int64_t step) {
    gmap::io::Metadata extra{{"train.run", run_id}, {"train.step", std::to_string(step)}};
    gmap::nn::save_training_state(ckpt, params, adamw, extra);
    saved = true;
  };
  net.train(true);
  Model::Cache cache;
  const auto t0 = std::chrono::steady_clock::now();
  std::int64_t step = start;
  const std::int64_t end = o.stop_at >= 0 ? std::min(o.stop_at, o.steps) : o.steps;
  std::vector<std::size_t> which;
  for (; step < end && !g_stop; ++step) {
    const auto ts = std::chrono::steady_clock::now();
    const std::vector<Mf> clouds = data.batch(step, &which);
    net.zero_grad();
    double L = 0;
    const float inv = 1.0f / float(clouds.size());
    for (std::size_t b = 0; b < clouds.size(); ++b) {
      // The mask is a function of (seed, step, slot), as the points.
      const std::uint64_t mask_seed =
          shape_seed(o.seed, std::uint64_t(step) * std::uint64_t(o.batch) + b, 2);
      L += double(net.forward(clouds[b], o.mask_ratio, mask_seed, cache));
      net.backward(cache, inv);
    }
    const double gn = gmap::nn::clip_grad_norm(params, o.clip);
    schedule.apply(adamw, step);
    adamw.step();
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    log << step + 1 << ',' << fmt(schedule(step)) << ',' << fmt(L / double(clouds.size())) << ','
        << fmt(gn) << ',' << fmt(double(clouds.size()) / dt) << '\n';
    log.flush();
    if (o.progress) {
      const double el =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double rate = double(step + 1 - start) / el;
      std::fprintf(stderr, "\rstep %lld/%lld  loss %.5f  %.2f samples/s  ETA %.0f min   ",
                   static_cast<long long>(step + 1), static_cast<long long>(o.steps),
                   L / double(clouds.size()), rate * double(o.batch),
                   double(o.steps - step - 1) / rate / 60.0);
    }
    if ((step + 1) % o.checkpoint_every == 0) save(step + 1);
  }
  if (o.progress) std::fputc('\n', stderr);
  save(step);
  net.train(false);
  gmap::io::Metadata meta{{"gmap.format", pretrain_format},
                          {"gmap.config", o.config.to_string()},
                          {"pretrain.decoder_depth", std::to_string(o.decoder_depth)},
                          {"pretrain.mask_ratio", fmt(o.mask_ratio)},
                          {"train.step", std::to_string(step)},
                          {"train.run", run_id}};
  gmap::io::write_safetensors(o.out / "model.safetensors",
                              gmap::nn::state_dict(net.parameters(), gmap::io::DType::F32), meta);
  return step;
}

}  // namespace gmap_train
