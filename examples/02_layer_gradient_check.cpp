/*
 * Gradient-checking a layer (STYLE R11).
 *
 * Problem: a hand-written backward pass is easy to get subtly wrong. Check it against central
 * finite differences: for a scalar loss L(x) = Σ y(x) ⊙ R with a fixed random R,
 *   ∂L/∂x_ij ≈ (L(x + h·e_ij) − L(x − h·e_ij)) / 2h,   h = eps^(1/3) ≈ 6e-6 in double,
 * which balances the O(h²) truncation error against the O(eps/h) rounding error.
 * The analytic gradient is layer.backward(R) for the input and p.grad for each parameter p.
 *
 * Here: a pre-norm TransformerBlock (timm/Point-MAE layout) on 2 sequences of 4 tokens.
 */
#include <cstdio>
#include <random>

#include "gmap/backend/reference.hpp"
#include "gmap/nn/transformer_block.hpp"
#include "gmap/testing/num_diff.hpp"

int main() {
  using Block = gmap::nn::TransformerBlock<double>;
  using M = gmap::RowMatrix<double>;
  Block block(/*dim=*/8, /*heads=*/2, /*mlp_ratio=*/2.0);
  block.set_prefix("blocks.0.");
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  for (auto& p : block.parameters())
    for (Eigen::Index i = 0; i < p.value.size(); ++i) p.value.data()[i] = u(rng);
  M x(8, 8), r(8, 8);
  for (Eigen::Index i = 0; i < x.size(); ++i) x.data()[i] = 2 * u(rng), r.data()[i] = 2 * u(rng);

  auto loss = [&] {
    Block::Cache c;
    return block.forward(x, c, /*batch=*/2).cwiseProduct(r).sum();
  };
  Block::Cache cache;
  block.zero_grad();
  block.forward(x, cache, 2);
  const M dx = block.backward(r, cache);

  const double tol = 1e-6;
  bool ok = true;
  auto report = [&](const char* what, const M& analytic, const M& numeric) {
    const auto res = gmap::testing::allclose(analytic, numeric, tol, tol);
    std::printf("%-32s max |analytic - numeric| = %.2e  %s\n", what, res.max_abs_diff,
                res.ok ? "ok" : "MISMATCH");
    ok = ok && res.ok;
  };
  report("input", dx, gmap::testing::central_diff_gradient(loss, x));
  for (auto& p : block.parameters()) {
    const M g = p.grad;
    report(p.name.c_str(), g, gmap::testing::central_diff_gradient(loss, p.value));
  }
  std::printf("%s\n", ok ? "all gradients match" : "gradient check FAILED");
  return ok ? 0 : 1;
}
