// Shared helpers of the model/ tests: a micro config that runs in milliseconds, random clouds,
// and a finite-difference check of every trainable tensor of a network (a random subset of its
// entries) against the accumulated analytic gradients.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>
#include <string>

#include "gmap/model/config.hpp"
#include "gmap/nn/parameter.hpp"

namespace gmap::test_model {

using Md = RowMatrix<double>;

/// A GMAP small enough for finite differences: 64 points, three scales of width 16, one block.
inline model::Config micro_config() {
  model::Config c;
  c.points = 64;
  c.scales = {{16, 8, 16}, {8, 4, 16}, {4, 4, 16}};
  c.depth = 1;
  c.heads = 2;
  c.mlp_ratio = 2.0;
  c.pointnet_a = 8;
  c.pointnet_b = 8;
  c.pointnet_c = 16;
  c.pos_hidden = 8;
  c.pfe_dims = {16, 8};
  c.head_hidden = 8;
  c.noise_dim = 2;
  c.proposals = 4;
  c.min_instance_points = 1;
  return c;
}

/// n × 3 points uniform in [−1, 1]³, fixed seed.
template <class Scalar = double>
RowMatrix<Scalar> random_cloud(Eigen::Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  RowMatrix<Scalar> m(n, 3);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = Scalar(u(rng));
  return m;
}

/// Checks ∂loss/∂θ of every trainable parameter on up to `per_tensor` random entries by central
/// differences (h = 1e-6, double). `loss()` runs a forward and returns the scalar; `grads()`
/// zeroes the gradients and runs forward + backward once. Tolerance: |g − g_num| ≤ 1e-6 +
/// 1e-4·|g_num| (FD error ≈ ε|L|/h + h²|L'''| ≈ 1e-10, so a wrong chain-rule term, which is O(|g|),
/// cannot pass; the margin covers the max-pool and ReLU kinks a step might cross).
inline void expect_parameter_gradients(std::vector<nn::Parameter<double>> params,
                                       const std::function<double()>& loss,
                                       const std::function<void()>& grads, int per_tensor = 6,
                                       std::uint64_t seed = 7) {
  grads();
  std::mt19937_64 rng(seed);
  int checked = 0, failed = 0;
  for (auto& p : params) {
    if (!p.trainable || p.value.size() == 0) continue;
    const Md g = p.grad;
    std::uniform_int_distribution<Eigen::Index> pick(0, p.value.size() - 1);
    for (int t = 0; t < per_tensor; ++t) {
      const Eigen::Index k = pick(rng);
      double& v = p.value.data()[k];
      const double v0 = v, h = 1e-6;
      v = v0 + h;
      const double lp = loss();
      v = v0 - h;
      const double lm = loss();
      v = v0;
      const double num = (lp - lm) / (2 * h), ana = g.data()[k];
      ++checked;
      if (std::abs(num - ana) > 1e-6 + 1e-4 * std::abs(num)) {
        ++failed;
        ADD_FAILURE() << p.name << "[" << k << "]: analytic " << ana << " numeric " << num;
      }
    }
  }
  EXPECT_GT(checked, 0);
  EXPECT_EQ(failed, 0) << "of " << checked << " entries";
}

}  // namespace gmap::test_model
