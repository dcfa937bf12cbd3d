/// @file
/// gmap::Pipeline: GMAP from a cloud and a command to a collision-checked gripper plan (Figure 2),
/// in the paper's order: segment the cloud (Seg-Net, eq. 7) → estimate the parts' joints
/// (Para-Net, eq. 9–10, conditioned on each part κ) → select the commanded part κ → its
/// commanded state s' and the action aᵗ (push or pull, from s and s') → propose gripper rotations
/// and score them on the part's points (Afford-Net, eq. 14 and 16) → keep the best contact whose
/// approach and articulated motion are collision-free against the static points (FCL) → plan the
/// motion along the joint (eq. 18–19) and check it. Perception and affordance are policies
/// (gmap/pipeline/perception.hpp, gmap/pipeline/affordance.hpp).
///
/// Needs FCL and libccd (link gmap::collision).
/// Thread safety: an instance (and the policies and network it holds) is used by one thread at a
/// time; separate instances run concurrently (tests/concurrency/pipeline.cpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "gmap/collision/gripper.hpp"
#include "gmap/collision/plan_check.hpp"
#include "gmap/collision/select_contact.hpp"
#include "gmap/collision/static_scene.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/geometry/normal_estimation.hpp"
#include "gmap/kinematics/command.hpp"
#include "gmap/kinematics/grasp_pose.hpp"
#include "gmap/kinematics/plan.hpp"
#include "gmap/kinematics/push_pull.hpp"
#include "gmap/pipeline/affordance.hpp"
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
  Segmentation<Scalar> segmentation;  ///< what the policy's segment() returned (with features)
  Perception<Scalar> perception;      ///< its labels and every part's joint (axes normalized)
  std::size_t part = 0;  ///< index into perception.parts of the commanded part (κ = part + 1)
  Joint<Scalar> joint;   ///< its joint
  Scalar s_target = Scalar(0);  ///< the commanded state s'
  /// The action aᵗ the command asks for, chosen before any contact (commanded_action): pull
  /// when s' > s (opening), push when s' < s (closing). The affordance policy sees it.
  ContactMode action = ContactMode::pull;
  Eigen::Index part_points = 0;  ///< points of the part
  /// The part's points as rows of the cloud (part_points entries, increasing) and each one's
  /// best affordance score over its rotations (eq. 16; the affordance heat map of the part).
  std::vector<Eigen::Index> part_rows;
  std::vector<Scalar> part_score;  ///< part_points scores, part_score[k] of row part_rows[k]
  std::size_t candidates = 0;      ///< contacts tried
  bool found = false;              ///< a collision-free contact was found
  std::size_t chosen = 0;    ///< index of the chosen candidate (candidates run from the best score)
  Scalar score = Scalar(0);  ///< its score
  Iso3 T_contact = Iso3::Identity();  ///< gripper pose at the contact
  /// Push or pull as the geometry at the chosen contact says (push_or_pull: the contact's initial
  /// motion against the surface normal); equals `action` unless the part opens away from the
  /// gripper.
  ContactMode mode = ContactMode::pull;
  Plan<Scalar> plan;              ///< approach, articulate, retreat
  PlanCheckResult<Scalar> check;  ///< the whole plan's collision check
};

/// GMAP's pipeline with pluggable perception and affordance.
///
/// Pipeline::run(cloud, command):
///  1. `segmentation = perceiver.segment(cloud)` (Seg-Net, eq. 7), checked against the cloud;
///  2. `perceiver.estimate_joint(cloud, segmentation, κ)` once for every instance κ = 1..K
///     (Para-Net, eq. 9–10): select_part matches the command's kind ("door", "drawer") by the
///     semantic label and, for unlabelled parts (a learned Seg-Net labels none), by the joint
///     type, so the candidates' joints are needed to choose; a learned policy computes the
///     features once in segment(), so each estimate is only Para-Net's heads;
///  3. κ = select_part(...) + 1 (the commanded part), its joint, s' = command.apply(s) and the
///     action aᵗ = commanded_action(s, s'), before any contact is chosen;
///  4. for every point of part κ: `affordance.propose(...)` (eq. 14); each proposed rotation, or
///     the geometric grasp pose's rotation (grasp_pose: approach against the surface normal)
///     when there are none, is scored with `affordance.score(...)` (eq. 16); the point keeps its
///     best (a policy whose score ignores R, such as GeometricAffordance, gets its grasp pose
///     built only at the candidates tried);
///  5. candidates spread over the best-scoring `candidate_fraction` of the points, the best one
///     whose approach and motion are collision-free (FCL) is kept and the eq. 18–19 plan checked.
/// @tparam Scalar      float or double
/// @tparam Perceiver   a PerceptionPolicy<Scalar> (segment + estimate_joint): the trained GMAP
///                     networks, GroundTruthPerception, your own
/// @tparam Affordance  an AffordancePolicy<Scalar> (propose + score; default GeometricAffordance)
/// \code
///   gmap::Pipeline<double, MyPerception> pipeline(MyPerception{...});
///   const auto r = pipeline.run(cloud, gmap::Command::parse("open the left door to 80%"));
///   if (r.found) execute(r.plan);   // r.action: pull (s' > s)
/// \endcode
template <class Scalar, class Perceiver, class Affordance = GeometricAffordance<Scalar>>
class Pipeline {
  static_assert(SegmentationPolicy<Perceiver, Scalar>,
                "gmap::Pipeline: Perceiver must have segment(const gmap::PointCloud<Scalar>&) "
                "returning gmap::Segmentation<Scalar> (see gmap/pipeline/perception.hpp)");
  static_assert(
      JointEstimationPolicy<Perceiver, Scalar>,
      "gmap::Pipeline: Perceiver must have estimate_joint(const gmap::PointCloud<Scalar>&, "
      "const gmap::Segmentation<Scalar>&, int kappa) returning gmap::Joint<Scalar> (see "
      "gmap/pipeline/perception.hpp)");
  static_assert(AffordancePolicy<Affordance, Scalar>,
                "gmap::Pipeline: Affordance must have propose(cloud, segmentation, joint, point, "
                "action) returning std::vector<Eigen::Matrix<Scalar, 3, 3>> and score(cloud, "
                "segmentation, joint, point, R, action) returning Scalar (see "
                "gmap/pipeline/affordance.hpp)");

 public:
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;

  explicit Pipeline(Perceiver perceiver, Affordance affordance = {},
                    PipelineOptions<Scalar> options = {})
      : perceiver_(std::move(perceiver)), affordance_(std::move(affordance)), options_(options) {}

  PipelineOptions<Scalar>& options() { return options_; }
  Perceiver& perceiver() { return perceiver_; }
  Affordance& affordance() { return affordance_; }

  /// Runs GMAP on one cloud for one command (steps in the class comment).
  /// @param[in] cloud    #P by 3 points (finite), e.g. the camera frame
  /// @param[in] command  the parsed command (Command::parse)
  /// @throws gmap::invalid_argument for a bad cloud or options, a segmentation that does not fit
  ///         the cloud (labels not one per point or outside [0, K], features without #P rows),
  ///         an invalid joint (Joint::validate), a proposal that is not a rotation, or a
  ///         non-finite score
  /// @throws gmap::runtime_error when no visible part matches the command (select_part), the
  ///         part is already at the commanded state (s' = s) or has fewer than 3 points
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
    // 1–2. Segmentation, then every instance's joint.
    r.perception = detail::perceive_parts(perceiver_, cloud, r.segmentation, fn);
    // 3. The commanded part κ, its target and the action, before any contact.
    r.part = select_part(cloud, r.perception, command, o.selection);
    const int kappa = int(r.part) + 1;
    r.joint = r.perception.parts[r.part].joint;
    r.s_target = Scalar(command.apply(double(r.joint.state)));
    if (r.s_target == r.joint.state)
      detail::raise<runtime_error>(fn, "part ", kappa,
                                   " is already at the commanded state s = ", r.joint.state,
                                   "; there is nothing to push or pull (command another target)");
    r.action = commanded_action(r.joint.state, r.s_target, fn);

    // The part's points: their rows in the cloud, and the points themselves.
    Eigen::VectorXi moving(cloud.rows());
    std::vector<Eigen::Index> rows;
    for (Eigen::Index i = 0; i < cloud.rows(); ++i)
      if ((moving[i] = r.segmentation.part_label[std::size_t(i)] == kappa)) rows.push_back(i);
    r.part_points = Eigen::Index(rows.size());
    if (r.part_points < 3)
      detail::raise<runtime_error>(fn, "the commanded part has ", r.part_points,
                                   " points; a contact normal needs at least 3 (raise "
                                   "options().selection.min_points or look closer)");
    PointCloud<Scalar> part(r.part_points, 3);
    for (Eigen::Index k = 0; k < r.part_points; ++k) part.row(k) = cloud.row(rows[std::size_t(k)]);

    // 4. Affordance: each point's best (score, rotation) over its proposals, or over the
    // geometric grasp rotation (approach against the normal facing the viewpoint) when it has
    // none. The normals are estimated only if some point needs them.
    if constexpr (PreparedAffordance<Affordance, Scalar>)
      affordance_.prepare(cloud, r.segmentation, r.joint, kappa, r.action);
    const Eigen::Index K = std::min<Eigen::Index>(o.normal_neighbours, part.rows());
    const Vec3 across = r.joint.type == JointType::revolute ? r.joint.axis : o.prismatic_closing;
    RowMatrix<Scalar> normals;
    std::vector<Scalar> score(rows.size());
    std::vector<Mat3> rotation(rows.size());
    std::vector<char> geometric(rows.size(), 0);  // rotation[k] still to be computed
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const Eigen::Index i = rows[k];
      const std::vector<Mat3> proposals =
          affordance_.propose(cloud, r.segmentation, r.joint, i, r.action);
      if (proposals.empty() && !scores_rotation) {
        // The policy ignores R: score now, build the grasp pose only at the candidates tried.
        geometric[k] = 1;
        score[k] = checked_score(cloud, r, i, Mat3::Identity(), -1);
        continue;
      }
      if (proposals.empty()) {
        if (normals.rows() == 0) normals = estimate_normals(part, K, o.viewpoint);
        rotation[k] = grasp_pose(part.row(Eigen::Index(k)).transpose(),
                                 normals.row(Eigen::Index(k)).transpose(), across)
                          .linear();
        score[k] = checked_score(cloud, r, i, rotation[k], -1);
        continue;
      }
      for (std::size_t j = 0; j < proposals.size(); ++j) {
        const Mat3 R = checked_rotation(proposals[j], i, j);
        const Scalar s = checked_score(cloud, r, i, R, std::ptrdiff_t(j));
        if (j == 0 || s > score[k]) score[k] = s, rotation[k] = R;
      }
    }

    r.part_rows = rows;
    r.part_score = score;

    // 5. Candidates: spread over the best-scoring fraction of the part's points.
    std::vector<Eigen::Index> order(rows.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = Eigen::Index(k);
    std::stable_sort(order.begin(), order.end(),
                     [&](auto a, auto b) { return score[std::size_t(a)] > score[std::size_t(b)]; });
    const std::size_t top = std::max<std::size_t>(
        1, std::size_t(std::ceil(double(o.candidate_fraction) * double(order.size()))));
    const std::size_t n = std::min(o.max_candidates, top);
    std::vector<ContactCandidate<Scalar>> candidates;
    std::vector<Scalar> candidate_score;
    std::vector<Plan<Scalar>> plans;
    for (std::size_t c = 0; c < n; ++c) {
      const std::size_t k = std::size_t(order[c * top / n]);
      ContactCandidate<Scalar> cand;
      const Vec3 p = part.row(Eigen::Index(k)).transpose();
      if (geometric[k]) {
        cand.T_world_gripper = grasp_pose(p, estimate_normal(part, p, K, o.viewpoint), across);
      } else {
        cand.T_world_gripper = Iso3::Identity();
        cand.T_world_gripper.linear() = rotation[k];
        cand.T_world_gripper.translation() = p;
      }
      plans.push_back(plan_articulation(r.joint, r.s_target, cand.T_world_gripper, o.plan));
      for (const auto& w : plans.back().waypoints)
        if (w.phase != PlanPhase::approach) cand.motion.push_back(w.T_world_ee.isometry());
      candidates.push_back(std::move(cand));
      candidate_score.push_back(score[k]);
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

  /// gmap::grasp_pose (gmap/kinematics/grasp_pose.hpp): a gripper pose at p approaching along
  /// −n, the fingers closing across `across`.
  static Iso3 grasp_pose(const Vec3& p, const Vec3& n, const Vec3& across) {
    return gmap::grasp_pose<Scalar>(p, n, across);
  }

 private:
  /// False when the policy declares (AffordanceIgnoresRotation) that score() does not read R.
  static constexpr bool scores_rotation = !AffordanceIgnoresRotation<Affordance>;

  /// A proposal as a proper rotation: within √ε of float of orthonormal (proposals may come
  /// from a float network) with det +1, then projected onto SO(3) (normalized quaternion).
  static Mat3 checked_rotation(const Mat3& R, Eigen::Index point, std::size_t j) {
    using std::abs;
    const Scalar err = (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff();
    const Scalar det = R.determinant();
    if (!(err <= Scalar(tol<float>::eps_12()) && abs(det - Scalar(1)) <= Scalar(0.5)))
      detail::raise<invalid_argument>(
          "Pipeline::run", "proposal ", j, " at point ", point,
          " is not a rotation (max |RᵀR − I| = ", err, ", det R = ", det,
          "); the affordance policy's propose() must return proper rotation matrices "
          "(orthonormal columns x, y, z of the gripper, det +1), e.g. from "
          "Eigen::Quaternion::normalized().toRotationMatrix()");
    return Eigen::Quaternion<Scalar>(R).normalized().toRotationMatrix();
  }

  /// The policy's score at a point, checked finite; j = −1 for the geometric rotation.
  Scalar checked_score(const PointCloud<Scalar>& cloud, const PipelineResult<Scalar>& r,
                       Eigen::Index point, const Mat3& R, std::ptrdiff_t j) {
    const Scalar s = Scalar(affordance_.score(cloud, r.segmentation, r.joint, point, R, r.action));
    if (!std::isfinite(double(s)))
      detail::raise<invalid_argument>("Pipeline::run", "the affordance score at point ", point,
                                      j < 0 ? std::string(" (geometric grasp rotation)")
                                            : " (proposal " + std::to_string(j) + ")",
                                      " is ", s, "; score() must return finite scores");
    return s;
  }

  Perceiver perceiver_;
  Affordance affordance_;
  PipelineOptions<Scalar> options_;
};

}  // namespace gmap
