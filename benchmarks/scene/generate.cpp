// Throughput of `gmap-data generate` (issue 5 §7): samples per second for 8192-point clouds
// rendered from 640×480 depth images, whole pipeline per sample (generate the object, build its
// parts' FCL meshes, draw joint states free of intersecting parts and a viewpoint, build the Embree
// scene, ray cast, add noise, sample, convert to the on-disk record; *_Write also writes the sample
// folder), on 1 and 2 threads (one Embree scene per thread, as gmap-data does). Stage benchmarks
// break the time down. There is no other implementation of this pipeline to run side by side (the
// public GMAP reproduction renders with SAPIEN on a GPU).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>

#include "gmap/scene/procedural_generator.hpp"
#include "sample_pipeline.hpp"

using namespace gmap::scene;

namespace {

struct Worker {
  EmbreeRaycaster rc{"threads=1"};
  DepthImage image;
  PointCloudSample<double> sample;
  Eigen::VectorXd q;
  gmap_data::RenderOptions opts;
};

void one_sample(Worker& w, std::uint64_t k, bool write, const std::filesystem::path& dir) {
  const Category c = all_categories[k % all_categories.size()];
  const auto obj = generate_object<double>(c, k / all_categories.size());
  gmap_data::PartCollisions parts(obj);  // as gmap-data builds it, once per object
  if (!gmap_data::make_sample(w.rc, obj, detail::mix_seed(k, 7), w.opts, 0.0, w.image, w.sample,
                              w.q, &parts))
    return;
  const auto rec = gmap_data::to_record(w.sample, obj.name, obj.category, w.q);
  benchmark::DoNotOptimize(rec.points.data());
  if (write) gmap::io::write_sample(dir, "s" + std::to_string(k % 64), rec);
}

void BM_Generate(benchmark::State& state, bool write) {
  Worker w;
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("gmap_bench_" + std::to_string(::getpid()) + "_" + std::to_string(state.thread_index()));
  std::uint64_t k = std::uint64_t(state.thread_index()) * 1000003u;
  for (auto _ : state) one_sample(w, k++, write, dir);
  state.SetItemsProcessed(state.iterations());
  state.counters["samples/s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  if (write) std::filesystem::remove_all(dir);
}
void BM_Generate_InMemory(benchmark::State& s) { BM_Generate(s, false); }
void BM_Generate_Write(benchmark::State& s) { BM_Generate(s, true); }
BENCHMARK(BM_Generate_InMemory)->Threads(1)->Threads(2)->UseRealTime()->MinTime(3.0);
BENCHMARK(BM_Generate_Write)->Threads(1)->Threads(2)->UseRealTime()->MinTime(3.0);

// Stages, one thread, a storage-furniture instance.
struct Stage {
  ArticulatedObject<double> obj = generate_object<double>(Category::storage_furniture, 3);
  Eigen::VectorXd q = joint_positions_from_states(
      obj, Eigen::VectorXd::Constant(Eigen::Index(obj.joints.size()), 0.4));
  std::vector<Eigen::Isometry3d> T = forward_kinematics(obj, q);
  Eigen::Isometry3d T_cam = [&] {
    const auto [c, r] = bounding_sphere(obj, T);
    return random_viewpoint<double>(c, r, 5);
  }();
  PinholeCamera<double> cam;
  EmbreeRaycaster rc{"threads=1"};
  DepthImage image;
};

void BM_Stage_GenerateObject(benchmark::State& state) {
  std::uint64_t k = 0;
  for (auto _ : state)
    benchmark::DoNotOptimize(generate_object<double>(all_categories[k % 8], k++));
}
void BM_Stage_BuildScene(benchmark::State& state) {
  Stage s;
  for (auto _ : state) s.rc.set_object(s.obj, s.T);
}
void BM_Stage_Render640x480(benchmark::State& state) {
  Stage s;
  s.rc.set_object(s.obj, s.T);
  for (auto _ : state) s.rc.render(s.cam, s.T_cam, s.image, 1);
}
void BM_Stage_Noise(benchmark::State& state) {
  Stage s;
  s.rc.set_object(s.obj, s.T);
  s.rc.render(s.cam, s.T_cam, s.image, 1);
  const DepthImage clean = s.image;
  std::uint64_t k = 0;
  for (auto _ : state) {
    state.PauseTiming();
    s.image.depth = clean.depth;
    state.ResumeTiming();
    apply_depth_noise(s.image, DepthNoise<double>{}, s.cam, k++);
  }
}
void BM_Stage_Sample8192(benchmark::State& state) {
  Stage s;
  s.rc.set_object(s.obj, s.T);
  s.rc.render(s.cam, s.T_cam, s.image, 1);
  const auto labels = part_labels(s.obj);
  PointCloudSample<double> out;
  std::uint64_t k = 0;
  for (auto _ : state) sample_point_cloud(s.image, s.cam, labels, 8192, k++, out);
}
// The parts' FCL meshes (once per object in gmap-data) and one draw of joint states free of
// intersecting parts (redrawn while two parts intersect).
void BM_Stage_PartCollisionsBuild(benchmark::State& state) {
  Stage s;
  for (auto _ : state) benchmark::DoNotOptimize(gmap_data::PartCollisions(s.obj).checked_pairs());
}
void BM_Stage_DrawFreeStates(benchmark::State& state) {
  Stage s;
  gmap_data::PartCollisions parts(s.obj);
  detail::Rng rng(11);
  Eigen::VectorXd states(Eigen::Index(s.obj.joints.size()));
  const auto draw = [&](Eigen::VectorXd& st) {
    for (std::size_t j = 0; j < s.obj.joints.size(); ++j)
      st[Eigen::Index(j)] = is_movable(s.obj.joints[j].type) ? rng.uniform() : 0.0;
  };
  std::int64_t draws = 0;
  for (auto _ : state) draws += gmap_data::draw_free_states(s.obj, parts, draw, states);
  state.counters["draws"] = double(draws) / double(state.iterations());
}
BENCHMARK(BM_Stage_GenerateObject);
BENCHMARK(BM_Stage_PartCollisionsBuild);
BENCHMARK(BM_Stage_DrawFreeStates);
BENCHMARK(BM_Stage_BuildScene);
BENCHMARK(BM_Stage_Render640x480);
BENCHMARK(BM_Stage_Noise);
BENCHMARK(BM_Stage_Sample8192);

}  // namespace

BENCHMARK_MAIN();
