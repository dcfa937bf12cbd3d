/// @file
/// gmap-train's fine-tuning loop (`seg`, `para`): Seg-Net's eq. 8 (+ instance offsets) and
/// Para-Net's eq. 13 (+ range) through one shared MSFE + PFE trunk, so one trunk serves every
/// head (the paper transfers Seg-Net's trunk to Para-Net; training them jointly gives the same
/// transfer without a second trunk). AdamW, cosine schedule with warm-up, gradient clipping,
/// a CSV log, atomic resumable checkpoints and a clean stop on SIGINT/SIGTERM.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "data_loader.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/model/objectives.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/optim/clip_grad_norm.hpp"
#include "gmap/nn/optim/cosine_schedule.hpp"
#include "gmap/nn/training_state.hpp"
#include "run_folder.hpp"

namespace gmap_train {

/// Settings of a fine-tuning run.
struct FinetuneOptions {
  std::vector<std::string> data;  ///< dataset folders
  std::string split = "train";
  std::string categories;      ///< train only on these categories (comma separated); empty: all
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

/// Runs (or resumes) a fine-tuning run; returns the last step done.
/// @throws gmap::runtime_error for unreadable data, a checkpoint of another config or seed (on
///   --resume), a folder that already holds a checkpoint (without --resume), or a failed write
///   (the previous checkpoint stays intact). Everything but an unreadable sample is found before
///   the run folder is made; until the first checkpoint, a failure removes what this call made.
inline std::int64_t finetune(const FinetuneOptions& o) {
  using gmap::model::Gmap;
  // Everything that can be checked without writing is checked first, so that a bad dataset,
  // config or checkpoint leaves no run folder behind.
  const auto samples = filter_categories(list_samples(o.data, o.split), o.categories);
  if (o.steps < 1 || o.batch < 1 || o.checkpoint_every < 1 || o.warmup < 0)
    gmap::detail::raise<gmap::runtime_error>("gmap-train",
                                             "--steps, --batch and "
                                             "--checkpoint-every must be >= 1, --warmup >= 0");
  const std::string run_id = o.config.to_string() + "|seed=" + std::to_string(o.seed) +
                             "|batch=" + std::to_string(o.batch) + "|seg=" + std::to_string(o.seg) +
                             "|para=" + std::to_string(o.para) +
                             (o.categories.empty() ? "" : "|categories=" + o.categories);
  RunFolder run(o.out, run_id, o.resume, "gmap-train", "config, seed, batch and heads");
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
  gmap::nn::AdamW<float> adamw = make_adamw(params, o.lr, o.weight_decay);
  const gmap::nn::CosineSchedule schedule = make_schedule(o.lr, o.min_lr, o.steps, o.warmup);
  const std::int64_t start = run.restore(params, adamw);
  std::ofstream& log = run.open_log(start,
                                    "step,lr,loss,movable,part,offset,type,orientation,position,"
                                    "state,range,grad_norm,samples_per_s");
  Loader loader(samples, o.batch, o.config, o.augment, o.seed, start);
  net.train(true);
  Gmap<float>::Cache cache;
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
    if (o.progress) run.progress(step + 1, o.steps, L[0] / double(batch.size()), double(o.batch));
    if ((step + 1) % o.checkpoint_every == 0) run.save(step + 1, params, adamw);
  }
  if (o.progress) std::fputc('\n', stderr);
  run.save(step, params, adamw);
  net.train(false);
  gmap::io::Metadata meta{{"train.step", std::to_string(step)}, {"train.run", run_id}};
  net.save(o.out / "model.safetensors", gmap::io::DType::F32, meta);
  return step;
}

}  // namespace gmap_train
