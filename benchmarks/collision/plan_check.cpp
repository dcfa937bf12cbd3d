// Collision check of a 100-waypoint door-opening plan against a static cloud of 8192 points
// (issue 4 §7): scene build, check, and the whole (build + check), with 1 and 2 threads; the
// octree and the box-BVH representations side by side; and, as the baseline, conservative
// advancement driven by FCL's exact distance query (the textbook method).
#include <benchmark/benchmark.h>

#include <random>
#include <vector>

#include "gmap/collision.hpp"

namespace {

using S = double;
using Iso3 = Eigen::Transform<S, 3, Eigen::Isometry>;
using Points = Eigen::Matrix<S, Eigen::Dynamic, 3, Eigen::RowMajor>;

// 8192 points on a cabinet's shell (back, sides, top, bottom) around a door hinged about z at
// the origin, door width 0.5 m; the door itself is the moving part and not in the cloud.
const Points& cloud() {
  static const Points P = [] {
    std::mt19937 rng(42);
    std::uniform_real_distribution<S> u(0, 1);
    Points Q(8192, 3);
    for (int i = 0; i < 8192; ++i) {
      const S a = u(rng), b = u(rng);
      Eigen::Vector3d p;
      switch (i % 5) {
        case 0:
          p << -0.05 + 0.6 * a, -0.42, -0.4 + 0.8 * b;
          break;  // back
        case 1:
          p << -0.05, -0.42 + 0.4 * a, -0.4 + 0.8 * b;
          break;  // left side
        case 2:
          p << 0.55, -0.42 + 0.4 * a, -0.4 + 0.8 * b;
          break;  // right side
        case 3:
          p << -0.05 + 0.6 * a, -0.42 + 0.4 * b, 0.4;
          break;  // top
        default:
          p << -0.05 + 0.6 * a, -0.42 + 0.4 * b, -0.4;
          break;  // bottom
      }
      Q.row(i) = p.transpose();
    }
    return Q;
  }();
  return P;
}

// The gripper on the handle (x 0.43, y 0.06), approach −y, and the door opened by 90° in 100
// waypoints over 2 s.
void door_plan(std::vector<Iso3>& poses, std::vector<S>& times) {
  Eigen::Matrix3d R;
  R.col(0) << 0, 0, -1;
  R.col(1) << 1, 0, 0;
  R.col(2) << 0, -1, 0;
  Iso3 T0 = Iso3::Identity();
  T0.linear() = R;
  T0.translation() << 0.43, 0.06, 0;
  for (int i = 0; i < 100; ++i) {
    const S t = S(i) / 99;
    Iso3 M = Iso3::Identity();
    M.linear() = Eigen::AngleAxisd(t * M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    poses.push_back(M * T0);
    times.push_back(2 * t);
  }
}

gmap::StaticSceneOptions<S> scene_options(int rep) {
  gmap::StaticSceneOptions<S> o;
  o.representation = rep ? gmap::SceneRepresentation::box_bvh : gmap::SceneRepresentation::octree;
  return o;
}

// Args: representation (0 octree, 1 box BVH).
void BM_SceneBuild(benchmark::State& state) {
  const auto o = scene_options(int(state.range(0)));
  for (auto _ : state) {
    gmap::StaticScene<S> scene(cloud(), o);
    benchmark::DoNotOptimize(scene.object());
  }
}
BENCHMARK(BM_SceneBuild)->ArgName("bvh")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Args: representation, threads, clearance (0/1).
void BM_Check(benchmark::State& state) {
  const gmap::StaticScene<S> scene(cloud(), scene_options(int(state.range(0))));
  const gmap::Gripper<S> gripper;
  gmap::PlanCheckOptions<S> o;
  o.threads = unsigned(state.range(1));
  o.clearance = state.range(2) != 0;
  const gmap::PlanChecker<S> checker(scene, gripper, o);
  std::vector<Iso3> poses;
  std::vector<S> times;
  door_plan(poses, times);
  gmap::PlanCheckResult<S> r;
  for (auto _ : state) {
    r = checker.check(poses, times);
    benchmark::DoNotOptimize(r);
  }
  state.counters["free"] = r.collision_free;
  state.counters["clearance_mm"] = 1e3 * r.min_clearance;
  state.counters["queries"] = double(r.queries);
}
BENCHMARK(BM_Check)
    ->ArgNames({"bvh", "threads", "clearance"})
    ->ArgsProduct({{0, 1}, {1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

// The whole check: scene build (octree) + checker + check. Args: threads, clearance.
void BM_Whole(benchmark::State& state) {
  const gmap::Gripper<S> gripper;
  gmap::PlanCheckOptions<S> o;
  o.threads = unsigned(state.range(0));
  o.clearance = state.range(1) != 0;
  std::vector<Iso3> poses;
  std::vector<S> times;
  door_plan(poses, times);
  for (auto _ : state) {
    const gmap::StaticScene<S> scene(cloud(), scene_options(0));
    const gmap::PlanChecker<S> checker(scene, gripper, o);
    auto r = checker.check(poses, times);
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_Whole)
    ->ArgNames({"threads", "clearance"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// Baseline: conservative advancement on FCL's exact (unpruned) distance, τ += d / δ per step,
// as FCL's own conservative advancement does for meshes. Arg: representation.
void BM_DistanceAdvancementBaseline(benchmark::State& state) {
  const gmap::StaticScene<S> scene(cloud(), scene_options(int(state.range(0))));
  const gmap::Gripper<S> gripper;
  const gmap::PlanChecker<S> checker(scene, gripper);
  std::vector<Iso3> poses;
  std::vector<S> times;
  door_plan(poses, times);
  long steps = 0;
  for (auto _ : state) {
    bool free = true;
    steps = 0;
    for (std::size_t i = 0; free && i + 1 < poses.size(); ++i) {
      const Eigen::Quaterniond qa(poses[i].linear()), qb(poses[i + 1].linear());
      const S delta = (poses[i + 1].translation() - poses[i].translation()).norm() +
                      qa.angularDistance(qb) * gripper.radius();
      for (S tau = 0; tau < 1;) {
        Iso3 T = Iso3::Identity();
        T.linear() = qa.slerp(tau, qb).toRotationMatrix();
        T.translation() = (1 - tau) * poses[i].translation() + tau * poses[i + 1].translation();
        const S d = checker.distance(T);
        ++steps;
        if (d < 1e-4) {
          free = false;
          break;
        }
        tau += d / delta;
      }
    }
    benchmark::DoNotOptimize(free);
  }
  state.counters["steps"] = double(steps);
}
BENCHMARK(BM_DistanceAdvancementBaseline)
    ->ArgName("bvh")
    ->Arg(0)
    ->Arg(1)
    ->Iterations(3)
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
