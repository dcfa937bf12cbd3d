// gmap::Pipeline::run latency on the demo's default case: storage furniture seed 7, parts ajar
// (s = 0.1), 8192 points rendered by the D435-like Embree camera, "open the left door to 80%",
// ground-truth perception (no trained network is shipped yet), GeometricAffordance contacts.
// Also its most expensive stages alone on the same cloud: the static scene (FCL octree of the
// fixed points) and the whole-plan collision check, with the box-BVH scene beside the octree.
// See benchmarks/README.md ("pipeline") for the figures.
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>

#include "gmap/pipeline.hpp"
#include "gmap/scene.hpp"
#include "gmap/scene/raycast_embree.hpp"

namespace {

using Sample = gmap::scene::PointCloudSample<double>;

/// The demo's default object and view, rendered once.
const Sample& default_sample() {
  static const Sample sample = [] {
    const std::uint64_t seed = 7;
    const auto obj =
        gmap::scene::generate_object<double>(gmap::scene::Category::storage_furniture, seed);
    Eigen::VectorXd s0 = Eigen::VectorXd::Zero(Eigen::Index(obj.joints.size()));
    for (std::size_t j = 0; j < obj.joints.size(); ++j)
      if (gmap::scene::is_movable(obj.joints[j].type)) s0[Eigen::Index(j)] = 0.1;
    const Eigen::VectorXd q = gmap::scene::joint_positions_from_states(obj, s0);
    const auto T_object_link = gmap::scene::forward_kinematics(obj, q);
    const auto [center, radius] = gmap::scene::bounding_sphere(obj, T_object_link);
    gmap::scene::ViewpointRange<double> view;
    view.azimuth_max = 0.35;
    view.elevation_max = 0.5;
    const auto T_camera_object = gmap::scene::random_viewpoint<double>(center, radius, seed, view);
    gmap::scene::EmbreeRaycaster raycaster;
    gmap::scene::PinholeCamera<double> camera;
    gmap::scene::DepthNoise<double> noise;
    gmap::scene::DepthImage image;
    Sample s;
    gmap::scene::render_point_cloud(raycaster, obj, q, T_camera_object, camera, noise, 8192, seed,
                                    image, s);
    return s;
  }();
  return sample;
}

const gmap::Command& default_command() {
  static const gmap::Command c = gmap::Command::parse("open the left door to 80%");
  return c;
}

void BM_PipelineRun(benchmark::State& st) {
  const Sample& sample = default_sample();
  gmap::Pipeline<double, gmap::GroundTruthPerception<double>> pipeline{
      gmap::GroundTruthPerception<double>(sample)};
  pipeline.options().scene.representation =
      st.range(0) ? gmap::SceneRepresentation::octree : gmap::SceneRepresentation::box_bvh;
  st.SetLabel(st.range(0) ? "octree scene" : "box-BVH scene");
  std::size_t found = 0, runs = 0;
  for (auto _ : st) {
    const auto r = pipeline.run(sample.points, default_command());
    found += r.found;
    ++runs;
    benchmark::DoNotOptimize(r.plan.waypoints.data());
  }
  if (found != runs) st.SkipWithError("no collision-free plan: the benchmark's case is broken");
}

/// The static points (all but the commanded part) as an FCL scene, built from the same cloud.
void BM_StaticSceneBuild(benchmark::State& st) {
  const Sample& sample = default_sample();
  gmap::Pipeline<double, gmap::GroundTruthPerception<double>> pipeline{
      gmap::GroundTruthPerception<double>(sample)};
  const auto r = pipeline.run(sample.points, default_command());
  Eigen::VectorXi moving(sample.points.rows());
  for (Eigen::Index i = 0; i < moving.size(); ++i)
    moving[i] = r.perception.part_label[std::size_t(i)] == int(r.part) + 1;
  gmap::StaticSceneOptions<double> options;
  options.representation =
      st.range(0) ? gmap::SceneRepresentation::octree : gmap::SceneRepresentation::box_bvh;
  st.SetLabel(st.range(0) ? "octree" : "box BVH");
  for (auto _ : st) {
    const gmap::StaticScene<double> scene(sample.points, moving, options);
    benchmark::DoNotOptimize(&scene);
  }
}

}  // namespace

BENCHMARK(BM_PipelineRun)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StaticSceneBuild)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
