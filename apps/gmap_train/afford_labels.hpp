/// @file
/// Afford-Net's training queries for gmap-train (`afford`, and `eval`'s affordance columns):
/// contacts on one visible part of an example, gripper rotations near and far from the
/// geometric grasp pose, the commanded action, and whether gmap's own collision-checked plan
/// succeeds there (gmap::InteractionOracle) — the labels the issue asks for until a physics
/// engine gives interaction outcomes. Everything is a function of the example and the RNG.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <optional>
#include <random>
#include <vector>

#include "data_loader.hpp"
#include "gmap/geometry/normal_estimation.hpp"
#include "gmap/kinematics/grasp_pose.hpp"
#include "gmap/pipeline/interaction_outcome.hpp"

namespace gmap_train {

/// One labelled interaction: act at `point` (a row of the example's cloud) with rotation R.
struct AffordQuery {
  Eigen::Index point = 0;
  Eigen::Matrix3f R = Eigen::Matrix3f::Identity();  ///< columns: gripper x, y, z (approach)
  int action = 1;                                   ///< 0 push, 1 pull
  float success = 0;                                ///< 1 when the oracle's plan succeeds
};

/// Settings of the queries.
struct AffordSampling {
  int contacts = 16;                        ///< queries per example
  double near_fraction = 0.75;              ///< share of rotations perturbed from the grasp pose
  double max_perturbation = 1.2;            ///< largest perturbation angle, radians
  gmap::InteractionOptions<double> oracle;  ///< thresholds, gripper, plan (viewpoint: per example)
};

/// A uniformly random rotation (a normalized Gaussian quaternion).
inline Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
  return q.normalized().toRotationMatrix();
}

/// `s.contacts` labelled queries on one part of `ex` (chosen by `rng` among its visible parts),
/// with the action the command would need from the part's state (pull to open, push to close;
/// either when ajar) and a target at least 30% of the way to the end. Empty when the example has
/// no visible part or the oracle cannot be built (no static point left, say). `kappa` gets the
/// part's label (0 when empty).
inline std::vector<AffordQuery> afford_queries(const Example& ex, const AffordSampling& s,
                                               std::mt19937_64& rng, int* kappa = nullptr) {
  std::vector<AffordQuery> out;
  if (kappa) *kappa = 0;
  if (ex.kappas.empty()) return out;
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::size_t k = std::size_t(u(rng) * double(ex.kappas.size())) % ex.kappas.size();
  const int part = ex.kappas[k];
  const gmap::Joint<double> joint = ex.joints[k].cast<double>();
  const gmap::RowMatrix<double> P = ex.frame.to_input(ex.Y).cast<double>();
  gmap::InteractionOptions<double> o = s.oracle;
  o.viewpoint = ex.viewpoint;
  std::vector<Eigen::Index> rows;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (ex.labels[std::size_t(i)] == part) rows.push_back(i);
  std::optional<gmap::InteractionOracle<double>> oracle;
  try {
    oracle.emplace(P, ex.labels, part, joint, o);
  } catch (const gmap::invalid_argument&) {
    return out;  // a part without a static scene around it, or too few points
  }
  const double st = std::clamp(joint.state, 0.0, 1.0);
  int action = st < 0.05 ? 1 : st > 0.95 ? 0 : (u(rng) < 0.5 ? 1 : 0);
  const double frac = 0.3 + 0.7 * u(rng);
  const double target = action == 1 ? st + (1 - st) * frac : st - st * frac;
  const Eigen::Vector3d across =
      joint.type == gmap::JointType::revolute ? joint.axis : Eigen::Vector3d::UnitY();
  const Eigen::Index K = std::min<Eigen::Index>(o.normal_neighbours, oracle->part().rows());
  for (int c = 0; c < s.contacts; ++c) {
    AffordQuery q;
    q.point = rows[std::size_t(u(rng) * double(rows.size())) % rows.size()];
    const Eigen::Vector3d p = P.row(q.point).transpose();
    Eigen::Matrix3d R;
    if (u(rng) < s.near_fraction) {
      const Eigen::Vector3d n = gmap::estimate_normal(oracle->part(), p, K, o.viewpoint);
      std::normal_distribution<double> g(0.0, 1.0);
      const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
      R = Eigen::AngleAxisd(s.max_perturbation * u(rng), axis).toRotationMatrix() *
          gmap::grasp_pose<double>(p, n, across).linear();
    } else {
      R = random_rotation(rng);
    }
    q.R = R.cast<float>();
    q.action = action;
    q.success = oracle->outcome(p, R, target) == gmap::InteractionOutcome::success ? 1.0f : 0.0f;
    out.push_back(q);
  }
  if (kappa) *kappa = part;
  return out;
}

/// The queries' rotations as rows of row-major 3×3 (Afford-Net's layout), #Q × 9.
inline Mf query_rotations(const std::vector<AffordQuery>& q) {
  Mf R9(Eigen::Index(q.size()), 9);
  for (Eigen::Index i = 0; i < R9.rows(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R9(i, 3 * r + c) = q[std::size_t(i)].R(r, c);
  return R9;
}

/// The queries' actions aᵗ (0 push, 1 pull).
inline std::vector<int> query_actions(const std::vector<AffordQuery>& q) {
  std::vector<int> a;
  for (const auto& x : q) a.push_back(x.action);
  return a;
}

}  // namespace gmap_train
