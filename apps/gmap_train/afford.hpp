/// @file
/// gmap-train's Afford-Net loop (`afford`): the action-proposal head (eq. 14) with Min-of-N
/// (eq. 15) on the successful interactions and the action-scoring head (eq. 16) with BCE
/// (eq. 17) on all of them, on the frozen trunk of a `seg` run (so one trunk serves Seg-Net,
/// Para-Net and Afford-Net and the heads cost nothing extra at inference). The labels are
/// gmap's own collision-checked plans from sampled contacts and rotations (afford_labels.hpp),
/// drawn afresh for every example. Same machinery as the other verbs (run_folder.hpp).
#pragma once

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "afford_labels.hpp"
#include "data_loader.hpp"
#include "gmap/loss/classification.hpp"
#include "gmap/loss/min_of_n.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/optim/clip_grad_norm.hpp"
#include "gmap/nn/optim/cosine_schedule.hpp"
#include "run_folder.hpp"

namespace gmap_train {

/// Settings of an Afford-Net run.
struct AffordOptions {
  std::vector<std::string> data;  ///< dataset folders
  std::string split = "train";
  std::filesystem::path out;   ///< run folder
  std::filesystem::path init;  ///< a Gmap weights file with the trained trunk (required)
  std::int64_t steps = 1000, warmup = 50, checkpoint_every = 50;
  std::int64_t stop_at = -1;
  Eigen::Index batch = 8;
  Eigen::Index proposals = 10;  ///< n of Min-of-N (the paper's 100)
  double lr = 1e-3, min_lr = 1e-5, weight_decay = 0.05, clip = 1.0;
  std::uint64_t seed = 0;
  bool resume = false, progress = true;
  Augment augment;
  AffordSampling sampling;
};

/// Runs (or resumes) an Afford-Net run; returns the last step done. RUN/model.safetensors is the
/// whole network (the init's trunk and heads with the trained Afford-Net), loadable with
/// Gmap::from_file; `gmap-train export` takes its checkpoint like any other.
/// @throws gmap::runtime_error for a missing or unloadable --init, unreadable data, a checkpoint
///   of another run, or a failed write
inline std::int64_t afford(const AffordOptions& o) {
  using gmap::model::Gmap;
  constexpr const char* fn = "gmap-train afford";
  if (o.init.empty())
    gmap::detail::raise<gmap::runtime_error>(fn,
                                             "--init is required: the weights of a seg run "
                                             "(RUN/model.safetensors), whose trunk stays frozen");
  if (o.steps < 1 || o.batch < 1 || o.checkpoint_every < 1 || o.warmup < 0 || o.proposals < 1 ||
      o.sampling.contacts < 1)
    gmap::detail::raise<gmap::runtime_error>(fn,
                                             "--steps, --batch, --proposals, --contacts and "
                                             "--checkpoint-every must be >= 1, --warmup >= 0");
  const auto samples = list_samples(o.data, o.split);
  Gmap<float> net = Gmap<float>::from_file(o.init);
  // The Config first: gmap-train export reads it from the text before the first '|'.
  const std::string run_id = net.config().to_string() + "|afford|seed=" + std::to_string(o.seed) +
                             "|batch=" + std::to_string(o.batch) +
                             "|n=" + std::to_string(o.proposals) +
                             "|contacts=" + std::to_string(o.sampling.contacts);
  RunFolder run(o.out, run_id, o.resume, fn, "seed, batch, proposals and contacts");
  // The trunk's own training step travels with the heads' (export copies it, eval prints it).
  std::string trunk_step = "?";
  {
    gmap::io::Metadata init_meta;
    gmap::io::read_safetensors(o.init, &init_meta);
    if (auto it = init_meta.find("train.step"); it != init_meta.end()) trunk_step = it->second;
    if (auto it = init_meta.find("train.trunk_step"); it != init_meta.end())
      trunk_step = it->second;
  }
  run.set_metadata({{"train.trunk_step", trunk_step}});
  auto all = net.parameters();             // saved whole, so the checkpoint exports as any other
  auto heads = net.afford().parameters();  // the only ones trained
  gmap::nn::AdamW<float> adamw = make_adamw(heads, o.lr, o.weight_decay);
  const gmap::nn::CosineSchedule schedule = make_schedule(o.lr, o.min_lr, o.steps, o.warmup);
  const std::int64_t start = run.restore(all, adamw);
  std::ofstream& log =
      run.open_log(start,
                   "step,lr,loss,score_bce,proposal_angle,success_rate,score_accuracy,grad_norm,"
                   "samples_per_s");
  Loader loader(samples, o.batch, net.config(), o.augment, o.seed, start);
  net.train(false);  // the frozen trunk: inference statistics, no dropout
  Gmap<float>::Cache cache;
  typename gmap::model::AffordNet<float>::ProposalCache pc;
  typename gmap::model::AffordNet<float>::ScoreCache sc;
  const Eigen::Index D = net.config().feature_dim(), n = o.proposals;
  Mf Fq(o.batch * o.sampling.contacts, D);
  std::int64_t step = start;
  const std::int64_t end = o.stop_at >= 0 ? std::min(o.stop_at, o.steps) : o.steps;
  for (; step < end && !g_stop; ++step) {
    const auto ts = std::chrono::steady_clock::now();
    const std::vector<Example> batch = loader.next_batch();
    // The step's queries: features of each example's part points, rotations, actions, labels.
    // Fq (B·contacts × D, allocated once) holds the first q.size() rows.
    std::vector<AffordQuery> q;
    for (std::size_t b = 0; b < batch.size(); ++b) {
      std::mt19937_64 rng(
          Loader::gmap_seed(o.seed, std::uint64_t(step) * std::uint64_t(o.batch) + b, 3));
      const auto qs = afford_queries(batch[b], o.sampling, rng);
      if (qs.empty()) continue;
      const Mf& F = net.features(batch[b].Y, batch[b].Y, cache);
      for (const auto& x : qs) {
        Fq.row(Eigen::Index(q.size())) = F.row(x.point);
        q.push_back(x);
      }
    }
    net.zero_grad();
    double bce = 0, angle = 0, rate = 0, acc = 0, gn = 0;
    if (!q.empty()) {
      const Eigen::Index m = Eigen::Index(q.size());
      const Mf R9 = query_rotations(q);
      const std::vector<int> a = query_actions(q);
      Mf t(m, 1);
      Eigen::Index positives = 0;
      for (Eigen::Index i = 0; i < m; ++i) {
        t(i, 0) = q[std::size_t(i)].success;
        positives += q[std::size_t(i)].success > 0.5f;
      }
      // eq. 16–17: the score of every query.
      const Mf& logit = net.afford().score(Fq.topRows(m), R9, a, sc);
      bce = gmap::loss::binary_cross_entropy_with_logits(logit, t);
      Mf dlogit;
      gmap::loss::binary_cross_entropy_with_logits_backward(logit, t, 1.0f, dlogit);
      net.afford().score_backward(dlogit, sc);
      for (Eigen::Index i = 0; i < m; ++i) acc += (logit(i, 0) > 0) == (t(i, 0) > 0.5f);
      acc /= double(m);
      rate = double(positives) / double(m);
      // eq. 14–15: n proposals at each successful query, the closest pulled to its rotation.
      if (positives > 0) {
        Mf Fp(positives, D), Rp(positives, 9);
        std::vector<int> ap;
        for (Eigen::Index i = 0, k = 0; i < m; ++i)
          if (t(i, 0) > 0.5f) {
            Fp.row(k) = Fq.row(i), Rp.row(k++) = R9.row(i);
            ap.push_back(a[std::size_t(i)]);
          }
        std::mt19937_64 zr(Loader::gmap_seed(o.seed, std::uint64_t(step), 4));
        const Mf z = net.afford().sample_noise(positives * n, zr);
        const Mf& prop = net.afford().propose(Fp, z, ap, pc);
        const Mf ones = Mf::Ones(positives, 1);
        angle = gmap::loss::min_of_n_rotation_loss(prop, Rp, ones, n);
        Mf dprop;
        gmap::loss::min_of_n_rotation_loss_backward(
            prop, Rp, ones, n, gmap::loss::RotationDistance::angle, 1.0f, dprop);
        net.afford().propose_backward(dprop, pc);
      }
      gn = gmap::nn::clip_grad_norm(heads, o.clip);
      schedule.apply(adamw, step);
      adamw.step();
    }
    const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    log << step + 1 << ',' << fmt(schedule(step)) << ',' << fmt(bce + angle) << ',' << fmt(bce)
        << ',' << fmt(angle) << ',' << fmt(rate) << ',' << fmt(acc) << ',' << fmt(gn) << ','
        << fmt(double(batch.size()) / dt) << '\n';
    log.flush();
    if (o.progress) run.progress(step + 1, o.steps, bce + angle, double(o.batch));
    if ((step + 1) % o.checkpoint_every == 0) run.save(step + 1, all, adamw);
  }
  if (o.progress) std::fputc('\n', stderr);
  run.save(step, all, adamw);
  gmap::io::Metadata meta{{"train.step", std::to_string(step)},
                          {"train.run", run_id},
                          {"train.trunk_step", trunk_step}};
  net.save(o.out / "model.safetensors", gmap::io::DType::F32, meta);
  return step;
}

}  // namespace gmap_train
