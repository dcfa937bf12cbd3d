// Shared helpers for the nn/ layer tests: random data, copying weights between layer instances,
// and the finite-difference gradient check (input and every trainable parameter).
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "gmap/backend/cpu.hpp"
#include "gmap/backend/reference.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/testing/num_diff.hpp"

namespace gmap::test_nn {

using Md = RowMatrix<double>;

/// rows×cols uniform in [lo, hi], fixed seed.
template <class Scalar = double>
RowMatrix<Scalar> random_matrix(Eigen::Index rows, Eigen::Index cols, std::uint64_t seed,
                                double lo = -1, double hi = 1) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(lo, hi);
  RowMatrix<Scalar> m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = Scalar(u(rng));
  return m;
}

/// Fills every parameter (trainable or buffer) of `layer` with seeded random values in [lo, hi];
/// entries named *running_var get [0.5, 1.5] (a variance), num_batches_tracked is left alone.
template <class Layer>
void randomize(Layer& layer, std::uint64_t seed, double lo = -0.5, double hi = 0.5) {
  std::mt19937_64 rng(seed);
  for (auto& p : layer.parameters()) {
    const bool var = p.name.find("running_var") != std::string::npos;
    if (p.name.find("num_batches_tracked") != std::string::npos) continue;
    std::uniform_real_distribution<double> u(var ? 0.5 : lo, var ? 1.5 : hi);
    for (Eigen::Index i = 0; i < p.value.size(); ++i)
      p.value.data()[i] = typename std::decay_t<decltype(p.value)>::Scalar(u(rng));
  }
}

/// Copies every parameter value from `src` to `dst` (same architecture; names must agree).
template <class Dst, class Src>
void copy_parameters(Dst& dst, Src& src) {
  auto d = dst.parameters();
  auto s = src.parameters();
  ASSERT_EQ(d.size(), s.size());
  for (std::size_t i = 0; i < d.size(); ++i) {
    ASSERT_EQ(d[i].name, s[i].name);
    ASSERT_EQ(d[i].value.size(), s[i].value.size());
    d[i].value = s[i].value.template cast<typename std::decay_t<decltype(d[i].value)>::Scalar>();
  }
}

/// Central finite-difference check of a layer's backward in double: with a random upstream
/// gradient R, the loss L = Σ y ⊙ R has ∂L/∂x = backward(R) and ∂L/∂θ = θ.grad. Both the input
/// gradient and every trainable parameter's gradient are compared with central differences.
///
/// Tolerance: the FD rounding error is about eps·|L|/h ≈ 4e-11·|L| and the truncation error
/// h²·|L'''|/6 ≈ 1e-11; atol = eps^(1/2)·max(1, |L|) leaves a ~400× margin, rtol = 100·eps^(1/2).
/// @param fwd  callable (layer, x, cache) -> const RowMatrix<double>& running the forward
template <class Layer, class Fwd>
void expect_gradients_match(Layer& layer, Md x, Fwd&& fwd, std::uint64_t seed, double scale = 1.0) {
  typename Layer::Cache cache;
  const Md y0 = fwd(layer, x, cache);
  const Md r = random_matrix(y0.rows(), y0.cols(), seed);
  auto loss = [&] {
    typename Layer::Cache c;
    return fwd(layer, x, c).cwiseProduct(r).sum();
  };
  const double l0 = std::abs(loss());
  const double atol = tol<double>::eps_12() * std::max(1.0, l0) * scale;
  const double rtol = 100 * tol<double>::eps_12() * scale;

  layer.zero_grad();
  fwd(layer, x, cache);
  const Md dx = layer.backward(r, cache);
  const Md dx_num = testing::central_diff_gradient(loss, x);
  auto cx = testing::allclose(dx, dx_num, atol, rtol);
  EXPECT_TRUE(cx.ok) << "input gradient\n" << cx.report;

  std::vector<Md> first;
  for (auto& p : layer.parameters()) {
    if (!p.trainable) continue;
    const Md g = p.grad;
    first.push_back(g);
    const Md g_num = testing::central_diff_gradient(loss, p.value);
    auto cp = testing::allclose(g, g_num, atol, rtol);
    EXPECT_TRUE(cp.ok) << "parameter " << p.name << "\n" << cp.report;
  }
  // Backward accumulates: a second forward/backward doubles every parameter gradient.
  fwd(layer, x, cache);
  layer.backward(r, cache);
  std::size_t i = 0;
  for (auto& p : layer.parameters()) {
    if (!p.trainable) continue;
    auto ca = testing::allclose(Md(p.grad), Md(2 * first[i++]), atol, rtol);
    EXPECT_TRUE(ca.ok) << "accumulation of " << p.name << "\n" << ca.report;
  }
  layer.zero_grad();
  for (auto& p : layer.parameters()) {
    if (p.trainable) {
      EXPECT_EQ(p.grad.cwiseAbs().maxCoeff(), 0.0) << p.name;
    }
  }
}

/// Runs the same forward/backward on two instances (e.g. Reference vs Cpu, or float vs double)
/// and compares outputs, input gradients and parameter gradients: |a − b| ≤ atol + rtol·|b|.
template <class LayerA, class LayerB, class FwdA, class FwdB>
void expect_same_results(LayerA& a, LayerB& b, const Md& x, FwdA&& fa, FwdB&& fb, double atol,
                         double rtol, std::uint64_t seed) {
  using SA = typename LayerA::Matrix::Scalar;
  using SB = typename LayerB::Matrix::Scalar;
  typename LayerA::Cache ca;
  typename LayerB::Cache cb;
  const RowMatrix<SA> xa = x.cast<SA>();
  const RowMatrix<SB> xb = x.cast<SB>();
  const Md ya = fa(a, xa, ca).template cast<double>();
  const Md yb = fb(b, xb, cb).template cast<double>();
  auto cy = testing::allclose(ya, yb, atol, rtol);
  EXPECT_TRUE(cy.ok) << "forward\n" << cy.report;
  const Md r = random_matrix(ya.rows(), ya.cols(), seed);
  a.zero_grad();
  b.zero_grad();
  const Md dxa = a.backward(r.cast<SA>(), ca).template cast<double>();
  const Md dxb = b.backward(r.cast<SB>(), cb).template cast<double>();
  auto cx = testing::allclose(dxa, dxb, atol, rtol);
  EXPECT_TRUE(cx.ok) << "input gradient\n" << cx.report;
  auto pa = a.parameters();
  auto pb = b.parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (std::size_t i = 0; i < pa.size(); ++i) {
    if (!pa[i].trainable) continue;
    auto cp = testing::allclose(Md(pa[i].grad.template cast<double>()),
                                Md(pb[i].grad.template cast<double>()), atol, rtol);
    EXPECT_TRUE(cp.ok) << "parameter " << pa[i].name << "\n" << cp.report;
  }
}

}  // namespace gmap::test_nn
