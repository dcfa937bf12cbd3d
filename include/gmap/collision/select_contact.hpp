/// @file
/// gmap::select_contact: the highest-scoring contact whose approach and articulated motion are
/// collision-free (paper, "Trajectory Planning": the affordance scores rank the contact points,
/// the planner keeps the best one it can execute).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numeric>
#include <optional>
#include <vector>

#include "gmap/collision/gripper.hpp"
#include "gmap/collision/plan_check.hpp"
#include "gmap/collision/static_scene.hpp"
#include "gmap/core/error.hpp"

namespace gmap {

/// One candidate contact: the gripper pose at the contact and the articulated motion from it.
template <class Scalar>
struct ContactCandidate {
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  /// Gripper pose T_world_gripper at the contact (see GripperGeometry for the frame: +z
  /// approaches, the origin is between the finger pads). Build it from a contact point p and a
  /// rotation R as `T.linear() = R; T.translation() = p`.
  Iso3 T_world_gripper = Iso3::Identity();
  /// The articulated motion's waypoints T_world_gripper(t) in time order (usually starting at
  /// the contact pose); may be empty (only the approach is checked).
  std::vector<Iso3> motion;
};

/// Options of select_contact.
template <class Scalar>
struct SelectContactOptions {
  /// The approach starts `approach_distance` metres behind the contact along the gripper's −z and
  /// moves straight to the contact pose.
  Scalar approach_distance = Scalar(0.1);
};

/// Picks the highest-scoring candidate whose approach (a straight move along the gripper's +z
/// from `approach_distance` behind the contact to the contact pose) and articulated motion
/// (contact pose, then `motion`) are both collision-free under `checker` (continuously, by its
/// options). Candidates are tried in decreasing score order (ties: lower index first) and the
/// search stops at the first that passes.
///
/// @param[in] candidates #C contacts
/// @param[in] scores     #C scores (higher is better, e.g. the affordance of eq. 14), finite
/// @param[in] checker    the checker (scene, gripper and options) to use
/// @param[in] options    the approach distance
/// @return the index of the chosen candidate, or std::nullopt when none passes (or #C = 0)
/// @throws gmap::invalid_argument if the sizes differ, a score is not finite, the approach
///         distance is negative or not finite, or a pose is invalid (see PlanChecker::check).
template <class Scalar>
std::optional<std::size_t> select_contact(const std::vector<ContactCandidate<Scalar>>& candidates,
                                          const std::vector<Scalar>& scores,
                                          const PlanChecker<Scalar>& checker,
                                          const SelectContactOptions<Scalar>& options = {}) {
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  if (scores.size() != candidates.size())
    detail::raise<invalid_argument>("select_contact", "got ", candidates.size(), " candidates but ",
                                    scores.size(), " scores; pass one score per candidate");
  if (!std::isfinite(options.approach_distance) || options.approach_distance < Scalar(0))
    detail::raise<invalid_argument>("select_contact",
                                    "approach_distance must be finite and ≥ 0, got ",
                                    options.approach_distance);
  for (std::size_t i = 0; i < scores.size(); ++i)
    if (!std::isfinite(scores[i]))
      detail::raise<invalid_argument>("select_contact", "score ", i, " is ", scores[i],
                                      "; pass finite scores");
  std::vector<std::size_t> order(candidates.size());
  std::iota(order.begin(), order.end(), std::size_t(0));
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return scores[a] > scores[b]; });
  std::vector<Iso3> plan;
  for (std::size_t c : order) {
    const Iso3& T = candidates[c].T_world_gripper;
    Iso3 pre = T;
    pre.translation() -= options.approach_distance * T.linear().col(2);
    plan.assign({pre, T});
    if (!checker.check(plan).collision_free) continue;
    plan.assign(1, T);
    plan.insert(plan.end(), candidates[c].motion.begin(), candidates[c].motion.end());
    if (checker.check(plan).collision_free) return c;
  }
  return std::nullopt;
}

/// select_contact with a checker built from `scene`, `gripper` and `check_options`.
/// @throws gmap::invalid_argument as PlanChecker's constructor and select_contact above.
template <class Scalar>
std::optional<std::size_t> select_contact(const std::vector<ContactCandidate<Scalar>>& candidates,
                                          const std::vector<Scalar>& scores,
                                          const StaticScene<Scalar>& scene,
                                          const Gripper<Scalar>& gripper,
                                          const SelectContactOptions<Scalar>& options = {},
                                          const PlanCheckOptions<Scalar>& check_options = {}) {
  return select_contact(candidates, scores, PlanChecker<Scalar>(scene, gripper, check_options),
                        options);
}

}  // namespace gmap
