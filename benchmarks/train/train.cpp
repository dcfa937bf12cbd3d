// gmap-train's stages per sample, on a real dataset folder written by gmap-data (default
// datasets/procedural, or $GMAP_BENCH_DATA): the data loader's work (read a sample, augment,
// resample, normalize, targets — what the background thread must do faster than the trainer
// consumes), Afford-Net's labels (gmap::InteractionOracle on 16 contacts), a GMAP-Tiny seg+para
// training example (forward + backward) and an evaluation example (segment + Para-Net). There is
// no other implementation of these stages to run beside them; the figure that matters is the
// loader's rate against the trainer's (benchmarks/README.md).
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <random>

#include "afford_labels.hpp"
#include "data_loader.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/model/objectives.hpp"

namespace {

const std::vector<std::filesystem::path>& samples() {
  static const std::vector<std::filesystem::path> s = [] {
    const char* env = std::getenv("GMAP_BENCH_DATA");
    const std::string dir = env ? env : "datasets/procedural";
    if (!std::filesystem::exists(std::filesystem::path(dir) / "train.txt")) {
      std::fprintf(stderr,
                   "bench_train: %s/train.txt does not exist; generate the dataset (gmap-data "
                   "generate, see data/weights/README.md) or set GMAP_BENCH_DATA\n",
                   dir.c_str());
      std::exit(1);
    }
    return gmap_train::list_samples({dir}, "train");
  }();
  return s;
}

gmap_train::Example example(std::size_t i, const gmap::model::Config& c, bool augment) {
  gmap_train::Augment a;
  a.enabled = augment;
  std::mt19937_64 rng(i);
  const auto r = gmap::io::read_sample(samples()[i % samples().size()]);
  return gmap_train::make_example(r, c.points, c, a, rng);
}

void BM_LoaderExample(benchmark::State& st) {
  const auto c = gmap::model::Config::tiny();
  std::size_t i = 0;
  for (auto _ : st) benchmark::DoNotOptimize(example(i++, c, true));
  st.counters["samples/s"] =
      benchmark::Counter(double(st.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LoaderExample)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_AffordLabels(benchmark::State& st) {
  const auto c = gmap::model::Config::tiny();
  std::vector<gmap_train::Example> ex;
  for (std::size_t i = 0; i < 16; ++i) ex.push_back(example(i, c, true));
  std::size_t i = 0;
  for (auto _ : st) {
    std::mt19937_64 rng(i);
    benchmark::DoNotOptimize(gmap_train::afford_queries(ex[i++ % ex.size()], {}, rng));
  }
  st.counters["samples/s"] =
      benchmark::Counter(double(st.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_AffordLabels)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_SegParaTrainExample_Tiny(benchmark::State& st) {
  const auto c = gmap::model::Config::tiny();
  gmap::model::Gmap<float> net(c, 0);
  net.train(true);
  gmap::model::Gmap<float>::Cache cache;
  std::vector<gmap_train::Example> ex;
  for (std::size_t i = 0; i < 4; ++i) ex.push_back(example(i, c, true));
  std::size_t i = 0;
  for (auto _ : st) {
    const auto& e = ex[i++ % ex.size()];
    const auto& F = net.features(e.Y, e.Y, cache);
    gmap::RowMatrix<float> dF = gmap::RowMatrix<float>::Zero(F.rows(), F.cols());
    const auto so = net.seg().forward(F, cache.seg);
    auto sl = gmap::model::seg_loss(so, e.seg);
    dF += net.seg().backward(sl.dmovable, sl.dpart, sl.doffset, cache.seg);
    if (!e.kappas.empty()) {
      const auto po = net.para().forward(F, e.labels, e.kappas, cache.para);
      auto pl = gmap::model::para_loss(po, e.para);
      dF += net.para().backward(pl.grad, cache.para);
    }
    net.features_backward(dF, cache);
  }
  st.counters["samples/s"] =
      benchmark::Counter(double(st.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SegParaTrainExample_Tiny)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_EvalExample_Tiny(benchmark::State& st) {
  const auto c = gmap::model::Config::tiny();
  gmap::model::Gmap<float> net(c, 0);
  net.train(false);
  std::vector<gmap_train::Example> ex;
  for (std::size_t i = 0; i < 4; ++i) ex.push_back(example(i, c, false));
  std::size_t i = 0;
  for (auto _ : st) {
    const auto& e = ex[i++ % ex.size()];
    const auto seg = net.segment(e.frame.to_input(e.Y));
    if (!e.kappas.empty()) {
      gmap::model::SegmentationOutput<float> truth = seg;
      truth.part_label = e.labels;
      benchmark::DoNotOptimize(net.estimate_joints(truth, e.kappas));
    }
  }
  st.counters["samples/s"] =
      benchmark::Counter(double(st.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EvalExample_Tiny)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
