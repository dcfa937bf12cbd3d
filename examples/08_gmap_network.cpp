/*
 * The GMAP network: perceive a cloud, and fine-tune Seg-Net on your own labelled cloud.
 *
 * Problem: a robot has one labelled cloud of its own cabinet (a door ajar on a box) and wants
 * GMAP's networks (MSFE eq. 2–4 → PFE eq. 5–6 → Seg-Net eq. 7, Para-Net eq. 9–10) to segment it.
 * The example builds a small GMAP (gmap::model::Gmap over a Config), trains the trunk with
 * Seg-Net's objective (eq. 8 + instance offsets) and Para-Net's (eq. 13) through
 * model::seg_loss / para_loss and the networks' backward passes with AdamW, saves the weights
 * (a safetensors file carrying its Config), loads them into a network built from the file, and
 * perceives the cloud with `perceive()`: per-point instance labels and one joint per instance.
 *
 * The program checks itself: it fails (exit 1) unless training reaches 98% point accuracy, the
 * reloaded network reproduces the trained one's features exactly, and perceive() finds the door
 * as one instance with an axis within 10° of the hinge.
 */
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>

#include "gmap/model.hpp"
#include "gmap/model/objectives.hpp"
#include "gmap/nn/optim/adamw.hpp"

using M = gmap::RowMatrix<float>;
namespace model = gmap::model;

// A 0.6 × 0.4 × 0.5 m box (its front face open) with a door hinged on the box's left front
// edge (the z axis), opened by 40°: 1200 points on the box walls (static) and 600 on the door.
void make_cloud(M& P, std::vector<int>& labels, gmap::Joint<float>& hinge) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0, 1);
  const float W = 0.6f, D = 0.4f, H = 0.5f, open = 0.7f;  // rad
  P.resize(1800, 3);
  labels.assign(1800, 0);
  for (int i = 0; i < 1200; ++i) {  // back, left, right, top, bottom walls
    const int face = i % 5;
    const float a = u(rng), b = u(rng);
    Eigen::Vector3f p;
    if (face == 0) p = {a * W, D, b * H};
    if (face == 1) p = {0, a * D, b * H};
    if (face == 2) p = {W, a * D, b * H};
    if (face == 3) p = {a * W, b * D, H};
    if (face == 4) p = {a * W, b * D, 0};
    P.row(i) = p.transpose();
  }
  for (int i = 1200; i < 1800; ++i) {  // the door: width W, rotated about z at the origin
    const float a = u(rng) * W, b = u(rng) * H;
    P.row(i) << a * std::cos(-open), a * std::sin(-open), b;
    labels[std::size_t(i)] = 1;
  }
  hinge.type = gmap::JointType::revolute;
  hinge.axis = Eigen::Vector3f(0, 0, -1);  // opening rotates the door towards −y
  hinge.origin = Eigen::Vector3f::Zero();
  hinge.range = 1.75f;
  hinge.state = open / hinge.range;
}

int main() {
  M P;
  std::vector<int> labels;
  gmap::Joint<float> hinge;
  make_cloud(P, labels, hinge);

  // A small GMAP (Config::tiny() and Config::base() are the shipped sizes).
  model::Config cfg;
  cfg.points = 512;
  cfg.scales = {{64, 16, 64}, {32, 8, 64}, {8, 8, 64}};
  cfg.depth = 2;
  cfg.heads = 4;
  cfg.pointnet_a = 32, cfg.pointnet_b = 64, cfg.pointnet_c = 128;
  cfg.pos_hidden = 32;
  cfg.pfe_dims = {128, 64};
  cfg.head_hidden = 64;
  model::Gmap<float> net(cfg, /*seed=*/1);

  // Training input: the normalized cloud (eq. 1), 512 points as the MSFE input X and all 1800 as
  // the dense points Y that Seg-Net labels.
  gmap::NormalizeResult<float> frame;
  gmap::normalize(P, frame);
  const M& Y = frame.points;
  M X(cfg.points, 3);
  for (Eigen::Index i = 0; i < cfg.points; ++i) X.row(i) = Y.row(i * Y.rows() / cfg.points);
  const std::vector<gmap::JointType> types{hinge.type};
  const auto seg_t = model::seg_targets(Y, labels, types);
  const std::vector<gmap::Joint<float>> joints{hinge};
  const auto para_t = model::para_targets<float>(joints, frame, cfg);
  const std::vector<int> kappa{1};

  gmap::nn::AdamWOptions opt;
  opt.lr = 2e-3;
  opt.weight_decay = 0;
  gmap::nn::AdamW<float> adamw(net.parameters(), opt);
  model::Gmap<float>::Cache cache;
  double accuracy = 0;
  std::size_t instances = 0;
  for (int step = 0; step < 200 && !(accuracy >= 0.98 && instances == 1); ++step) {
    net.train(true);
    net.zero_grad();
    const M& F = net.features(X, Y, cache);
    const auto s = net.seg().forward(F, cache.seg);
    const auto sl = model::seg_loss(s, seg_t);
    M dF = net.seg().backward(sl.dmovable, sl.dpart, sl.doffset, cache.seg);
    const auto p = net.para().forward(F, labels, kappa, cache.para);
    const auto pl = model::para_loss(p, para_t);
    dF += net.para().backward(pl.grad, cache.para);
    net.features_backward(dF, cache);
    adamw.step();
    if (step % 10 == 9) {  // evaluation mode, as perceive() runs
      net.train(false);
      const auto e = net.seg().forward(net.features(X, Y, cache), cache.seg);
      Eigen::Index right = 0;
      for (Eigen::Index i = 0; i < Y.rows(); ++i)
        right += ((*e.movable)(i, 0) > 0) == (labels[std::size_t(i)] > 0);
      accuracy = double(right) / double(Y.rows());
      instances = net.segment(P).part_class.size();  // offsets good enough to group the door?
      std::printf("step %3d  loss %.3f  movable accuracy %.3f, %zu instance(s)\n", step + 1,
                  sl.total + pl.total, accuracy, instances);
    }
  }

  // Save, and load into a network built from the file's own Config.
  const auto path = std::filesystem::temp_directory_path() / "gmap_example_08.safetensors";
  net.train(false);
  net.save(path);
  auto loaded = model::Gmap<float>::from_file(path);
  model::Gmap<float>::Cache c2;
  const M F1 = net.features(X, Y, cache), F2 = loaded.features(X, Y, c2);
  const float diff = (F1 - F2).cwiseAbs().maxCoeff();
  std::filesystem::remove(path);

  // Perceive the cloud in its own frame.
  const gmap::Perception<float> seen = loaded.perceive(P);
  std::printf("perceive: %zu part(s)\n", seen.parts.size());
  double best_angle = 180;
  for (const auto& part : seen.parts) {
    const auto& j = part.joint;
    const double angle =
        std::acos(std::clamp(double(j.axis.dot(hinge.axis)), -1.0, 1.0)) * 180.0 / M_PI;
    std::printf("  %s: %s, axis (%.2f %.2f %.2f), %.1f deg from the hinge, s = %.2f\n",
                part.semantic.c_str(),
                j.type == gmap::JointType::revolute ? "revolute" : "prismatic", j.axis.x(),
                j.axis.y(), j.axis.z(), angle, j.state);
    best_angle = std::min(best_angle, angle);
  }
  const bool ok = accuracy >= 0.98 && diff == 0.0f && seen.parts.size() == 1 && best_angle < 10.0;
  std::printf("%s: accuracy %.3f, reload difference %g, best axis %.1f deg\n", ok ? "ok" : "FAILED",
              accuracy, double(diff), best_angle);
  return ok ? 0 : 1;
}
