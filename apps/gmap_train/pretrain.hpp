/// @file
/// gmap-train's pre-training loop (`pretrain`): Point-MAE masked point modelling of the MSFE's
/// first scale (gmap::model::MaskedPointModel) on unlabelled shapes (shapes.hpp), with the
/// machinery of the fine-tuning loop: AdamW, cosine schedule with warm-up, gradient clipping, a
/// CSV log, atomic resumable checkpoints and a clean stop on SIGINT/SIGTERM. At the end
/// RUN/model.safetensors holds the msfe.* (scale 0) and pretrain.* tensors with gmap.config
/// metadata; `gmap-train seg --init RUN/model.safetensors` loads the msfe.* ones by name.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "data_loader.hpp"
#include "gmap/model/pretrain.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/optim/clip_grad_norm.hpp"
#include "gmap/nn/optim/cosine_schedule.hpp"
#include "gmap/nn/training_state.hpp"
#include "run_folder.hpp"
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
  using Model = gmap::model::MaskedPointModel<float>;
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
  RunFolder run(o.out, run_id, o.resume, "gmap-train pretrain",
                "config, seed, batch, mask ratio and shapes");
  Model net(o.config, o.decoder_depth, o.seed);
  auto params = net.parameters();
  gmap::nn::AdamW<float> adamw = make_adamw(params, o.lr, o.weight_decay);
  const gmap::nn::CosineSchedule schedule = make_schedule(o.lr, o.min_lr, o.steps, o.warmup);
  const std::int64_t start = run.restore(params, adamw);
  std::ofstream& log = run.open_log(start, "step,lr,loss,grad_norm,samples_per_s");
  net.train(true);
  Model::Cache cache;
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
    if (o.progress) run.progress(step + 1, o.steps, L / double(clouds.size()), double(o.batch));
    if ((step + 1) % o.checkpoint_every == 0) run.save(step + 1, params, adamw);
  }
  if (o.progress) std::fputc('\n', stderr);
  run.save(step, params, adamw);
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
