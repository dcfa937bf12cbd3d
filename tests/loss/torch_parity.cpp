// Parity of gmap's losses with libtorch (Debian's libtorch-dev, a test oracle only): torch's own
// binary_cross_entropy_with_logits and cross_entropy, and eq. 11, 12, 15 and the Chamfer
// distance written with torch ops (cdist, acos, asin) whose gradients come from autograd.
// Double throughout; tolerance 64·eps^(3/4) (≈ 1.2e-10): the same quantities summed in another
// order, a few hundred ulps of O(1) values.
#include <torch/torch.h>
// torch first: its headers define macros that must not see Eigen's.
#include <gtest/gtest.h>

#include <cstring>

#include "gmap/loss.hpp"
#include "loss_check.hpp"

namespace {

using gmap::test_loss::Md;
using gmap::test_loss::uniform;
namespace loss = gmap::loss;
namespace F = torch::nn::functional;

const double kTol = 64 * gmap::tol<double>::eps_34();

torch::Tensor to_torch(const Md& m, bool grad = false) {
  return torch::from_blob(const_cast<double*>(m.data()), {m.rows(), m.cols()},
                          torch::TensorOptions().dtype(torch::kFloat64))
      .clone()
      .requires_grad_(grad);
}
Md to_eigen(const torch::Tensor& t0) {
  torch::Tensor t = t0.detach().contiguous().reshape({t0.size(0), -1});
  Md m(t.size(0), t.size(1));
  std::memcpy(m.data(), t.data_ptr<double>(), sizeof(double) * std::size_t(m.size()));
  return m;
}
void expect_close(const Md& a, const torch::Tensor& b, const char* what) {
  const auto r = gmap::testing::allclose(a, to_eigen(b), kTol, kTol);
  EXPECT_TRUE(r.ok) << what << "\n" << r.report;
}

TEST(LossTorchParity, BinaryCrossEntropyWithLogits) {
  const Md z = uniform(64, 1, 1, -8, 8), t = uniform(64, 1, 2, 0, 1);
  auto tz = to_torch(z, true);
  auto l = F::binary_cross_entropy_with_logits(tz, to_torch(t));
  l.backward();
  EXPECT_NEAR(loss::binary_cross_entropy_with_logits(z, t), l.item<double>(), kTol);
  Md dz;
  loss::binary_cross_entropy_with_logits_backward(z, t, 1.0, dz);
  expect_close(dz, tz.grad(), "dz");
}

TEST(LossTorchParity, CrossEntropyWithIgnoredRows) {
  const Md z = uniform(80, 6, 3, -5, 5);
  Eigen::VectorXi y(80);
  std::mt19937 rng(4);
  std::uniform_int_distribution<int> u(-1, 5);
  for (int i = 0; i < 80; ++i) y(i) = u(rng);
  auto ty = torch::empty({80}, torch::kLong);
  for (int i = 0; i < 80; ++i) ty[i] = y(i) < 0 ? -100 : y(i);  // torch's ignore_index
  auto tz = to_torch(z, true);
  auto l = F::cross_entropy(tz, ty);
  l.backward();
  EXPECT_NEAR(loss::cross_entropy(z, y), l.item<double>(), kTol);
  Md dz;
  loss::cross_entropy_backward(z, y, 1.0, dz);
  expect_close(dz, tz.grad(), "dz");
}

TEST(LossTorchParity, AxisPositionAndOrientation) {
  const Md u = uniform(16, 3, 5), uh = uniform(16, 3, 6), oh = uniform(16, 3, 7),
           o = uniform(16, 3, 8);
  auto tu = to_torch(u, true), to = to_torch(o, true);
  auto e = to_torch(oh);
  e = e / e.norm(2, 1, true);
  auto w = tu - to_torch(uh);
  auto p = w - (w * e).sum(1, true) * e;
  auto lpos = p.norm(2, 1).mean();
  lpos.backward();
  auto n = to / to.norm(2, 1, true);
  auto lori = torch::acos((n * e).sum(1)).mean();  // arccos: torch's own formula
  lori.backward();
  EXPECT_NEAR(loss::axis_position_loss(u, uh, oh), lpos.item<double>(), kTol);
  EXPECT_NEAR(loss::axis_orientation_loss(o, oh), lori.item<double>(), 1e-12);
  Md du, dout;
  loss::axis_position_loss_backward(u, uh, oh, 1.0, du);
  loss::axis_orientation_loss_backward(o, oh, 1.0, dout);
  expect_close(du, tu.grad(), "du");
  // arccos' gradient −1/√(1 − c²) loses digits as c → ±1: 1e-9 for these random angles.
  const auto r = gmap::testing::allclose(dout, to_eigen(to.grad()), 1e-9, 1e-9);
  EXPECT_TRUE(r.ok) << "do\n" << r.report;
}

TEST(LossTorchParity, MinOfNAngle) {
  const int B = 5, n = 7;
  Md P = uniform(B * n, 9, 9), R = uniform(B, 9, 10), r(B, 1);
  P *= 0.3;  // keep ‖P − R‖ / (2√2) < 1, away from the cap
  R *= 0.3;
  r << 1, 0, 1, 0.5, 1;
  auto tp = to_torch(P, true);
  auto d = (tp.reshape({B, n, 9}) - to_torch(R).reshape({B, 1, 9})).norm(2, 2);
  auto theta = 2 * torch::asin(d / (2 * std::sqrt(2.0)));
  auto l = (std::get<0>(theta.min(1)) * to_torch(r).reshape({B})).mean();
  l.backward();
  EXPECT_NEAR(loss::min_of_n_rotation_loss(P, R, r, n), l.item<double>(), kTol);
  Md g;
  loss::min_of_n_rotation_loss_backward(P, R, r, n, loss::RotationDistance::angle, 1.0, g);
  expect_close(g, tp.grad().reshape({B * n, 9}), "dproposals");
}

TEST(LossTorchParity, ChamferBothNorms) {
  const int G = 4, k = 10, m = 8;
  const Md P = uniform(G * k, 3, 11), Q = uniform(G * m, 3, 12);
  for (bool sq : {true, false}) {
    auto tp = to_torch(P, true);
    auto D = torch::cdist(tp.reshape({G, k, 3}), to_torch(Q).reshape({G, m, 3}));
    if (sq) D = D.pow(2);
    auto l = (std::get<0>(D.min(2)).mean(1) + std::get<0>(D.min(1)).mean(1)).mean();
    l.backward();
    const auto norm = sq ? loss::ChamferNorm::squared : loss::ChamferNorm::euclidean;
    EXPECT_NEAR(loss::chamfer_distance(P, k, Q, m, norm), l.item<double>(), kTol);
    Md g;
    loss::chamfer_distance_backward(P, k, Q, m, norm, 1.0, g);
    expect_close(g, tp.grad(), sq ? "dP squared" : "dP euclidean");
  }
}

}  // namespace
