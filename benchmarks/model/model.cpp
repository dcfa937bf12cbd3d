// The GMAP network (float): GMAP-B inference, gmap vs the libtorch re-implementation of the same
// network (tests/model/torch_gmap.hpp) in the same binary; gmap's inference per stage with
// analytic FLOP counts; GMAP-Tiny training steps (gmap only). Heap allocations per call are
// counted by malloc/operator-new hooks in this binary. Threads: GMAP_NUM_THREADS for gmap's
// pool, at::set_num_threads with the same number for libtorch. See benchmarks/model/README.md
// for the command line.
#include "model/torch_gmap.hpp"
// torch first: its headers must not see Eigen's macros.
#include <benchmark/benchmark.h>
#include <malloc.h>

#include <atomic>
#include <cstdlib>
#include <functional>
#include <new>
#include <random>
#include <vector>

#include "gmap/geometry/knn.hpp"
#include "gmap/geometry/multi_scale_patches.hpp"
#include "gmap/loss/classification.hpp"
#include "gmap/loss/instance_offset.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/nn/batch_norm.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/optim/adamw.hpp"
#include "gmap/nn/propagation.hpp"
#include "gmap/nn/relu.hpp"

// ---- allocation counting: every malloc-family call of the process (libraries included) while
// `g_counting` is set. glibc's __libc_* entry points do the work.
extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void* __libc_memalign(size_t, size_t);
}
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocs{0};
inline void count() {
  if (g_counting.load(std::memory_order_relaxed)) g_allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace
extern "C" {
void* malloc(size_t n) noexcept {
  count();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) noexcept {
  count();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) noexcept {
  count();
  return __libc_realloc(p, n);
}
void* memalign(size_t a, size_t n) noexcept {
  count();
  return __libc_memalign(a, n);
}
void* aligned_alloc(size_t a, size_t n) noexcept {
  count();
  return __libc_memalign(a, n);
}
int posix_memalign(void** p, size_t a, size_t n) noexcept {
  count();
  *p = __libc_memalign(a, n);
  return *p ? 0 : 12;  // ENOMEM
}
}
// operator new goes through malloc in libstdc++, so it is counted there.

namespace {

namespace model = gmap::model;
using M = gmap::RowMatrix<float>;
using Net = model::Gmap<float>;

int threads() {
  const char* s = std::getenv("GMAP_NUM_THREADS");
  return s ? std::max(1, std::atoi(s)) : 1;
}
struct TorchThreads {
  TorchThreads() {
    at::set_num_threads(threads());
    at::set_num_interop_threads(1);
  }
} torch_threads;

M random_cloud(Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.6f, 0.6f);
  M m(n, 3);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = u(rng);
  return m;
}

constexpr int kAffordPoints = 8;  // "a handful of points", Config::proposals proposals each

/// One GMAP inference: F of the N points, Seg-Net, Para-Net for one part, Afford-Net proposals
/// for kAffordPoints points and the scores of every proposal.
struct Inference {
  model::Config c;
  Net net;
  M X;
  std::vector<int> labels, kappas{1}, action, action_all;
  std::vector<Eigen::Index> points;
  M z, Fp, Fp_all;
  Net::Cache cache;
  model::AffordNet<float>::ProposalCache pc;
  model::AffordNet<float>::ScoreCache sc;

  explicit Inference(const model::Config& cfg)
      : c(cfg), net(cfg, 1), X(random_cloud(cfg.points, 2)) {
    labels.resize(std::size_t(c.points));
    for (Eigen::Index i = 0; i < c.points; ++i) labels[std::size_t(i)] = X(i, 0) > 0.3f ? 1 : 0;
    std::mt19937_64 rng(3);
    for (int i = 0; i < kAffordPoints; ++i) {
      points.push_back(Eigen::Index(i) * 997 % c.points);
      action.push_back(i % 2);
    }
    for (int i = 0; i < kAffordPoints; ++i)
      for (Eigen::Index j = 0; j < c.proposals; ++j) action_all.push_back(action[std::size_t(i)]);
    z = net.afford().sample_noise(kAffordPoints * c.proposals, rng);
    Fp.resize(kAffordPoints, c.feature_dim());
    Fp_all.resize(kAffordPoints * c.proposals, c.feature_dim());
  }
  void run() {
    const M& F = net.features(X, X, cache);
    const auto so = net.seg().forward(F, cache.seg);
    benchmark::DoNotOptimize(so.part->data());
    const auto po = net.para().forward(F, labels, kappas, cache.para);
    benchmark::DoNotOptimize(po.direction->data());
    for (int i = 0; i < kAffordPoints; ++i) Fp.row(i) = F.row(points[std::size_t(i)]);
    const M& R = net.afford().propose(Fp, z, action, pc);
    for (Eigen::Index r = 0; r < Fp_all.rows(); ++r) Fp_all.row(r) = Fp.row(r / c.proposals);
    const M& s = net.afford().score(Fp_all, R, action_all, sc);
    benchmark::DoNotOptimize(s.data());
  }
};

Inference& base_inference() {
  static Inference inf(model::Config::base());
  return inf;
}

void BM_Inference_Gmap(benchmark::State& st) {
  Inference& inf = base_inference();
  inf.run();  // first call: sizes every buffer
  inf.run();
  long allocs = 0, calls = 0;
  for (auto _ : st) {
    g_allocs = 0;
    g_counting = true;
    inf.run();
    g_counting = false;
    allocs += g_allocs;
    ++calls;
  }
  st.counters["allocs_per_call"] = double(allocs) / double(calls);
  st.counters["threads"] = threads();
}

/// The same inference with libtorch's networks on gmap's geometry: gmap's patching and 3-NN
/// search run inside the timed loop too (as in gmap's forward), so both sides do the same work.
void BM_Inference_Torch(benchmark::State& st) {
  Inference& inf = base_inference();
  const model::Config& c = inf.c;
  torch::NoGradGuard ng;
  gmap::test_torch::TorchGmap t(c, inf.net.state_dict(), torch::kFloat32, false);
  t.train(false);
  t.factored(st.range(0) != 0);  // 1: the concatenation convs factored as gmap computes them
  std::vector<gmap::PatchScale> ps;
  for (const auto& s : c.scales) ps.push_back({s.centers, s.neighbors});
  gmap::MultiScalePatches<float> patches;
  gmap::PatchWorkspace<float> ws;
  std::vector<gmap::IndexMatrix> idx(c.scales.size()), own(c.scales.size());
  std::vector<M> d2(c.scales.size()), own_d2(c.scales.size());
  gmap::KnnWorkspace<float> kws;
  auto tz = gmap::test_torch::to_torch(inf.z, torch::kFloat32);
  auto tpoints = torch::tensor(std::vector<int64_t>(inf.points.begin(), inf.points.end()));
  auto once = [&] {
    gmap::multi_scale_patches(inf.X, ps, patches, ws, 0);
    gmap::test_torch::Geometry g;
    g.X = gmap::test_torch::to_torch(inf.X, torch::kFloat32);
    g.Y = g.X;
    for (std::size_t i = 0; i < c.scales.size(); ++i) {
      const auto& L = patches.scales[i];
      gmap::knn(L.centers, inf.X, 3, idx[i], d2[i], kws);
      g.centers.push_back(gmap::test_torch::to_torch(L.centers, torch::kFloat32));
      g.neighbors.push_back(gmap::test_torch::to_torch(L.neighbors, torch::kInt64));
      g.prop_indices.push_back(gmap::test_torch::to_torch(idx[i], torch::kInt64));
    }
    auto F = t.features(g);
    auto so = t.seg(F);
    auto po = t.para(F, inf.labels, inf.kappas);
    auto Fp = F.index_select(0, tpoints);
    auto R = t.propose(Fp, tz, inf.action);
    auto s = t.score(Fp.repeat_interleave(c.proposals, 0), R, inf.action_all);
    benchmark::DoNotOptimize(so.part.data_ptr());
    benchmark::DoNotOptimize(po.direction.data_ptr());
    benchmark::DoNotOptimize(s.data_ptr());
  };
  once();
  once();
  long allocs = 0, calls = 0;
  for (auto _ : st) {
    g_allocs = 0;
    g_counting = true;
    once();
    g_counting = false;
    allocs += g_allocs;
    ++calls;
  }
  st.counters["allocs_per_call"] = double(allocs) / double(calls);
  st.counters["threads"] = threads();
}

// ---- per stage (gmap, base): analytic FLOPs (a multiply-add = 2), reported as GFLOP/s.
// `factored`: the concatenation convs as gmap computes them (the global half once per group or
// once per cloud, nn::MiniPointNet and model::Pfe), else Point-MAE's literal form.
double mini_pointnet_flops(const model::Config& c, bool factored = true) {
  const double groups = double(c.scales[0].centers);
  const double rows = groups * double(c.scales[0].neighbors);
  const double a = double(c.pointnet_a), b = double(c.pointnet_b), cc = double(c.pointnet_c);
  const double per_row = 3 * a + a * b + (factored ? 1 : 2) * b * cc + cc * double(c.scales[0].dim);
  return 2 * rows * per_row + (factored ? 2 * groups * b * cc : 0);
}
double encoder_flops(const model::Config& c) {
  double f = 0;
  for (const auto& s : c.scales) {
    const double t = double(s.centers), d = double(s.dim);
    // qkv 6TC², proj 2TC², MLP 2·2·T·C·rC, QKᵀ and PV 4T²C
    f += double(c.depth) * (8 * t * d * d + 4 * c.mlp_ratio * t * d * d + 4 * t * t * d);
  }
  return f;
}
double merge_pos_flops(const model::Config& c) {
  double f = 0;
  for (std::size_t i = 0; i < c.scales.size(); ++i) {
    const auto& s = c.scales[i];
    f += 2 * double(s.centers) * double(3 * c.pos_hidden + c.pos_hidden * s.dim);
    if (i > 0 && c.token_merge)
      f += 2 * double(s.centers * s.neighbors) * double(c.scales[i - 1].dim * s.dim);
  }
  return f;
}
double propagation_flops(const model::Config& c, double queries) {
  return 2 * queries * 3 * double(c.propagated_dim());
}
double pfe_conv_flops(const model::Config& c, double queries, bool factored = true) {
  double f = 0, in = 2 * double(c.propagated_dim());
  for (std::size_t j = 0; j < c.pfe_dims.size(); ++j) {
    const double d = double(c.pfe_dims[j]);
    if (j == 0 && factored) {  // pool·W_gᵀ, T̂ᵢ·W_fᵢᵀ per scale, 3-NN interpolation of each
      f += 2 * double(c.propagated_dim()) * d;
      for (const auto& s : c.scales) f += 2 * double(s.centers) * double(s.dim) * d;
      f += 2 * queries * 3 * d * double(c.scales.size());
    } else {
      f += 2 * queries * in * d;
    }
    in = d;
  }
  return f;
}
double head_flops(const model::Config& c, double queries) {
  const double d = double(c.feature_dim()), h = double(c.head_hidden);
  const double seg = 2 * queries * (3 * d * h + h * double(1 + c.part_classes + 3));
  const double para = 2 * (5 * 2 * d * h + h * 9);
  const double n = double(kAffordPoints * c.proposals);
  const double afford =
      2 * n * ((d + double(c.noise_dim) + 1) * h + 6 * h) + 2 * n * ((d + 10) * h + h);
  return seg + para + afford;
}

enum Stage { kPatching, kMiniPointNet, kEncoders, kMsfe, kPropagation, kPfeConvs, kPfe, kHeads };

void BM_Stage_Gmap(benchmark::State& st) {
  Inference& inf = base_inference();
  const model::Config& c = inf.c;
  inf.run();
  auto& mc = inf.cache.msfe;
  const double q = double(inf.X.rows());
  double flops = 0;
  std::function<void()> f;
  std::vector<gmap::PatchScale> ps;
  for (const auto& s : c.scales) ps.push_back({s.centers, s.neighbors});
  gmap::MultiScalePatches<float> patches;
  gmap::PatchWorkspace<float> ws;
  model::Msfe<float>::Cache msfe_cache;
  gmap::nn::MiniPointNet<float>::Cache pn;
  std::vector<gmap::nn::TransformerEncoder<float>::Cache> enc(c.scales.size());
  std::vector<gmap::nn::FeaturePropagation<float>::Cache> prop(c.scales.size());
  gmap::nn::FeaturePropagation<float> fp;
  model::Pfe<float>::Cache pfe_cache;
  // PFE convs as standalone layers of the same sizes on a matrix of the same shape.
  std::vector<gmap::nn::Linear<float>> lins;
  std::vector<gmap::nn::BatchNorm1d<float>> bns;
  gmap::nn::ReLU<float> relu;
  std::vector<gmap::nn::Linear<float>::Cache> lc(c.pfe_dims.size());
  std::vector<gmap::nn::BatchNorm1d<float>::Cache> bc(c.pfe_dims.size());
  std::vector<gmap::nn::ReLU<float>::Cache> rc(c.pfe_dims.size());
  M h = M::Random(inf.X.rows(), 2 * c.propagated_dim());
  switch (Stage(st.range(0))) {
    case kPatching:
      f = [&] { gmap::multi_scale_patches(inf.X, ps, patches, ws, 0); };
      break;
    case kMiniPointNet:
      flops = mini_pointnet_flops(c);
      f = [&] {
        inf.net.msfe().pointnet(0).forward(mc.patches.scales[0].relative, pn, c.scales[0].centers);
      };
      break;
    case kEncoders:
      flops = encoder_flops(c);
      f = [&] {
        for (std::size_t i = 0; i < c.scales.size(); ++i)
          inf.net.msfe().encoder(i).forward(mc.scales[i].tokens, enc[i]);
      };
      break;
    case kMsfe:
      flops = mini_pointnet_flops(c) + encoder_flops(c) + merge_pos_flops(c);
      f = [&] { inf.net.msfe().forward(inf.X, msfe_cache, 0); };
      break;
    case kPropagation:
      flops = propagation_flops(c, q);
      f = [&] {
        for (std::size_t i = 0; i < c.scales.size(); ++i)
          fp.forward(inf.X, mc.patches.scales[i].centers, *mc.scales[i].out, 3, prop[i]);
      };
      break;
    case kPfeConvs: {  // the literal form's sizes: a GEMM-rate probe, not what Pfe runs
      flops = pfe_conv_flops(c, q, false);
      Eigen::Index in = 2 * c.propagated_dim();
      for (auto d : c.pfe_dims) {
        lins.emplace_back(in, d);
        bns.emplace_back(d);
        in = d;
      }
      for (auto& b : bns)
        for (auto& p : b.parameters())
          if (p.name.find("running_var") != std::string::npos) p.value.setOnes();
      f = [&] {
        const M* x = &h;
        for (std::size_t j = 0; j < lins.size(); ++j)
          x = &relu.forward(bns[j].forward(lins[j].forward(*x, lc[j]), bc[j]), rc[j]);
      };
      break;
    }
    case kPfe:
      flops = propagation_flops(c, q) + pfe_conv_flops(c, q);
      f = [&] { inf.net.pfe().forward(inf.X, inf.cache.centers, inf.cache.tokens, pfe_cache); };
      break;
    case kHeads:
      flops = head_flops(c, q);
      f = [&] {
        const M& F = *inf.cache.pfe.out;
        inf.net.seg().forward(F, inf.cache.seg);
        inf.net.para().forward(F, inf.labels, inf.kappas, inf.cache.para);
        for (int i = 0; i < kAffordPoints; ++i) inf.Fp.row(i) = F.row(inf.points[std::size_t(i)]);
        const M& R = inf.net.afford().propose(inf.Fp, inf.z, inf.action, inf.pc);
        for (Eigen::Index r = 0; r < inf.Fp_all.rows(); ++r)
          inf.Fp_all.row(r) = inf.Fp.row(r / c.proposals);
        inf.net.afford().score(inf.Fp_all, R, inf.action_all, inf.sc);
      };
      break;
  }
  f();
  f();
  long allocs = 0, calls = 0;
  for (auto _ : st) {
    g_allocs = 0;
    g_counting = true;
    f();
    g_counting = false;
    allocs += g_allocs;
    ++calls;
  }
  st.counters["allocs_per_call"] = double(allocs) / double(calls);
  if (flops > 0) {
    st.counters["GFLOP"] = flops * 1e-9;
    st.counters["GFLOP/s"] =
        benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  }
}

void BM_InferenceFlops(benchmark::State& st) {  // the whole inference's analytic count
  const model::Config c = model::Config::base();
  const double q = double(c.points);
  for (auto _ : st) benchmark::DoNotOptimize(q);
  for (bool factored : {false, true})
    st.counters[factored ? "GFLOP_factored" : "GFLOP_literal"] =
        1e-9 * (mini_pointnet_flops(c, factored) + encoder_flops(c) + merge_pos_flops(c) +
                propagation_flops(c, q) + pfe_conv_flops(c, q, factored) + head_flops(c, q));
}

// ---- GMAP-Tiny training step: forward + backward of Seg-Net's loss (BCE on τ, CE on γ, L1 on
// the instance offsets of movable points) through the trunk, then AdamW.
void BM_TrainStep_Tiny_Gmap(benchmark::State& st) {
  const model::Config c = model::Config::tiny();
  Net net(c, 1);
  net.train(true);
  gmap::nn::AdamW<float> opt(net.parameters());
  const M X = random_cloud(c.points, 7);
  M t(c.points, 1), target(c.points, 3), mask(c.points, 1);
  Eigen::Matrix<int, Eigen::Dynamic, 1> y(c.points);
  for (Eigen::Index i = 0; i < c.points; ++i) {
    const int cls = X(i, 0) > 0.2f ? 1 : (X(i, 1) > 0.3f ? 2 : 0);
    y(i) = cls;
    t(i, 0) = cls ? 1.f : 0.f;
    mask(i, 0) = t(i, 0);
    target.row(i) = -0.5f * X.row(i);
  }
  Net::Cache cache;
  M dmov, dpart, doff, dF;
  auto step = [&] {
    net.zero_grad();
    const M& F = net.features(X, X, cache);
    const auto so = net.seg().forward(F, cache.seg);
    float l = gmap::loss::binary_cross_entropy_with_logits(*so.movable, t) +
              gmap::loss::cross_entropy(*so.part, y) +
              gmap::loss::instance_offset_loss(*so.offset, target, mask);
    benchmark::DoNotOptimize(l);
    dmov.setZero(c.points, 1);
    dpart.setZero(c.points, c.part_classes);
    doff.setZero(c.points, 3);
    gmap::loss::binary_cross_entropy_with_logits_backward(*so.movable, t, 1.f, dmov);
    gmap::loss::cross_entropy_backward(*so.part, y, 1.f, dpart);
    gmap::loss::instance_offset_loss_backward(*so.offset, target, mask, 1.f, doff);
    const M& g = net.seg().backward(dmov, dpart, doff, cache.seg);
    net.features_backward(g, cache);
    opt.step();
  };
  step();
  step();
  long allocs = 0, calls = 0;
  for (auto _ : st) {
    g_allocs = 0;
    g_counting = true;
    step();
    g_counting = false;
    allocs += g_allocs;
    ++calls;
  }
  st.counters["samples/s"] = benchmark::Counter(1, benchmark::Counter::kIsIterationInvariantRate);
  st.counters["allocs_per_step"] = double(allocs) / double(calls);
}

}  // namespace

BENCHMARK(BM_Inference_Gmap)->MinWarmUpTime(1.0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Inference_Torch)
    ->ArgName("factored")
    ->Arg(0)
    ->Arg(1)
    ->MinWarmUpTime(1.0)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_Stage_Gmap)
    ->ArgName("stage")
    ->DenseRange(0, 7)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_InferenceFlops)->Iterations(1);
BENCHMARK(BM_TrainStep_Tiny_Gmap)->MinWarmUpTime(1.0)->Unit(benchmark::kMillisecond)->UseRealTime();
