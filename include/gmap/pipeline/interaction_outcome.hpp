/// @file
/// gmap::InteractionOracle: whether acting on a part at a contact point with a gripper rotation
/// succeeds, judged by gmap's own planner and collision check — the labels Afford-Net (eq. 15
/// and 17) learns from until interaction outcomes come from a physics engine. A contact
/// succeeds when the gripper faces the surface, (revolute) grasps far enough from the hinge to
/// move it, and its approach, articulated motion (eq. 18–19) and retreat are collision-free
/// against every point that does not move with the part (FCL).
///
/// Needs FCL and libccd (link gmap::collision).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <optional>
#include <vector>

#include "gmap/collision/gripper.hpp"
#include "gmap/collision/plan_check.hpp"
#include "gmap/collision/select_contact.hpp"
#include "gmap/collision/static_scene.hpp"
#include "gmap/core/error.hpp"
#include "gmap/geometry/normal_estimation.hpp"
#include "gmap/kinematics/joint.hpp"
#include "gmap/kinematics/plan.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap {

/// Options of InteractionOracle. Distances in metres, in the cloud's frame; angles in radians.
template <class Scalar>
struct InteractionOptions {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  /// The gripper's approach axis (+z) must lie within this angle of −n (n the surface normal
  /// facing the viewpoint): a gripper arriving sideways or from behind does not grasp.
  Scalar max_approach_angle = Scalar(0.7853981633974483);  // 45°
  /// Revolute parts: the contact's distance from the hinge axis must be at least this fraction
  /// of the part's largest (a grasp next to the hinge cannot turn the door).
  Scalar min_lever_fraction = Scalar(0.3);
  Eigen::Index normal_neighbours = 16;  ///< K of the PCA normal at the contact
  Vec3 viewpoint = Vec3::Zero();        ///< the camera centre: normals face it
  PlanOptions<Scalar> plan;             ///< approach, retreat and step sizes of the plan
  PlanCheckOptions<Scalar> check;       ///< collision tolerance
  GripperGeometry<Scalar> gripper;      ///< the gripper's boxes
  StaticSceneOptions<Scalar> scene;     ///< voxel size of the static points
};

/// Why an interaction failed (or `success`).
enum class InteractionOutcome {
  success,    ///< faces the surface, enough lever, collision-free plan
  sideways,   ///< the approach axis is more than max_approach_angle away from −n
  near_axis,  ///< revolute: too close to the hinge (min_lever_fraction)
  collision,  ///< the approach, the articulated motion or the retreat hits a static point
};

/// Judges contacts on one part of one cloud (see the file comment). The static scene (every
/// point not labelled κ), the gripper's FCL objects and the part's largest lever are built once
/// in the constructor; outcome() then costs a normal, a plan and its collision check.
/// \code
///   gmap::InteractionOracle<double> oracle(cloud, labels, kappa, joint);
///   const bool ok = oracle.outcome(point, R, s_target) == gmap::InteractionOutcome::success;
/// \endcode
template <class Scalar>
class InteractionOracle {
 public:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;

  /// @param[in] cloud   #P by 3 points, metres
  /// @param[in] labels  #P instance labels (0 static, κ the part)
  /// @param[in] kappa   the part acted on, ≥ 1
  /// @param[in] joint   its joint in the cloud's frame (validated)
  /// @param[in] options thresholds, gripper, plan and collision settings
  /// @throws gmap::invalid_argument for mismatched labels, κ < 1, a part with fewer than 3
  ///   points or no static point left, an invalid joint, or bad options
  InteractionOracle(const PointCloud<Scalar>& cloud, const std::vector<int>& labels, int kappa,
                    const Joint<Scalar>& joint, const InteractionOptions<Scalar>& options = {})
      : options_(options),
        joint_(joint),
        part_(select(cloud, labels, kappa)),
        scene_(cloud, moving_mask(labels, kappa), options.scene),
        gripper_(options.gripper),
        checker_(scene_, gripper_, options.check) {
    constexpr const char* fn = "InteractionOracle";
    joint_.validate(fn);
    joint_.axis.normalize();
    if (!(options_.max_approach_angle >= Scalar(0)) ||
        !(options_.min_lever_fraction >= Scalar(0)) || options_.normal_neighbours < 3)
      detail::raise<invalid_argument>(fn,
                                      "options need max_approach_angle ≥ 0, "
                                      "min_lever_fraction ≥ 0 and normal_neighbours ≥ 3");
    for (Eigen::Index i = 0; i < part_.rows(); ++i)
      max_lever_ = std::max(max_lever_, lever(part_.row(i).transpose()));
  }

  InteractionOracle(const InteractionOracle&) = delete;  // the checker points into the scene
  InteractionOracle& operator=(const InteractionOracle&) = delete;

  /// The outcome of acting at a point of the part with gripper rotation R, moving the part from
  /// its state to s_target.
  /// @param[in] p         the contact point (3-vector; usually a point of the part)
  /// @param[in] R         gripper rotation, columns x, y, z (z the approach), a rotation
  /// @param[in] s_target  the commanded state s' ∈ [0, 1], ≠ the joint's state
  /// @throws gmap::invalid_argument for a non-finite p, an R that is not a rotation or an
  ///   s_target outside [0, 1] (plan_articulation)
  InteractionOutcome outcome(const Vec3& p, const Mat3& R, Scalar s_target) const {
    constexpr const char* fn = "InteractionOracle::outcome";
    if (!p.allFinite()) detail::raise<invalid_argument>(fn, "the contact point is not finite");
    if (!((R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() < Scalar(1e-3)) ||
        !(R.determinant() > Scalar(0)))
      detail::raise<invalid_argument>(fn,
                                      "R is not a rotation; pass orthonormal columns (x, y, z of "
                                      "the gripper) with det +1");
    using std::cos;
    const Eigen::Index K = std::min<Eigen::Index>(options_.normal_neighbours, part_.rows());
    const Vec3 n = estimate_normal(part_, p, K, options_.viewpoint);
    if (R.col(2).dot(-n) < cos(options_.max_approach_angle)) return InteractionOutcome::sideways;
    if (joint_.type == JointType::revolute && lever(p) < options_.min_lever_fraction * max_lever_)
      return InteractionOutcome::near_axis;
    ContactCandidate<Scalar> c;
    c.T_world_gripper.linear() = Eigen::Quaternion<Scalar>(R).normalized().toRotationMatrix();
    c.T_world_gripper.translation() = p;
    const Plan<Scalar> plan = plan_articulation(joint_, s_target, c.T_world_gripper, options_.plan);
    for (const auto& w : plan.waypoints)
      if (w.phase != PlanPhase::approach) c.motion.push_back(w.T_world_ee.isometry());
    SelectContactOptions<Scalar> select;
    select.approach_distance = options_.plan.approach_distance;
    const std::vector<ContactCandidate<Scalar>> one{std::move(c)};
    return select_contact(one, std::vector<Scalar>{Scalar(0)}, checker_, select)
               ? InteractionOutcome::success
               : InteractionOutcome::collision;
  }

  /// The part's points (#κ by 3).
  const PointCloud<Scalar>& part() const { return part_; }
  /// The joint (unit axis).
  const Joint<Scalar>& joint() const { return joint_; }

 private:
  static PointCloud<Scalar> select(const PointCloud<Scalar>& cloud, const std::vector<int>& labels,
                                   int kappa) {
    constexpr const char* fn = "InteractionOracle";
    if (Eigen::Index(labels.size()) != cloud.rows())
      detail::raise<invalid_argument>(fn, "got ", labels.size(), " labels for ", cloud.rows(),
                                      " points; pass one instance label per point");
    if (kappa < 1) detail::raise<invalid_argument>(fn, "kappa = ", kappa, " must be ≥ 1");
    Eigen::Index n = 0;
    for (int l : labels) n += l == kappa;
    if (n < 3)
      detail::raise<invalid_argument>(fn, "part ", kappa, " has ", n,
                                      " points; a contact normal needs at least 3");
    PointCloud<Scalar> part(n, 3);
    for (Eigen::Index i = 0, k = 0; i < cloud.rows(); ++i)
      if (labels[std::size_t(i)] == kappa) part.row(k++) = cloud.row(i);
    return part;
  }
  static Eigen::VectorXi moving_mask(const std::vector<int>& labels, int kappa) {
    Eigen::VectorXi m(Eigen::Index(labels.size()));
    for (std::size_t i = 0; i < labels.size(); ++i) m[Eigen::Index(i)] = labels[i] == kappa;
    return m;
  }
  Scalar lever(const Vec3& p) const {
    const Vec3 d = p - joint_.origin;
    return (d - d.dot(joint_.axis) * joint_.axis).norm();
  }

  InteractionOptions<Scalar> options_;
  Joint<Scalar> joint_;
  PointCloud<Scalar> part_;
  StaticScene<Scalar> scene_;
  Gripper<Scalar> gripper_;
  PlanChecker<Scalar> checker_;
  Scalar max_lever_ = Scalar(0);
};

}  // namespace gmap
