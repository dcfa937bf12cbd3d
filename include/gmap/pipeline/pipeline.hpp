/// @file
/// gmap::Pipeline: GMAP from a cloud and a command to a collision-checked gripper plan (Figure 2):
/// perceive (Seg-Net + Para-Net, or any PerceptionPolicy) → select the commanded part (κ, eq. 9)
/// → score contacts on it (Afford-Net's action score, eq. 16, or any ContactScorer) → keep the
/// best contact whose approach and articulated motion are collision-free against the static
/// points (FCL) → plan the motion along the joint (eq. 18–19) and check it.
///
/// Needs FCL and libccd (link gmap::collision).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <optional>
#include <utility>
#include <vector>

#include "gmap/collision/gripper.hpp"
#include "gmap/collision/plan_check.hpp"
#include "gmap/collision/select_contact.hpp"
#include "gmap/collision/static_scene.hpp"
#include "gmap/core/error.hpp"
#include "gmap/geometry/normal_estimation.hpp"
#include "gmap/kinematics/command.hpp"
#include "gmap/kinematics/plan.hpp"
#include "gmap/kinematics/push_pull.hpp"
#include "gmap/pipeline/contact_scoring.hpp"
#include "gmap/pipeline/part_selection.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap {

/// Options of gmap::Pipeline. Distances in metres, in the cloud's frame.
template <class Scalar>
struct PipelineOptions {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  PartSelectionOptions<Scalar> selection;    ///< which part a command names
  std::size_t max_candidates = 24;           ///< contacts tried, spread over the best-scoring
  Scalar candidate_fraction = Scalar(0.25);  ///< ... fraction of the part's points, (0, 1]
  Eigen::Index normal_neighbours = 16;       ///< K of the PCA normal at a contact
  Vec3 viewpoint = Vec3::Zero();  ///< the camera centre: normals face it, the gripper comes from it
  /// Fingers close across this direction for prismatic parts (revolute: across the hinge axis).
  Vec3 prismatic_closing = Vec3::UnitY();
  PlanOptions<Scalar> plan;          ///< approach, retreat, steps and timing of the plan
  PlanCheckOptions<Scalar> check;    ///< collision tolerance of every check
  GripperGeometry<Scalar> gripper;   ///< the gripper's boxes
  StaticSceneOptions<Scalar> scene;  ///< voxel size and representation of the static points
};

/// What Pipeline::run found. When `found` is false no candidate contact was collision-free (the
/// command cannot be executed safely from this view) and the plan fields are empty.
template <class Scalar>
struct PipelineResult {
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  Perception<Scalar> perception;  ///< what the perception policy returned (axes normalized)
  std::size_t part = 0;           ///< index into perception.parts of the commanded part
  Joint<Scalar> joint;            ///< its joint
  Scalar s_target = Scalar(0);    ///< the commanded state s'
  Eigen::Index part_points = 0;   ///< points of the part
  std::size_t candidates = 0;     ///< contacts tried
  bool found = false;             ///< a collision-free contact was found
  std::size_t chosen = 0;    ///< index of the chosen candidate (candidates run from the best score)
  Scalar score = Scalar(0);  ///< its score
  Iso3 T_contact = Iso3::Identity();     ///< gripper pose at the contact
  ContactMode mode = ContactMode::pull;  ///< push or pull at the contact
  Plan<Scalar> plan;                     ///< approach, articulate, retreat
  PlanCheckResult<Scalar> check;         ///< the whole plan's collision check
};

/// GMAP's pipeline with pluggable perception and contact scoring.
/// @tparam Scalar      float or double
/// @tparam Perceiver   a PerceptionPolicy<Scalar>: the trained GMAP networks, ground truth, ...
/// @tparam Scorer      a ContactScorer<Scalar> (default: LeverageScore)
/// \code
///   gmap::Pipeline<double, MyPerception> pipeline(MyPerception{...});
///   const auto r = pipeline.run(cloud, gmap::Command::parse("open the left door to 80%"));
///   if (r.found) execute(r.plan);
/// \endcode
template <class Scalar, class Perceiver, class Scorer = LeverageScore<Scalar>>
class Pipeline {
  static_assert(PerceptionPolicy<Perceiver, Scalar>,
                "gmap::Pipeline: Perceiver must have perceive(const gmap::PointCloud<Scalar>&) "
                "returning gmap::Perception<Scalar> (see gmap/pipeline/perception.hpp)");
  static_assert(ContactScorer<Scorer, Scalar>,
                "gmap::Pipeline: Scorer must have score(part_points, joint, s_target) const "
                "returning std::vector<Scalar> (see gmap/pipeline/contact_scoring.hpp)");

 public:
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;

  explicit Pipeline(Perceiver perceiver, Scorer scorer = {}, PipelineOptions<Scalar> options = {})
      : perceiver_(std::move(perceiver)), scorer_(std::move(scorer)), options_(options) {}

  PipelineOptions<Scalar>& options() { return options_; }
  Perceiver& perceiver() { return perceiver_; }

  /// Runs GMAP on one cloud for one command.
  /// @param[in] cloud    #P by 3 points (finite), e.g. the camera frame
  /// @param[in] command  the parsed command (Command::parse)
  /// @throws gmap::invalid_argument for a bad cloud, a perception that does not fit it (see
  ///         validate) or scores that are not one finite value per part point
  /// @throws gmap::runtime_error when no visible part matches the command (select_part) or the
  ///         part has fewer than 3 points
  PipelineResult<Scalar> run(const PointCloud<Scalar>& cloud, const Command& command) {
    constexpr const char* fn = "Pipeline::run";
    if (cloud.rows() < 1) detail::raise<invalid_argument>(fn, "empty cloud; pass #P ≥ 1 points");
    if (!cloud.allFinite())
      detail::raise<invalid_argument>(fn,
                                      "the cloud has NaN or infinite coordinates; drop invalid "
                                      "depth pixels before calling");
    const auto& o = options_;
    if (!(o.candidate_fraction > Scalar(0) && o.candidate_fraction <= Scalar(1)) ||
        o.max_candidates < 1 || o.normal_neighbours < 3)
      detail::raise<invalid_argument>(fn,
                                      "options need max_candidates ≥ 1, candidate_fraction in "
                                      "(0, 1] and normal_neighbours ≥ 3");
    PipelineResult<Scalar> r;
    r.perception = perceiver_.perceive(cloud);
    validate(r.perception, cloud.rows(), fn);
    r.part = select_part(cloud, r.perception, command, o.selection);
    r.joint = r.perception.parts[r.part].joint;
    r.s_target = command.apply(r.joint.state);
    const int label = int(r.part) + 1;

    // The part's points, and its scores.
    Eigen::VectorXi moving(cloud.rows());
    for (Eigen::Index i = 0; i < cloud.rows(); ++i)
      moving[i] = r.perception.part_label[std::size_t(i)] == label;
    r.part_points = moving.sum();
    if (r.part_points < 3)
      detail::raise<runtime_error>(fn, "the commanded part has ", r.part_points,
                                   " points; a contact normal needs at least 3 (raise "
                                   "options().selection.min_points or look closer)");
    PointCloud<Scalar> part(r.part_points, 3);
    for (Eigen::Index i = 0, k = 0; i < cloud.rows(); ++i)
      if (moving[i]) part.row(k++) = cloud.row(i);
    const std::vector<Scalar> score = scorer_.score(part, r.joint, r.s_target);
    if (Eigen::Index(score.size()) != part.rows())
      detail::raise<invalid_argument>(fn, "the scorer returned ", score.size(), " scores for ",
                                      part.rows(), " part points; return one per point");
    for (std::size_t i = 0; i < score.size(); ++i)
      if (!std::isfinite(double(score[i])))
        detail::raise<invalid_argument>(fn, "score ", i, " is not finite; return finite scores");

    // Candidates: spread over the best-scoring fraction of the part's points; the gripper comes
    // in against the surface normal (facing the viewpoint).
    std::vector<Eigen::Index> order(std::size_t(part.rows()));
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = Eigen::Index(i);
    std::stable_sort(order.begin(), order.end(),
                     [&](auto a, auto b) { return score[std::size_t(a)] > score[std::size_t(b)]; });
    const std::size_t top = std::max<std::size_t>(
        1, std::size_t(std::ceil(double(o.candidate_fraction) * double(order.size()))));
    const std::size_t n = std::min(o.max_candidates, top);
    const Eigen::Index K = std::min<Eigen::Index>(o.normal_neighbours, part.rows());
    const Vec3 across = r.joint.type == JointType::revolute ? r.joint.axis : o.prismatic_closing;
    std::vector<ContactCandidate<Scalar>> candidates;
    std::vector<Scalar> candidate_score;
    std::vector<Plan<Scalar>> plans;
    for (std::size_t c = 0; c < n; ++c) {
      const Eigen::Index row = order[c * top / n];
      const Vec3 p = part.row(row).transpose();
      const Vec3 normal = estimate_normal(part, p, K, o.viewpoint);
      ContactCandidate<Scalar> cand;
      cand.T_world_gripper = grasp_pose(p, normal, across);
      plans.push_back(plan_articulation(r.joint, r.s_target, cand.T_world_gripper, o.plan));
      for (const auto& w : plans.back().waypoints)
        if (w.phase != PlanPhase::approach) cand.motion.push_back(w.T_world_ee.isometry());
      candidates.push_back(std::move(cand));
      candidate_score.push_back(score[std::size_t(row)]);
    }
    r.candidates = candidates.size();

    // Collision: the static points (everything but the part) as one FCL object, built once.
    const StaticScene<Scalar> scene(cloud, moving, o.scene);
    const Gripper<Scalar> gripper(o.gripper);
    const PlanChecker<Scalar> checker(scene, gripper, o.check);
    SelectContactOptions<Scalar> select;
    select.approach_distance = o.plan.approach_distance;
    const std::optional<std::size_t> chosen =
        select_contact(candidates, candidate_score, checker, select);
    if (!chosen) return r;
    r.found = true;
    r.chosen = *chosen;
    r.score = candidate_score[*chosen];
    r.T_contact = candidates[*chosen].T_world_gripper;
    r.plan = std::move(plans[*chosen]);
    r.mode =
        push_or_pull(r.joint, r.s_target, part, Vec3(r.T_contact.translation()), K, o.viewpoint);
    std::vector<Iso3> poses;
    std::vector<Scalar> times;
    for (const auto& w : r.plan.waypoints) {
      poses.push_back(w.T_world_ee.isometry());
      times.push_back(w.time);
    }
    r.check = checker.check(poses, times);
    return r;
  }

  /// A gripper pose at p approaching along −n (into the surface, the gripper's +z), the fingers
  /// closing across `across` (its y axis ⟂ z and `across`).
  static Iso3 grasp_pose(const Vec3& p, const Vec3& n, const Vec3& across) {
    const Vec3 z = -n.normalized();
    Vec3 y = z.cross(across);
    if (y.norm() < Scalar(1e-6)) y = z.unitOrthogonal();
    y.normalize();
    Iso3 T = Iso3::Identity();
    T.linear() << y.cross(z), y, z;
    T.translation() = p;
    return T;
  }

 private:
  Perceiver perceiver_;
  Scorer scorer_;
  PipelineOptions<Scalar> options_;
};

}  // namespace gmap
