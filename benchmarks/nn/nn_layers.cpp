// gmap nn layers vs libtorch, side by side (float). Threads: GMAP_NUM_THREADS for gmap's pool;
// libtorch gets torch::set_num_threads with the same number. See benchmarks/nn/README.md for the
// command line (OpenMP OpenBLAS for libtorch, OPENBLAS_CORETYPE/OPENBLAS_L2_SIZE unset).
#include <torch/torch.h>
// torch first: its headers must not see Eigen's macros.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <random>
#include <vector>

#include "gmap/nn.hpp"

namespace {

using M = gmap::RowMatrix<float>;

int threads() {
  const char* s = std::getenv("GMAP_NUM_THREADS");
  return s ? std::max(1, std::atoi(s)) : 1;
}
struct TorchThreads {
  TorchThreads() {
    torch::set_num_threads(threads());
    torch::set_num_interop_threads(1);
  }
} torch_threads;

M random(Eigen::Index r, Eigen::Index c, unsigned seed, float scale = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-scale, scale);
  M m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}
template <class Layer>
void randomize(Layer& l, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  for (auto& p : l.parameters()) {
    const bool var = p.name.find("running_var") != std::string::npos;
    for (Eigen::Index i = 0; i < p.value.size(); ++i) p.value.data()[i] = var ? 1.0f : u(rng);
  }
}
double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}
torch::Tensor to_torch(const M& m) {
  return torch::from_blob(const_cast<float*>(m.data()), {m.rows(), m.cols()}).clone();
}
void set_flops(benchmark::State& s, double flops) {
  s.counters["GFLOP/s"] =
      benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
double attention_flops(double t, double c) {
  return 2 * t * c * 3 * c + 4 * t * t * c + 2 * t * c * c;
}
double block_flops(double t, double c) { return attention_flops(t, c) + 16 * t * c * c; }
double pointnet_flops(double n) { return 2 * n * (3 * 128 + 128 * 256 + 512 * 512 + 512 * 384); }

torch::Tensor torch_attention(const torch::Tensor& x, torch::nn::Linear qkv, torch::nn::Linear proj,
                              int64_t heads) {
  const int64_t t = x.size(0), c = x.size(1), d = c / heads;
  auto q_k_v = qkv->forward(x).reshape({t, 3, heads, d}).permute({1, 2, 0, 3});
  auto attn = torch::softmax(
      torch::matmul(q_k_v[0], q_k_v[1].transpose(-2, -1)) * (1.0 / std::sqrt(double(d))), -1);
  return proj->forward(torch::matmul(attn, q_k_v[2]).transpose(0, 1).reshape({t, c}));
}
struct TorchBlock : torch::nn::Module {
  TorchBlock(int64_t c, int64_t h) : heads(h) {
    norm1 = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
    qkv = register_module("qkv", torch::nn::Linear(c, 3 * c));
    proj = register_module("proj", torch::nn::Linear(c, c));
    norm2 = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c})));
    fc1 = register_module("fc1", torch::nn::Linear(c, 4 * c));
    fc2 = register_module("fc2", torch::nn::Linear(4 * c, c));
  }
  torch::Tensor forward(const torch::Tensor& x) {
    auto x1 = x + torch_attention(norm1->forward(x), qkv, proj, heads);
    return x1 + fc2->forward(torch::gelu(fc1->forward(norm2->forward(x1))));
  }
  int64_t heads;
  torch::nn::LayerNorm norm1{nullptr}, norm2{nullptr};
  torch::nn::Linear qkv{nullptr}, proj{nullptr}, fc1{nullptr}, fc2{nullptr};
};

// GEMM C = A·op(B), A: m×k; op(B) = B (k×n) or, for the Linear shapes, Bᵀ with B: n×k
// (x·Wᵀ). Arguments {m, n, k, transpose_b}.
struct GemmArgs {
  int m, n, k;
  bool tb;
  explicit GemmArgs(const benchmark::State& s)
      : m(int(s.range(0))), n(int(s.range(1))), k(int(s.range(2))), tb(s.range(3) != 0) {}
};
// gmap's product: backend::Cpu::gemm (the packed AVX-512 GEMM in this -march=native build).
void BM_Gemm_Gmap(benchmark::State& s) {
  const GemmArgs g(s);
  M a = random(g.m, g.k, 1), b = g.tb ? random(g.n, g.k, 2) : random(g.k, g.n, 2), c(g.m, g.n);
  for (auto _ : s) {
    gmap::backend::Cpu::gemm(a, false, b, g.tb, 1.0f, 0.0f, c);
    benchmark::DoNotOptimize(c.data());
  }
  set_flops(s, 2.0 * g.m * g.n * g.k);
}
// Eigen's GEMM split by rows of C over gmap's pool (what backend::Cpu did before its own GEMM).
void BM_Gemm_Eigen(benchmark::State& s) {
  const GemmArgs g(s);
  M a = random(g.m, g.k, 1), b = g.tb ? random(g.n, g.k, 2) : random(g.k, g.n, 2), c(g.m, g.n);
  for (auto _ : s) {
    gmap::parallel_for(g.m, [&](std::ptrdiff_t r0, std::ptrdiff_t r1, unsigned) {
      if (g.tb)
        c.middleRows(r0, r1 - r0).noalias() = a.middleRows(r0, r1 - r0) * b.transpose();
      else
        c.middleRows(r0, r1 - r0).noalias() = a.middleRows(r0, r1 - r0) * b;
    });
    benchmark::DoNotOptimize(c.data());
  }
  set_flops(s, 2.0 * g.m * g.n * g.k);
}
void BM_Gemm_Torch(benchmark::State& s) {
  const GemmArgs g(s);
  auto a = torch::rand({g.m, g.k}), c = torch::empty({g.m, g.n});
  auto b = g.tb ? torch::rand({g.n, g.k}) : torch::rand({g.k, g.n});
  for (auto _ : s) {
    torch::mm_out(c, a, g.tb ? b.t() : b);
    benchmark::DoNotOptimize(c.data_ptr());
  }
  set_flops(s, 2.0 * g.m * g.n * g.k);
}

void BM_Attention_Gmap(benchmark::State& s) {
  const int t = int(s.range(0)), c = int(s.range(1)), h = int(s.range(2));
  gmap::nn::MultiHeadAttention<float> mha(c, h);
  randomize(mha, 1);
  const M x = random(t, c, 2);
  decltype(mha)::Cache cache;
  for (auto _ : s) benchmark::DoNotOptimize(mha.forward(x, cache).data());
  set_flops(s, attention_flops(t, c));
}
void BM_Attention_Torch(benchmark::State& s) {
  const int t = int(s.range(0)), c = int(s.range(1)), h = int(s.range(2));
  torch::NoGradGuard ng;
  torch::nn::Linear qkv(c, 3 * c), proj(c, c);
  auto x = to_torch(random(t, c, 2));
  for (auto _ : s) benchmark::DoNotOptimize(torch_attention(x, qkv, proj, h).data_ptr());
  set_flops(s, attention_flops(t, c));
}

void BM_Block_Gmap(benchmark::State& s) {
  gmap::nn::TransformerBlock<float> block(384, 6, 4.0);
  randomize(block, 3);
  const M x = random(512, 384, 4);
  decltype(block)::Cache cache;
  for (auto _ : s) benchmark::DoNotOptimize(block.forward(x, cache).data());
  set_flops(s, block_flops(512, 384));
}
void BM_Block_Torch(benchmark::State& s) {
  torch::NoGradGuard ng;
  TorchBlock block(384, 6);
  auto x = to_torch(random(512, 384, 4));
  for (auto _ : s) benchmark::DoNotOptimize(block.forward(x).data_ptr());
  set_flops(s, block_flops(512, 384));
}
// Training mode (block.train()). Argument 1: the default cache, which then keeps the attention
// probabilities (6 MiB); 0: Cache::keep_for_backward(false), the memory-saving option (the
// backward recomputes them).
void BM_BlockForwardBackward_Gmap(benchmark::State& s) {
  gmap::nn::TransformerBlock<float> block(384, 6, 4.0);
  randomize(block, 3);
  block.train();
  const M x = random(512, 384, 4), dy = random(512, 384, 5);
  decltype(block)::Cache cache;
  if (s.range(0) == 0) cache.keep_for_backward(false);
  s.SetLabel(s.range(0) ? "train, keep P" : "train, recompute P");
  for (auto _ : s) {
    block.forward(x, cache);
    benchmark::DoNotOptimize(block.backward(dy, cache).data());
  }
  set_flops(s, 3 * block_flops(512, 384));
}
// The ratio of the third target, forward+backward over forward, measured so that the
// VM's drift (over 10% between runs minutes apart) cancels: every iteration times one forward
// in evaluation mode (inference) and then one training-mode forward+backward, both with the one
// cache an application would keep, and the counters are the medians of each over the run and
// their ratio. Argument as for BM_BlockForwardBackward_Gmap. `ratio` divides by the inference
// forward (the stricter reading of the target); `ratio_train` divides by the training forward
// that the forward+backward itself runs (PyTorch's "backward ≈ 2× forward" reading).
void BM_BlockBackwardRatio_Gmap(benchmark::State& s) {
  using clock = std::chrono::steady_clock;
  gmap::nn::TransformerBlock<float> block(384, 6, 4.0);
  randomize(block, 3);
  const M x = random(512, 384, 4), dy = random(512, 384, 5);
  decltype(block)::Cache cache;
  if (s.range(0) == 0) cache.keep_for_backward(false);
  s.SetLabel(s.range(0) ? "train, keep P" : "train, recompute P");
  std::vector<double> forward_ms, train_forward_ms, both_ms;
  for (auto _ : s) {
    block.train(false);
    const auto t0 = clock::now();
    benchmark::DoNotOptimize(block.forward(x, cache).data());
    const auto t1 = clock::now();
    block.train();
    benchmark::DoNotOptimize(block.forward(x, cache).data());
    const auto t_mid = clock::now();
    benchmark::DoNotOptimize(block.backward(dy, cache).data());
    const auto t2 = clock::now();
    forward_ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    train_forward_ms.push_back(std::chrono::duration<double, std::milli>(t_mid - t1).count());
    both_ms.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
  }
  const double f = median(forward_ms), ft = median(train_forward_ms), fb = median(both_ms);
  s.counters["forward_ms"] = f;
  s.counters["fwd_bwd_ms"] = fb;
  s.counters["ratio"] = fb / f;
  s.counters["ratio_train"] = fb / ft;
}
// The issue's first two targets in their relative form ("attention >= 85% and the block >= 80%
// of the GEMM ceiling"), measured so that the VM's phases cancel. Every iteration times
// OpenBLAS's 1024^3 SGEMM through libtorch (the ceiling the issue names, tuned as in README.md),
// then gmap's 1024^3 GEMM (backend::Cpu::gemm), gmap's attention forward (T=512, C=384, 6 heads)
// and gmap's ViT-S block forward. The counters are the medians of each over the run, the two
// ceilings' GFLOP/s, and each layer's rate as a fraction of each ceiling in the same iterations.
// Run it with OMP_WAIT_POLICY=PASSIVE (README.md): by default OpenBLAS's OpenMP threads keep
// spinning after each call and halve the speed of the gmap call that follows them.
void BM_TargetsVsCeiling_Gmap(benchmark::State& s) {
  using clock = std::chrono::steady_clock;
  gmap::nn::MultiHeadAttention<float> mha(384, 6);
  randomize(mha, 1);
  gmap::nn::TransformerBlock<float> block(384, 6, 4.0);
  randomize(block, 3);
  const M xa = random(512, 384, 2), xb = random(512, 384, 4);
  decltype(mha)::Cache attention_cache;
  decltype(block)::Cache block_cache;
  const M a = random(1024, 1024, 8), b = random(1024, 1024, 9);
  M c(1024, 1024);
  auto ta = to_torch(a), tb = to_torch(b), tc = torch::empty({1024, 1024});
  std::vector<double> blas_ms, gemm_ms, attention_ms, block_ms;
  const auto since = [](clock::time_point t0, clock::time_point t1) {
    return std::chrono::duration<double, std::milli>(t1 - t0).count();
  };
  for (auto _ : s) {
    const auto t0 = clock::now();
    torch::mm_out(tc, ta, tb);
    benchmark::DoNotOptimize(tc.data_ptr());
    const auto t1 = clock::now();
    gmap::backend::Cpu::gemm(a, false, b, false, 1.0f, 0.0f, c);
    benchmark::DoNotOptimize(c.data());
    const auto t3 = clock::now();
    benchmark::DoNotOptimize(mha.forward(xa, attention_cache).data());
    const auto t4 = clock::now();
    benchmark::DoNotOptimize(block.forward(xb, block_cache).data());
    const auto t5 = clock::now();
    blas_ms.push_back(since(t0, t1));
    gemm_ms.push_back(since(t1, t3));
    attention_ms.push_back(since(t3, t4));
    block_ms.push_back(since(t4, t5));
  }
  const auto rate = [](double flops, double ms) { return flops / ms * 1e-6; };  // GFLOP/s
  const double gemm_flops = 2.0 * 1024 * 1024 * 1024;
  const double blas = rate(gemm_flops, median(blas_ms)), gemm = rate(gemm_flops, median(gemm_ms));
  const double at_ms = median(attention_ms), bl_ms = median(block_ms);
  const double at = rate(attention_flops(512, 384), at_ms), bl = rate(block_flops(512, 384), bl_ms);
  s.counters["openblas_GFLOPs"] = blas;
  s.counters["gmap_gemm_GFLOPs"] = gemm;
  s.counters["attention_ms"] = at_ms;
  s.counters["block_ms"] = bl_ms;
  s.counters["attention_of_openblas"] = at / blas;
  s.counters["block_of_openblas"] = bl / blas;
  s.counters["attention_of_gmap_gemm"] = at / gemm;
  s.counters["block_of_gmap_gemm"] = bl / gemm;
}
void BM_BlockForwardBackward_Torch(benchmark::State& s) {
  TorchBlock block(384, 6);
  auto x = to_torch(random(512, 384, 4)).requires_grad_(true);
  auto dy = to_torch(random(512, 384, 5));
  for (auto _ : s) {
    auto y = block.forward(x);
    y.backward(dy);
    benchmark::DoNotOptimize(x.grad().data_ptr());
  }
  set_flops(s, 3 * block_flops(512, 384));
}

void BM_MiniPointNet_Gmap(benchmark::State& s) {
  const int g = 512, k = 32;
  gmap::nn::MiniPointNet<float> net(384);
  randomize(net, 6);
  const M x = random(g * k, 3, 7);
  // One cache for the whole run, as an application keeps it: a fresh one per repetition spends
  // most of its first call faulting in ~280 MB of activations (~12 µs per 4 KiB page here).
  static decltype(net)::Cache cache;
  for (auto _ : s) benchmark::DoNotOptimize(net.forward(x, cache, g).data());
  set_flops(s, pointnet_flops(g * k));
}
void BM_MiniPointNet_Torch(benchmark::State& s) {
  const int64_t g = 512, k = 32;
  torch::NoGradGuard ng;
  torch::nn::Sequential first(torch::nn::Conv1d(torch::nn::Conv1dOptions(3, 128, 1)),
                              torch::nn::BatchNorm1d(128), torch::nn::ReLU(),
                              torch::nn::Conv1d(torch::nn::Conv1dOptions(128, 256, 1)));
  torch::nn::Sequential second(torch::nn::Conv1d(torch::nn::Conv1dOptions(512, 512, 1)),
                               torch::nn::BatchNorm1d(512), torch::nn::ReLU(),
                               torch::nn::Conv1d(torch::nn::Conv1dOptions(512, 384, 1)));
  first->eval();
  second->eval();
  auto x = to_torch(random(g * k, 3, 7)).reshape({g, k, 3});
  for (auto _ : s) {
    auto f = first->forward(x.transpose(2, 1));
    auto fg = std::get<0>(torch::max(f, 2, true));
    auto z = second->forward(torch::cat({fg.expand({-1, -1, k}), f}, 1));
    benchmark::DoNotOptimize(std::get<0>(torch::max(z, 2, false)).data_ptr());
  }
  set_flops(s, pointnet_flops(g * k));
}

}  // namespace

#define GMAP_GEMM_SHAPES                    \
  Args({1024, 1024, 1024, 0})               \
      ->Args({512, 1152, 384, 1}) /* qkv */ \
      ->Args({512, 1536, 384, 1}) /* fc1 */ \
      ->Args({512, 384, 1536, 1}) /* fc2 */ \
      ->Unit(benchmark::kMillisecond)
BENCHMARK(BM_Gemm_Gmap)->GMAP_GEMM_SHAPES;
BENCHMARK(BM_Gemm_Eigen)->GMAP_GEMM_SHAPES;
BENCHMARK(BM_Gemm_Torch)->GMAP_GEMM_SHAPES;
// A warm-up before the timed iterations (here and for MiniPointNet): the first call of a fresh
// cache touches its memory for the first time (~12 µs per 4 KiB page on this VM, a second per
// call for MiniPointNet's 16384-row activations), and slow cases run few iterations.
BENCHMARK(BM_Attention_Gmap)
    ->MinWarmUpTime(1.0)
    ->Args({512, 384, 6})
    ->Args({256, 384, 6})
    ->Args({2048, 256, 8})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Attention_Torch)
    ->MinWarmUpTime(1.0)
    ->Args({512, 384, 6})
    ->Args({256, 384, 6})
    ->Args({2048, 256, 8})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Block_Gmap)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Block_Torch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BlockForwardBackward_Gmap)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BlockForwardBackward_Torch)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BlockBackwardRatio_Gmap)
    ->Arg(0)
    ->Arg(1)
    ->MinWarmUpTime(0.5)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TargetsVsCeiling_Gmap)->MinWarmUpTime(1.0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MiniPointNet_Gmap)->MinWarmUpTime(2.0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MiniPointNet_Torch)->MinWarmUpTime(2.0)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
