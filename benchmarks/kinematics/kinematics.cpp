// Kinematics benchmarks: SO(3)/SE(3) exp side by side with Eigen (AngleAxis, the Padé matrix
// exponential of unsupported/Eigen/MatrixFunctions), the eq. 19 trajectory, and the generation
// of ~100-waypoint revolute and prismatic plans (steady state: the Plan is reused).
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>
#include <unsupported/Eigen/MatrixFunctions>

#include "gmap/kinematics.hpp"

namespace {

const Eigen::Vector3d kW(0.3, -1.1, 0.7);

void BM_So3Exp_gmap(benchmark::State& state) {
  Eigen::Vector3d w = kW;
  for (auto _ : state) {
    benchmark::DoNotOptimize(w);
    Eigen::Matrix3d R = gmap::so3::exp(w);
    benchmark::DoNotOptimize(R);
  }
}
BENCHMARK(BM_So3Exp_gmap);

void BM_So3Exp_EigenAngleAxis(benchmark::State& state) {
  Eigen::Vector3d w = kW;
  for (auto _ : state) {
    benchmark::DoNotOptimize(w);
    const double theta = w.norm();
    Eigen::Matrix3d R = Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
    benchmark::DoNotOptimize(R);
  }
}
BENCHMARK(BM_So3Exp_EigenAngleAxis);

void BM_So3Log_gmap(benchmark::State& state) {
  Eigen::Matrix3d R = gmap::so3::exp(kW);
  for (auto _ : state) {
    benchmark::DoNotOptimize(R);
    Eigen::Vector3d w = gmap::so3::log(R);
    benchmark::DoNotOptimize(w);
  }
}
BENCHMARK(BM_So3Log_gmap);

void BM_So3Log_EigenAngleAxis(benchmark::State& state) {
  Eigen::Matrix3d R = gmap::so3::exp(kW);
  for (auto _ : state) {
    benchmark::DoNotOptimize(R);
    const Eigen::AngleAxisd aa(R);
    Eigen::Vector3d w = aa.angle() * aa.axis();
    benchmark::DoNotOptimize(w);
  }
}
BENCHMARK(BM_So3Log_EigenAngleAxis);

void BM_Se3Exp_gmap(benchmark::State& state) {
  Eigen::Matrix<double, 6, 1> xi;
  xi << 0.2, 0.5, -0.3, kW;
  for (auto _ : state) {
    benchmark::DoNotOptimize(xi);
    Eigen::Matrix4d T = gmap::SE3d::exp(xi).matrix();
    benchmark::DoNotOptimize(T);
  }
}
BENCHMARK(BM_Se3Exp_gmap);

void BM_Se3Exp_EigenMatrixExp(benchmark::State& state) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
  X.topLeftCorner<3, 3>() = gmap::so3::hat(kW);
  X.topRightCorner<3, 1>() = Eigen::Vector3d(0.2, 0.5, -0.3);
  for (auto _ : state) {
    benchmark::DoNotOptimize(X);
    Eigen::Matrix4d T = X.exp();
    benchmark::DoNotOptimize(T);
  }
}
BENCHMARK(BM_Se3Exp_EigenMatrixExp);

void BM_RevoluteTrajectory100(benchmark::State& state) {
  gmap::RowMatrix<double> P(100, 3);
  const Eigen::Vector3d p(0.6, 0.02, 0.4), o(0, 0, 1), u(0.1, 0, 0);
  for (auto _ : state) {
    gmap::revolute_trajectory(p, o, u, 1.2, 100, P);
    benchmark::DoNotOptimize(P.data());
  }
}
BENCHMARK(BM_RevoluteTrajectory100);

gmap::SE3d grasp() {
  Eigen::Matrix3d R;
  R.col(2) = Eigen::Vector3d(0, -1, 0);
  R.col(0) = Eigen::Vector3d(1, 0, 0);
  R.col(1) = R.col(2).cross(R.col(0));
  return gmap::SE3d(R, Eigen::Vector3d(0.6, 0.02, 0.4));
}

// Options that give 100 waypoints: 7 approach, 89 articulated, 4 retreat.
template <gmap::JointType type>
void BM_PlanArticulation100(benchmark::State& state) {
  gmap::Jointd j;
  j.type = type;
  j.axis = type == gmap::JointType::revolute ? Eigen::Vector3d(0, 0, 1) : Eigen::Vector3d(0, 1, 0);
  j.origin = Eigen::Vector3d(0.1, 0, 0);
  j.range = type == gmap::JointType::revolute ? 1.5707963267948966 : 0.5;
  j.state = 0.0;
  const double s_target = 0.6;
  gmap::PlanOptions<double> opt;
  opt.approach_distance = 0.05;
  opt.retreat_distance = 0.05;
  opt.max_distance_step = 0.01;
  // Articulated path: revolute arc r·θ ≈ 0.47 m, prismatic 0.3 m; 89 segments.
  // r = distance of the contact (0.6, 0.02, 0.4) from the axis through (0.1, 0, 0) along z.
  const double r = std::hypot(0.5, 0.02);
  const double travel = type == gmap::JointType::revolute ? r * 0.6 * j.range : 0.6 * j.range;
  opt.max_distance_step = travel / 89 * (1 + 1e-9);
  opt.approach_distance = 6 * opt.max_distance_step * (1 - 1e-9);  // ceil → 6 → 7 waypoints
  opt.retreat_distance = 4 * opt.max_distance_step * (1 - 1e-9);   // 4 waypoints
  gmap::Plan<double> plan;
  plan.waypoints.reserve(256);
  const gmap::SE3d Tc = grasp();
  for (auto _ : state) {
    gmap::plan_articulation(j, s_target, Tc, opt, plan);
    benchmark::DoNotOptimize(plan.waypoints.data());
  }
  state.counters["waypoints"] = double(plan.waypoints.size());
}
BENCHMARK(BM_PlanArticulation100<gmap::JointType::revolute>)->Name("BM_PlanRevolute100");
BENCHMARK(BM_PlanArticulation100<gmap::JointType::prismatic>)->Name("BM_PlanPrismatic100");

}  // namespace

BENCHMARK_MAIN();
