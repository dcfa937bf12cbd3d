/*
 * Training a joint-parameter head with Para-Net's objective (eq. 13).
 *
 * Problem: Para-Net maps the separated features of the commanded part (eq. 9) to the joint's
 * type ρ, axis direction o, axis point u and normalized state s (eq. 10), trained with
 *   L = L_type (BCE) + (1 − ρ̂)·L_pos (eq. 11) + L_ori (eq. 12) + L_state (L1).
 * Here the features are synthetic: each sample's true joint (ρ̂, ô, û, ŝ) is mixed by a fixed
 * random matrix into 16 features plus noise, so a small MLP head (16 → 64 → ReLU → 8) can learn
 * to unmix it. The head is trained with AdamW on the eq. 13 loss, the gradients flowing from
 * gmap::loss::joint_parameter_loss_backward into the layers' backward passes.
 *
 * The program checks itself: it fails (exit 1) unless the loss falls below a twentieth of its
 * start, the held-out type accuracy reaches 97% and the mean axis angle drops below 5°.
 */
#include <cmath>
#include <cstdio>
#include <random>

#include "gmap/loss/joint_axis.hpp"
#include "gmap/nn/init.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/relu.hpp"

using M = gmap::RowMatrix<float>;
namespace loss = gmap::loss;

// B random joints and their mixed features (B × 16).
void make_batch(int B, std::mt19937& rng, const M& mix, M& features, loss::JointTargets<float>& t) {
  std::normal_distribution<float> n(0, 1);
  std::uniform_real_distribution<float> u(-1, 1), s(0, 1);
  t = {M(B, 1), M(B, 3), M(B, 3), M(B, 1)};
  M params(B, 8);
  for (int b = 0; b < B; ++b) {
    t.type(b, 0) = s(rng) < 0.5f ? 0.0f : 1.0f;
    for (int j = 0; j < 3; ++j) t.direction(b, j) = n(rng);
    t.direction.row(b) /= t.direction.row(b).norm();
    for (int j = 0; j < 3; ++j) t.position(b, j) = u(rng);
    t.state(b, 0) = s(rng);
    params.row(b) << 2 * t.type(b, 0) - 1, t.direction.row(b), t.position.row(b), t.state(b, 0);
  }
  features = params * mix.transpose();
  for (Eigen::Index i = 0; i < features.size(); ++i) features.data()[i] += 0.01f * n(rng);
}

int main() {
  std::mt19937 rng(7);
  M mix(16, 8);
  std::normal_distribution<float> n(0, 1);
  for (Eigen::Index i = 0; i < mix.size(); ++i) mix.data()[i] = n(rng) / std::sqrt(8.0f);

  gmap::nn::Linear<float> fc1(16, 64), fc2(64, 8);
  fc1.set_prefix("head.0.");
  fc2.set_prefix("head.2.");
  gmap::nn::ReLU<float> relu;
  auto params = fc1.parameters();
  for (auto& p : fc2.parameters()) params.push_back(p);
  std::uint64_t seed = 1;
  for (auto& p : params) {
    if (p.value.rows() > 1 && p.value.cols() > 1)
      gmap::nn::xavier_uniform(p, 1.0, seed++);
    else
      p.value.setZero();
  }
  gmap::nn::AdamW<float> opt(params, {.lr = 3e-3, .weight_decay = 1e-4});

  gmap::nn::Linear<float>::Cache c1, c2;
  gmap::nn::ReLU<float>::Cache cr;
  loss::JointParameters<float> pred, grad;
  loss::JointTargets<float> target;
  M x, dy(256, 8);
  double first = 0, last = 0;
  for (int step = 0; step <= 600; ++step) {
    make_batch(256, rng, mix, x, target);
    // forward: features → head → (type logit, o, u, s)
    const M& y = fc2.forward(relu.forward(fc1.forward(x, c1), cr), c2);
    pred = {y.col(0), y.middleCols(1, 3), y.middleCols(4, 3), y.col(7)};
    const auto l = loss::joint_parameter_loss(pred, target);
    if (step == 0) first = l.total;
    last = l.total;
    if (step % 100 == 0)
      std::printf("step %3d  L = %.4f  (type %.4f  pos %.4f  ori %.4f rad  state %.4f)\n", step,
                  l.total, l.type, l.position, l.orientation, l.state);
    // backward: eq. 13's gradients into the head's output, then through the layers
    grad = {};
    loss::joint_parameter_loss_backward(pred, target, 1.0f, grad);
    dy << grad.type_logit, grad.direction, grad.position, grad.state;
    fc1.zero_grad();
    fc2.zero_grad();
    fc1.backward(relu.backward(fc2.backward(dy, c2), cr), c1);
    opt.step();
  }
  // Held-out evaluation.
  make_batch(1000, rng, mix, x, target);
  const M& y = fc2.forward(relu.forward(fc1.forward(x, c1), cr), c2);
  int correct = 0;
  for (int b = 0; b < 1000; ++b) correct += (y(b, 0) > 0) == (target.type(b, 0) > 0.5f);
  const double angle_deg =
      loss::axis_orientation_loss(M(y.middleCols(1, 3)), target.direction) * 180.0 / M_PI;
  std::printf("held out: type accuracy %.1f%%, mean axis angle %.2f deg, loss %.4f -> %.4f\n",
              correct / 10.0, angle_deg, first, last);
  const bool ok = last < first / 20 && correct >= 970 && angle_deg < 5;
  std::printf("%s\n", ok ? "ok" : "FAILED: the head did not learn");
  return ok ? 0 : 1;
}
