// Parity with libtorch (Debian's libtorch-dev; a test oracle only): the same weights and inputs
// through gmap's layers and through torch's modules/ops, comparing forward outputs, input
// gradients, parameter gradients and BatchNorm running statistics. Weights go torch -> gmap by
// state_dict name (named_parameters + named_buffers), so these tests also check that a
// state_dict produced by libtorch loads unchanged.
//
// Tolerance: double throughout, |a − b| ≤ atol + rtol·|b| with atol = rtol = 64·eps^(3/4)
// (≈ 1.2e-10): both sides compute the same formulas in a different summation order, so the
// differences are a few hundred ulps of O(1) values. One float check per composite layer uses
// eps_12 of float.
#include <torch/torch.h>
// torch first: its headers define macros that must not see Eigen's.
#include <gtest/gtest.h>

#include "gmap/nn.hpp"
#include "layer_check.hpp"

namespace nn = gmap::nn;
using gmap::test_nn::Md;
using gmap::test_nn::random_matrix;

namespace {

const double kTol = 64 * gmap::tol<double>::eps_34();

torch::Tensor to_torch(const Md& m) {
  return torch::from_blob(const_cast<double*>(m.data()), {m.rows(), m.cols()},
                          torch::TensorOptions().dtype(torch::kFloat64))
      .clone();
}
Md to_eigen(const torch::Tensor& t0) {
  torch::Tensor t = t0.detach().to(torch::kFloat64).contiguous();
  if (t.dim() == 1) t = t.reshape({1, t.size(0)});
  if (t.dim() == 3) t = t.reshape({t.size(0), t.size(1) * t.size(2)});
  Md m(t.size(0), t.size(1));
  std::memcpy(m.data(), t.data_ptr<double>(), sizeof(double) * std::size_t(m.size()));
  return m;
}
gmap::io::Tensor to_io(const torch::Tensor& t0) {
  torch::Tensor t = t0.detach().to(torch::kFloat64).contiguous();
  gmap::io::Tensor out;
  out.dtype = gmap::io::DType::F64;
  for (auto s : t.sizes()) out.shape.push_back(s);
  out.values.assign(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
  return out;
}
/// The module's state_dict (parameters and buffers) as a gmap TensorMap with a prefix.
gmap::io::TensorMap state_dict(const torch::nn::Module& m, const std::string& prefix = "") {
  gmap::io::TensorMap w;
  for (const auto& p : m.named_parameters()) w[prefix + p.key()] = to_io(p.value());
  for (const auto& b : m.named_buffers()) w[prefix + b.key()] = to_io(b.value());
  return w;
}
void expect_close(const Md& a, const torch::Tensor& b, const std::string& what, double tol = kTol) {
  auto r = gmap::testing::allclose(a, to_eigen(b), tol, tol);
  EXPECT_TRUE(r.ok) << what << "\n" << r.report;
}
/// Seeded uniform fill of every parameter of a torch module (in place, no grad).
void fill_uniform(torch::nn::Module& m, double lo, double hi) {
  torch::NoGradGuard g;
  for (auto& p : m.parameters()) p.uniform_(lo, hi);
}
/// gmap parameter `name` of `layer` (by full name).
template <class Layer>
Md grad_of(Layer& layer, const std::string& name) {
  for (auto& p : layer.parameters())
    if (p.name == name) return p.grad;
  ADD_FAILURE() << "no parameter " << name;
  return Md();
}

/// timm's Attention written with torch ops (B sequences of T tokens).
torch::Tensor torch_attention(const torch::Tensor& x, torch::nn::Linear qkv, torch::nn::Linear proj,
                              int64_t heads, int64_t batch) {
  const int64_t n = x.size(0), c = x.size(1), t = n / batch, d = c / heads;
  auto q_k_v = qkv->forward(x).reshape({batch, t, 3, heads, d}).permute({2, 0, 3, 1, 4});
  auto q = q_k_v[0], k = q_k_v[1], v = q_k_v[2];
  auto attn = torch::softmax(torch::matmul(q, k.transpose(-2, -1)) / std::sqrt(double(d)), -1);
  auto o = torch::matmul(attn, v).transpose(1, 2).reshape({n, c});
  return proj->forward(o);
}

struct TorchBlock : torch::nn::Module {
  TorchBlock(int64_t c, int64_t h, int64_t hidden) : heads(h) {
    norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
    attn = register_module("attn", std::make_shared<torch::nn::Module>());
    qkv = attn->register_module("qkv", torch::nn::Linear(c, 3 * c));
    proj = attn->register_module("proj", torch::nn::Linear(c, c));
    norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
    mlp = register_module("mlp", std::make_shared<torch::nn::Module>());
    fc1 = mlp->register_module("fc1", torch::nn::Linear(c, hidden));
    fc2 = mlp->register_module("fc2", torch::nn::Linear(hidden, c));
  }
  torch::Tensor forward(const torch::Tensor& x, int64_t batch) {
    auto x1 = x + torch_attention(norm1->forward(x), qkv, proj, heads, batch);
    return x1 + fc2->forward(torch::gelu(fc1->forward(norm2->forward(x1))));
  }
  int64_t heads;
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  std::shared_ptr<torch::nn::Module> attn, mlp;
  torch::nn::Linear qkv{nullptr}, proj{nullptr}, fc1{nullptr}, fc2{nullptr};
};

/// Runs gmap's forward and backward with upstream gradient r and compares with torch's autograd
/// of sum(y ⊙ r): output, input gradient and every trainable parameter's gradient by name.
template <class Layer, class Fwd>
void compare(Layer& layer, torch::nn::Module& tmod, const Md& x, Fwd&& fwd,
             const std::function<torch::Tensor(const torch::Tensor&)>& tfwd, std::uint64_t seed,
             const std::string& prefix = "") {
  typename Layer::Cache cache;
  const Md y = fwd(layer, x, cache);
  const Md r = random_matrix(y.rows(), y.cols(), seed);
  layer.zero_grad();
  const Md dx = layer.backward(r, cache);
  torch::Tensor tx = to_torch(x).requires_grad_(true);
  tmod.zero_grad();
  torch::Tensor ty = tfwd(tx);
  (ty * to_torch(r)).sum().backward();
  expect_close(y, ty, "forward");
  expect_close(dx, tx.grad(), "input gradient");
  for (const auto& p : tmod.named_parameters())
    expect_close(grad_of(layer, prefix + p.key()), p.value().grad(), "gradient of " + p.key());
}

auto fwd = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c); };

}  // namespace

TEST(TorchParity, Linear) {
  torch::manual_seed(1);
  torch::nn::Linear t(torch::nn::LinearOptions(7, 5));
  t->to(torch::kFloat64);
  nn::Linear<double> g(7, 5);
  g.load(state_dict(*t));
  compare(
      g, *t, random_matrix(9, 7, 2), fwd, [&](const torch::Tensor& x) { return t->forward(x); }, 3);
}

TEST(TorchParity, Conv1dKernelOneIsLinearOverPoints) {
  torch::manual_seed(2);
  torch::nn::Conv1d t(torch::nn::Conv1dOptions(3, 6, 1));
  t->to(torch::kFloat64);
  nn::Linear<double> g(3, 6);
  g.load(state_dict(*t));  // weight (6, 3, 1)
  // torch layout (1, C, N): N points as columns; gmap: N × C.
  auto tf = [&](const torch::Tensor& x) { return t->forward(x.t().unsqueeze(0)).squeeze(0).t(); };
  compare(g, *t, random_matrix(10, 3, 4), fwd, tf, 5);
}

TEST(TorchParity, LayerNorm) {
  torch::manual_seed(3);
  torch::nn::LayerNorm t(torch::nn::LayerNormOptions({16}).eps(1e-5));
  t->to(torch::kFloat64);
  fill_uniform(*t, -1, 1);
  nn::LayerNorm<double> g(16);
  g.load(state_dict(*t));
  compare(
      g, *t, random_matrix(6, 16, 6, -2, 2), fwd,
      [&](const torch::Tensor& x) { return t->forward(x); }, 7);
}

TEST(TorchParity, BatchNorm1dTrainAndEval) {
  for (bool train : {true, false}) {
    torch::manual_seed(4);
    torch::nn::BatchNorm1d t(torch::nn::BatchNorm1dOptions(8));
    t->to(torch::kFloat64);
    fill_uniform(*t, -1, 1);
    {
      torch::NoGradGuard ng;
      t->running_mean.uniform_(-0.5, 0.5);
      t->running_var.uniform_(0.5, 1.5);
    }
    nn::BatchNorm1d<double> g(8);
    g.load(state_dict(*t));
    g.train(train);
    t->train(train);
    compare(
        g, *t, random_matrix(12, 8, 8, -2, 2), fwd,
        [&](const torch::Tensor& x) { return t->forward(x); }, 9);
    expect_close(g.running_mean(), t->running_mean, "running_mean");
    expect_close(g.running_var(), t->running_var, "running_var");
    EXPECT_EQ(double(g.num_batches_tracked()), t->num_batches_tracked.item<double>());
  }
}

TEST(TorchParity, Gelu) {
  nn::GELU<double> g;
  torch::nn::Functional t([](const torch::Tensor& x) { return torch::gelu(x); });
  compare(
      g, *t, random_matrix(5, 9, 10, -4, 4), fwd,
      [](const torch::Tensor& x) { return torch::gelu(x); }, 11);
}

TEST(TorchParity, MultiHeadAttentionBatched) {
  torch::manual_seed(5);
  torch::nn::Module t;
  auto qkv = t.register_module("qkv", torch::nn::Linear(24, 72));
  auto proj = t.register_module("proj", torch::nn::Linear(24, 24));
  t.to(torch::kFloat64);
  nn::MultiHeadAttention<double> g(24, 4);
  g.load(state_dict(t));
  auto f = [](auto& l, const auto& x, auto& c) -> const auto& { return l.forward(x, c, 2); };
  compare(
      g, t, random_matrix(2 * 7, 24, 12), f,
      [&](const torch::Tensor& x) { return torch_attention(x, qkv, proj, 4, 2); }, 13);
}

TEST(TorchParity, PreNormTransformerBlock) {
  torch::manual_seed(6);
  auto t = std::make_shared<TorchBlock>(32, 4, 128);
  t->to(torch::kFloat64);
  nn::TransformerBlock<double> g(32, 4, 4.0);
  g.load(state_dict(*t, "blocks.0."), "blocks.0.");
  compare(
      g, *t, random_matrix(10, 32, 14), fwd,
      [&](const torch::Tensor& x) { return t->forward(x, 1); }, 15, "blocks.0.");
  // The float layer against the double torch oracle.
  nn::TransformerBlock<float> gf(32, 4, 4.0);
  gf.load(state_dict(*t, "blocks.0."), "blocks.0.");
  const Md x = random_matrix(10, 32, 14);
  nn::TransformerBlock<float>::Cache c;
  const Md y = gf.forward(x.cast<float>(), c).cast<double>();
  torch::NoGradGuard ng;
  expect_close(y, t->forward(to_torch(x), 1), "float forward", gmap::tol<float>::eps_12());
}

TEST(TorchParity, MiniPointNetTrainAndEval) {
  for (bool train : {true, false}) {
    torch::manual_seed(7);
    const int64_t a = 8, b = 12, c = 16, C = 10, G = 3, K = 6;
    torch::nn::Sequential first(torch::nn::Conv1d(torch::nn::Conv1dOptions(3, a, 1)),
                                torch::nn::BatchNorm1d(a), torch::nn::ReLU(),
                                torch::nn::Conv1d(torch::nn::Conv1dOptions(a, b, 1)));
    torch::nn::Sequential second(torch::nn::Conv1d(torch::nn::Conv1dOptions(2 * b, c, 1)),
                                 torch::nn::BatchNorm1d(c), torch::nn::ReLU(),
                                 torch::nn::Conv1d(torch::nn::Conv1dOptions(c, C, 1)));
    torch::nn::Module t;
    t.register_module("first_conv", first);
    t.register_module("second_conv", second);
    t.to(torch::kFloat64);
    t.train(train);
    {
      torch::NoGradGuard ng;
      for (auto& kv : t.named_buffers())
        if (kv.key().find("running_var") != std::string::npos)
          kv.value().uniform_(0.5, 1.5);
        else if (kv.key().find("running_mean") != std::string::npos)
          kv.value().uniform_(-0.3, 0.3);
    }
    nn::MiniPointNet<double> g(C, a, b, c);
    g.load(state_dict(t));
    g.train(train);
    // Point-MAE's Encoder.forward: (G, K, 3) -> (G, 3, K) -> ... -> (G, C).
    auto tf = [&](const torch::Tensor& x) {
      auto p = x.reshape({G, K, 3}).transpose(2, 1);
      auto f = first->forward(p);
      auto fg = std::get<0>(torch::max(f, 2, true));
      auto h = torch::cat({fg.expand({-1, -1, K}), f}, 1);
      auto z = second->forward(h);
      return std::get<0>(torch::max(z, 2, false));
    };
    auto f = [](auto& l, const auto& x, auto& cc) -> const auto& { return l.forward(x, cc, 3); };
    compare(g, t, random_matrix(G * K, 3, 16), f, tf, 17);
  }
}
