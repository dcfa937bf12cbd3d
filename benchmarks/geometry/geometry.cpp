// Geometry benchmarks (issue 2 §5): FPS, KNN (build + query), feature propagation and the
// paper's three-scale patching, float, with explicit thread counts (1 and 2), side by side with
// the anchors: a plain classic FPS loop, nanoflann (build + query) and, behind CMake options,
// PCL's FarthestPointSampling and Open3D's FarthestPointDownSample.
// Run: bench_geometry --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "gmap/geometry.hpp"
#ifdef GMAP_HAS_NANOFLANN
#include "gmap/geometry/knn_nanoflann.hpp"
#endif
#if defined(GMAP_BENCH_PCL) || defined(GMAP_BENCH_OPEN3D)
#include "fps_anchors.hpp"
#endif

namespace {

using Cloud = gmap::RowMatrix<float>;

/// Points on the faces of a cabinet-sized box, plus a shelf: the 2-D-manifold shape of scans.
Cloud cabinet(Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::uniform_int_distribution<int> face(0, 6);
  const float half[3] = {0.4f, 0.3f, 0.8f};
  Cloud P(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int f = face(rng);
    for (int c = 0; c < 3; ++c) P(i, c) = u(rng) * half[c];
    if (f < 6)
      P(i, f / 2) = (f % 2 ? 1.f : -1.f) * half[f / 2];
    else
      P(i, 2) = 0.1f;  // shelf
  }
  return P;
}

// ---- FPS ----
void BM_Fps_gmap(benchmark::State& st) {
  const Eigen::Index n = st.range(0), S = st.range(1);
  const bool prune = st.range(2) != 0;
  Cloud P = cabinet(n, 1);
  gmap::FpsWorkspace<float> ws;
  gmap::IndexVector I;
  gmap::farthest_point_sampling(P, S, 0, I, ws, {prune});
  for (auto _ : st) {
    gmap::farthest_point_sampling(P, S, 0, I, ws, {prune});
    benchmark::DoNotOptimize(I.data());
  }
}
BENCHMARK(BM_Fps_gmap)
    ->ArgNames({"N", "S", "prune"})
    ->Args({8192, 512, 0})
    ->Args({8192, 512, 1})
    ->Args({8192, 2048, 0})
    ->Args({8192, 2048, 1})
    ->Args({65536, 4096, 0})
    ->Args({65536, 4096, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// The anchor: the classic FPS loop as usually written (AoS points, scalar argmax).
void classic_fps(const Cloud& P, Eigen::Index S, std::vector<float>& d, std::vector<int>& out) {
  const Eigen::Index n = P.rows();
  d.assign(std::size_t(n), std::numeric_limits<float>::infinity());
  out.resize(std::size_t(S));
  int last = 0;
  out[0] = 0;
  for (Eigen::Index s = 1; s < S; ++s) {
    const float px = P(last, 0), py = P(last, 1), pz = P(last, 2);
    int best = 0;
    float bestd = -1;
    for (Eigen::Index i = 0; i < n; ++i) {
      const float dx = P(i, 0) - px, dy = P(i, 1) - py, dz = P(i, 2) - pz;
      const float di = std::min(d[std::size_t(i)], dx * dx + dy * dy + dz * dz);
      d[std::size_t(i)] = di;
      if (di > bestd) {
        bestd = di;
        best = int(i);
      }
    }
    last = best;
    out[std::size_t(s)] = best;
  }
}
void BM_Fps_classic_loop(benchmark::State& st) {
  const Eigen::Index n = st.range(0), S = st.range(1);
  Cloud P = cabinet(n, 1);
  std::vector<float> d;
  std::vector<int> out;
  for (auto _ : st) {
    classic_fps(P, S, d, out);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_Fps_classic_loop)
    ->ArgNames({"N", "S"})
    ->Args({8192, 512})
    ->Args({8192, 2048})
    ->Args({65536, 4096})
    ->Unit(benchmark::kMillisecond);

#if defined(GMAP_BENCH_PCL) || defined(GMAP_BENCH_OPEN3D)
/// PCL (factory make_pcl_fps) or Open3D (make_open3d_fps), same cloud and seed as gmap's.
template <std::unique_ptr<anchors::FpsAnchor> (*Make)(const float*, long)>
void BM_Fps_anchor(benchmark::State& st) {
  Cloud P = cabinet(st.range(0), 1);
  auto fps = Make(P.data(), long(P.rows()));
  for (auto _ : st) fps->run(long(st.range(1)));
}
#endif
#ifdef GMAP_BENCH_PCL
BENCHMARK_TEMPLATE(BM_Fps_anchor, anchors::make_pcl_fps)
    ->Name("BM_Fps_pcl")
    ->ArgNames({"N", "S"})
    ->Args({8192, 512})
    ->Args({8192, 2048})
    ->Args({65536, 4096})
    ->Unit(benchmark::kMillisecond);
#endif
#ifdef GMAP_BENCH_OPEN3D
BENCHMARK_TEMPLATE(BM_Fps_anchor, anchors::make_open3d_fps)
    ->Name("BM_Fps_open3d")
    ->ArgNames({"N", "S"})
    ->Args({8192, 512})
    ->Args({8192, 2048})
    ->Args({65536, 4096})
    ->Unit(benchmark::kMillisecond);
#endif

// ---- KNN: FPS centres of the cloud as queries, build + query timed together ----
/// The queries: nq FPS centres of P, or (more queries than points) a denser scan of the object.
Cloud knn_queries(const Cloud& P, Eigen::Index nq) {
  if (nq > P.rows()) return cabinet(nq, 5);
  const auto idx = gmap::farthest_point_sampling(P, nq);
  Cloud Q(nq, 3);
  for (Eigen::Index j = 0; j < nq; ++j) Q.row(j) = P.row(idx(j));
  return Q;
}
void BM_Knn_gmap(benchmark::State& st) {
  const Eigen::Index n = st.range(0), nq = st.range(1), K = st.range(2);
  const auto policy = gmap::KnnPolicy(st.range(3));
  const unsigned threads = unsigned(st.range(4));
  Cloud P = cabinet(n, 2);
  const Cloud Q = knn_queries(P, nq);
  gmap::KnnWorkspace<float> ws;
  gmap::IndexMatrix I;
  Cloud D;
  gmap::knn(P, Q, K, I, D, ws, {policy, threads});
  for (auto _ : st) {
    gmap::knn(P, Q, K, I, D, ws, {policy, threads});
    benchmark::DoNotOptimize(I.data());
  }
}
// policy: 0 automatic, 1 brute force, 2 grid
BENCHMARK(BM_Knn_gmap)
    ->ArgNames({"N", "Q", "K", "policy", "threads"})
    ->Args({8192, 512, 32, 0, 1})
    ->Args({8192, 512, 32, 0, 2})
    ->Args({8192, 512, 32, 1, 1})
    ->Args({8192, 512, 32, 2, 1})
    ->Args({65536, 2048, 16, 0, 1})
    ->Args({65536, 2048, 16, 0, 2})
    ->Args({65536, 2048, 16, 1, 1})
    ->Args({65536, 2048, 16, 2, 1})
    ->Args({512, 8192, 3, 1, 1})  // the propagation search: 8192 queries in 512 sources
    ->Args({512, 8192, 3, 2, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

#ifdef GMAP_HAS_NANOFLANN
void BM_Knn_nanoflann(benchmark::State& st) {
  const Eigen::Index n = st.range(0), nq = st.range(1), K = st.range(2);
  Cloud P = cabinet(n, 2);
  auto idx = gmap::farthest_point_sampling(P, nq);
  Cloud Q(nq, 3);
  for (Eigen::Index j = 0; j < nq; ++j) Q.row(j) = P.row(idx(j));
  gmap::IndexMatrix I;
  Cloud D;
  for (auto _ : st) {
    gmap::NanoflannKnn<float> tree(P);  // build
    tree.query(Q, K, I, D);             // query
    benchmark::DoNotOptimize(I.data());
  }
}
BENCHMARK(BM_Knn_nanoflann)
    ->ArgNames({"N", "Q", "K"})
    ->Args({8192, 512, 32})
    ->Args({65536, 2048, 16})
    ->Unit(benchmark::kMillisecond);
#endif

// ---- feature propagation: #Q ← #S with C channels, K = 3 ----
void BM_FeaturePropagation_gmap(benchmark::State& st) {
  const Eigen::Index nq = st.range(0), ns = st.range(1), C = st.range(2);
  const unsigned threads = unsigned(st.range(3));
  Cloud Q = cabinet(nq, 3);
  auto idx = gmap::farthest_point_sampling(Q, ns);
  Cloud S(ns, 3);
  for (Eigen::Index j = 0; j < ns; ++j) S.row(j) = Q.row(idx(j));
  Cloud Fs = Cloud::Random(ns, C);
  gmap::FeaturePropagationWorkspace<float> ws;
  Cloud F;
  gmap::FeaturePropagationOptions<float> opt;
  opt.threads = threads;
  gmap::feature_propagation(Q, S, Fs, F, 3, ws, opt);
  for (auto _ : st) {
    gmap::feature_propagation(Q, S, Fs, F, 3, ws, opt);
    benchmark::DoNotOptimize(F.data());
  }
}
BENCHMARK(BM_FeaturePropagation_gmap)
    ->ArgNames({"Q", "S", "C", "threads"})
    ->Args({8192, 512, 384, 1})
    ->Args({8192, 512, 384, 2})
    ->Args({65536, 4096, 128, 1})
    ->Args({65536, 4096, 128, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

#ifdef GMAP_HAS_NANOFLANN
/// The anchor: nanoflann 3-NN (build + query) and the PointNet++ weighted sum, preallocated.
void BM_FeaturePropagation_nanoflann(benchmark::State& st) {
  const Eigen::Index nq = st.range(0), ns = st.range(1), C = st.range(2);
  Cloud Q = cabinet(nq, 3);
  auto idx = gmap::farthest_point_sampling(Q, ns);
  Cloud S(ns, 3);
  for (Eigen::Index j = 0; j < ns; ++j) S.row(j) = Q.row(idx(j));
  Cloud Fs = Cloud::Random(ns, C);
  Cloud F(nq, C);
  gmap::IndexMatrix I;
  Cloud D;
  for (auto _ : st) {
    gmap::NanoflannKnn<float> tree(S);
    tree.query(Q, 3, I, D);
    for (Eigen::Index q = 0; q < nq; ++q) {
      float w[3], sum = 0;
      for (int k = 0; k < 3; ++k) sum += (w[k] = 1.f / (D(q, k) + 1e-8f));
      F.row(q) = (w[0] / sum) * Fs.row(I(q, 0)) + (w[1] / sum) * Fs.row(I(q, 1)) +
                 (w[2] / sum) * Fs.row(I(q, 2));
    }
    benchmark::DoNotOptimize(F.data());
  }
}
BENCHMARK(BM_FeaturePropagation_nanoflann)
    ->ArgNames({"Q", "S", "C"})
    ->Args({8192, 512, 384})
    ->Args({65536, 4096, 128})
    ->Unit(benchmark::kMillisecond);
#endif

// ---- the paper's full three-scale patching (eq. 2) of 8192 points ----
void BM_MultiScalePatches_gmap(benchmark::State& st) {
  const unsigned threads = unsigned(st.range(0));
  Cloud P = cabinet(8192, 4);
  gmap::MultiScalePatches<float> out;
  gmap::PatchWorkspace<float> ws;
  const std::vector<gmap::PatchScale> scales{{512, 32}, {256, 8}, {64, 8}};
  gmap::multi_scale_patches(P, scales, out, ws, 0, threads);
  for (auto _ : st) {
    gmap::multi_scale_patches(P, scales, out, ws, 0, threads);
    benchmark::DoNotOptimize(out.scales[2].neighbors.data());
  }
}
BENCHMARK(BM_MultiScalePatches_gmap)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

/// Grid occupancy sweep (points per cell of the bounding box), to pick the automatic default.
void BM_Knn_grid_occupancy(benchmark::State& st) {
  const Eigen::Index n = st.range(0), nq = st.range(1), K = st.range(2);
  Cloud P = cabinet(n, 2);
  const Cloud Q = knn_queries(P, nq);
  gmap::KnnWorkspace<float> ws;
  gmap::IndexMatrix I;
  Cloud D;
  gmap::KnnOptions opt{gmap::KnnPolicy::grid, 1, st.range(3)};
  gmap::knn(P, Q, K, I, D, ws, opt);
  for (auto _ : st) {
    gmap::knn(P, Q, K, I, D, ws, opt);
    benchmark::DoNotOptimize(I.data());
  }
}
BENCHMARK(BM_Knn_grid_occupancy)
    ->ArgNames({"N", "Q", "K", "occ"})
    ->ArgsProduct({{8192}, {512}, {32}, {2, 4, 8, 16, 32, 64}})
    ->ArgsProduct({{65536}, {2048}, {16}, {2, 4, 8, 16, 32}})
    ->ArgsProduct({{512}, {8192}, {3}, {1, 2, 4, 8}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

BENCHMARK_MAIN();
