/// @file
/// gmap::PlanChecker / gmap::check_plan: checks a gripper plan (SE(3) waypoints with time stamps)
/// against a StaticScene, at every waypoint and along the motion between waypoints, by
/// conservative advancement on FCL's distance query.
#pragma once

#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>
#include <fcl/narrowphase/distance.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "gmap/collision/gripper.hpp"
#include "gmap/collision/static_scene.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"
#include "gmap/core/tolerance.hpp"

namespace gmap {

/// Options of PlanChecker.
template <class Scalar>
struct PlanCheckOptions {
  /// Safety margin, metres: the check certifies that no gripper box comes within `tolerance` of
  /// the scene; near-misses closer than about 3.5·tolerance may be reported as collisions (the
  /// check errs on the safe side). It also bounds the subdivision (see PlanChecker).
  Scalar tolerance = Scalar(1e-4);
  /// Check the motion between consecutive waypoints (true), or only the waypoints (false).
  bool continuous = true;
  /// Stop at the first collision (true) or keep checking the following segments (false).
  bool stop_at_first_collision = true;
  /// Compute the clearance (FCL distance) at the waypoints (true) or skip it (false: faster).
  bool clearance = true;
  /// Distances at or above this cap are not resolved exactly (FCL's distance query is pruned at
  /// the cap, which is what makes it affordable); metres.
  Scalar clearance_cap = Scalar(0.05);
  /// Threads used by `check` (chunks of consecutive waypoints, one set of FCL gripper objects per
  /// thread); 0 means every thread of gmap::ThreadPool::global().
  unsigned threads = 1;
};

/// What PlanChecker::check found.
template <class Scalar>
struct PlanCheckResult {
  /// No waypoint and (if checked) no motion between waypoints comes within the tolerance.
  bool collision_free = true;
  /// Time stamp of the first colliding configuration (NaN when collision-free): the start of the
  /// first sub-interval that the subdivision could not certify free, a lower bound on the contact
  /// time within about 4.5·tolerance / (segment speed bound) of it.
  Scalar first_collision_time = std::numeric_limits<Scalar>::quiet_NaN();
  /// i such that the first collision is at waypoint i or on the motion from i to i + 1 (−1: none).
  Eigen::Index first_collision_segment = -1;
  /// The smallest distance from the gripper to the scene over the waypoints (FCL's distance),
  /// metres; 0 when a collision was found; +∞ when no waypoint comes within clearance_cap (or
  /// clearance is off).
  Scalar min_clearance = std::numeric_limits<Scalar>::infinity();
  /// A lower bound on the distance along the whole motion (continuous mode, clearance on; NaN
  /// otherwise): between waypoints with distances ≥ d0, d1 whose gripper points move at most δ,
  /// the distance stays ≥ (d0 + d1 − δ) / 2. Capped at clearance_cap; 0 on a collision.
  Scalar clearance_lower_bound = std::numeric_limits<Scalar>::infinity();
  /// Number of FCL queries made (collide and distance, one per gripper box).
  Eigen::Index queries = 0;
};

/// Checks gripper plans against a static scene.
///
/// Motion model between waypoints A = (R_A, t_A) and B: the origin of the gripper moves on the
/// segment t(τ) = (1 − τ)·t_A + τ·t_B and the orientation by slerp R(τ) = R_A·exp(τ·log(R_Aᵀ R_B)),
/// τ ∈ [0, 1] (the usual Cartesian interpolation of a controller). A point x of the gripper
/// (|x| ≤ Gripper::radius() in its frame) then moves at most |τ1 − τ0|·δ between τ0 and τ1, with
/// δ = |t_B − t_A| + θ·radius and θ the angle of R_Aᵀ R_B.
///
/// Continuous check (FCL's continuous collision does not handle octrees; its distance query on
/// an octree costs ~0.1–1 ms, too slow to drive conservative advancement at every step): over an
/// interval [τ0, τ0 + w] every gripper point stays within h = w·δ/2 of its position at the
/// midpoint, so the swept volume lies inside the gripper's boxes at the midpoint grown by h on
/// every side. One FCL collide per box with the boxes grown by h + tolerance certifies the whole
/// interval free; otherwise the interval is halved, until h ≤ tolerance, where a collision is
/// declared. Intervals are taken in time order with a width that doubles after each success, so
/// a segment far from the scene costs one query per box. The check is sound: a contact is never
/// missed; it may flag a near-miss within ~3.5·tolerance.
///
/// Clearance: FCL's distance at each waypoint, pruned at min(clearance_cap, the smallest
/// distance found so far), after a grown-box collide that skips waypoints provably farther.
///
/// The scene and the gripper are referenced, not copied: both must outlive the checker. One
/// workspace (three FCL boxes and collision objects, requests and results) is made per thread at
/// construction; `check` reuses them, so one checker runs one `check` at a time (use one checker
/// per calling thread).
template <class Scalar>
class PlanChecker {
 public:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  using Quat = Eigen::Quaternion<Scalar>;

  /// @param[in] scene   the static obstacles
  /// @param[in] gripper the gripper model (its opening may not change afterwards)
  /// @param[in] options tolerance, continuous check, clearance, threads
  /// @throws gmap::invalid_argument if the tolerance or the clearance cap is not finite and
  ///         positive, or if the scene's voxels are not smaller than the gripper's smallest box
  ///         (a box could then hide inside a hollow voxel of the BVH representation).
  PlanChecker(const StaticScene<Scalar>& scene, const Gripper<Scalar>& gripper,
              const PlanCheckOptions<Scalar>& options = {})
      : scene_(&scene), gripper_(&gripper), options_(options) {
    if (!std::isfinite(options_.tolerance) || !(options_.tolerance > Scalar(0)))
      detail::raise<invalid_argument>("PlanChecker", "tolerance must be finite and positive, got ",
                                      options_.tolerance, "; pass a distance in metres");
    if (!std::isfinite(options_.clearance_cap) || !(options_.clearance_cap > Scalar(0)))
      detail::raise<invalid_argument>("PlanChecker",
                                      "clearance_cap must be finite and positive, got ",
                                      options_.clearance_cap, "; pass a distance in metres");
    if (!(scene.resolution() < gripper.smallest_extent()))
      detail::raise<invalid_argument>(
          "PlanChecker", "the scene's voxels (", scene.resolution(),
          " m) are not smaller than the gripper's smallest box extent (", gripper.smallest_extent(),
          " m); build the scene with a finer resolution");
    unsigned n = options_.threads ? options_.threads : ThreadPool::global().threads();
    workspaces_.reserve(n);
    for (unsigned t = 0; t < n; ++t) workspaces_.emplace_back(gripper);
    chunks_.resize(n);
  }

  /// The options.
  const PlanCheckOptions<Scalar>& options() const { return options_; }

  /// Distance from the gripper at pose T_world_gripper to the scene, metres: the minimum over
  /// its boxes of FCL's distance (negative, −1 for FCL's libccd solver, when a box intersects the
  /// scene). Unpruned, so it costs ~0.1–1 ms on a scene of thousands of voxels.
  /// @param[in] T_world_gripper gripper pose in the scene's frame
  /// @param[in] thread          which workspace to use, < the number of threads
  Scalar distance(const Iso3& T_world_gripper, unsigned thread = 0) const {
    GMAP_ASSERT(thread < workspaces_.size(), "PlanChecker::distance: thread out of range");
    Workspace& w = workspaces_[thread];
    Eigen::Index queries = 0;
    return distance_impl(w, T_world_gripper, std::numeric_limits<Scalar>::max(), queries);
  }

  /// Whether the gripper at pose T_world_gripper, each box grown by `margin` ≥ 0 on every side,
  /// intersects the scene (FCL's collide; exact for margin 0).
  bool collide(const Iso3& T_world_gripper, Scalar margin = Scalar(0), unsigned thread = 0) const {
    GMAP_ASSERT(thread < workspaces_.size(), "PlanChecker::collide: thread out of range");
    Eigen::Index queries = 0;
    return collide_impl(workspaces_[thread], T_world_gripper, margin, queries);
  }

  /// Checks a plan.
  /// @param[in] poses #W gripper poses T_world_gripper, in time order
  /// @param[in] times #W time stamps (seconds), finite and non-decreasing
  /// @return collision-free or not, the first colliding time, the clearance along the plan
  /// @throws gmap::invalid_argument if the plan is empty, the sizes differ, a pose is not finite
  ///         or not a rotation + translation, or the times are not finite and non-decreasing.
  PlanCheckResult<Scalar> check(const std::vector<Iso3>& poses,
                                const std::vector<Scalar>& times) const {
    if (times.size() != poses.size())
      detail::raise<invalid_argument>("PlanChecker::check", "got ", poses.size(), " poses but ",
                                      times.size(), " time stamps; pass one time per pose");
    validate(poses);
    for (std::size_t i = 0; i < times.size(); ++i) {
      if (!std::isfinite(times[i]) || (i > 0 && times[i] < times[i - 1]))
        detail::raise<invalid_argument>("PlanChecker::check", "time stamp ", i, " (", times[i],
                                        ") is not finite or decreases; pass finite, "
                                        "non-decreasing times");
    }
    return run(poses, [&](std::size_t i) { return times[i]; });
  }

  /// Checks a plan whose time stamps are the waypoint indices 0, 1, ..., #W − 1.
  /// @throws gmap::invalid_argument as check(poses, times).
  PlanCheckResult<Scalar> check(const std::vector<Iso3>& poses) const {
    validate(poses);
    return run(poses, [](std::size_t i) { return Scalar(i); });
  }

 private:
  static constexpr int parts = Gripper<Scalar>::parts;

  struct Workspace {
    explicit Workspace(const Gripper<Scalar>& g) {
      for (int i = 0; i < parts; ++i) {
        boxes[i] = std::make_shared<fcl::Box<Scalar>>(g.size(i));
        objects[i] = std::make_unique<fcl::CollisionObject<Scalar>>(boxes[i]);
      }
    }
    std::array<std::shared_ptr<fcl::Box<Scalar>>, parts> boxes;  // this thread's (grown) boxes
    std::array<std::unique_ptr<fcl::CollisionObject<Scalar>>, parts> objects;
    fcl::DistanceRequest<Scalar> distance_request;
    fcl::DistanceResult<Scalar> distance_result;
    fcl::CollisionRequest<Scalar> collision_request;
    fcl::CollisionResult<Scalar> collision_result;
  };

  struct Chunk {
    Eigen::Index first_segment = -1;
    Scalar first_time = Scalar(0);
    Scalar min_clearance = std::numeric_limits<Scalar>::infinity();
    Scalar lower_bound = std::numeric_limits<Scalar>::infinity();
    Eigen::Index queries = 0;
  };

  static void validate(const std::vector<Iso3>& poses) {
    if (poses.empty())
      detail::raise<invalid_argument>("PlanChecker::check",
                                      "the plan has no waypoint; pass at least one pose");
    const Scalar orth_tol = Scalar(10) * tol<Scalar>::eps_12();
    for (std::size_t i = 0; i < poses.size(); ++i) {
      const auto& M = poses[i].matrix();
      if (!M.allFinite())
        detail::raise<invalid_argument>("PlanChecker::check", "pose ", i,
                                        " holds NaN or infinite entries; pass finite poses");
      const Eigen::Matrix<Scalar, 3, 3> R = poses[i].linear();
      const Scalar err =
          (R.transpose() * R - Eigen::Matrix<Scalar, 3, 3>::Identity()).cwiseAbs().maxCoeff();
      if (err > orth_tol || R.determinant() < Scalar(0))
        detail::raise<invalid_argument>("PlanChecker::check", "pose ", i,
                                        " is not a rigid motion (|RᵀR − I| = ", err,
                                        "); orthonormalize its rotation");
    }
  }

  bool collide_impl(Workspace& w, const Iso3& T, Scalar margin, Eigen::Index& queries) const {
    for (int i = 0; i < parts; ++i) {
      w.boxes[i]->side = gripper_->size(i) + Vec3::Constant(Scalar(2) * margin);
      w.boxes[i]->computeLocalAABB();
      w.objects[i]->setTransform(T * gripper_->part_pose(i));
      w.collision_result.clear();
      ++queries;
      // Scene first: FCL's dispatch table has octree/BVH × shape in this order.
      fcl::collide(&scene_->object(), w.objects[i].get(), w.collision_request, w.collision_result);
      if (w.collision_result.isCollision()) return true;
    }
    return false;
  }

  // min over boxes of min(FCL distance, cap): the traversal prunes every node farther than the
  // best distance so far, which starts at the cap.
  Scalar distance_impl(Workspace& w, const Iso3& T, Scalar cap, Eigen::Index& queries) const {
    Scalar d = cap;
    for (int i = 0; i < parts; ++i) {
      w.boxes[i]->side = gripper_->size(i);
      w.boxes[i]->computeLocalAABB();
      w.objects[i]->setTransform(T * gripper_->part_pose(i));
      w.distance_result.clear();
      w.distance_result.min_distance = d;
      ++queries;
      d = std::min(d, fcl::distance(&scene_->object(), w.objects[i].get(), w.distance_request,
                                    w.distance_result));
      if (d <= Scalar(0)) break;
    }
    return d;
  }

  static Iso3 interpolate(const Iso3& A, const Quat& qa, const Iso3& B, const Quat& qb,
                          Scalar tau) {
    Iso3 T = Iso3::Identity();
    T.linear() = qa.slerp(tau, qb).toRotationMatrix();
    T.translation() = (Scalar(1) - tau) * A.translation() + tau * B.translation();
    return T;
  }

  Scalar speed(const Iso3& A, const Quat& qa, const Iso3& B, const Quat& qb) const {
    return (B.translation() - A.translation()).norm() + qa.angularDistance(qb) * gripper_->radius();
  }

  // The first τ in [0, 1] of the motion A → B that the subdivision cannot certify free, or −1.
  Scalar first_contact(Workspace& w, const Iso3& A, const Iso3& B, Eigen::Index& queries) const {
    const Quat qa(A.linear()), qb(B.linear());
    const Scalar delta = speed(A, qa, B, qb);
    const Scalar tol = options_.tolerance;
    Scalar tau = Scalar(0), width = Scalar(1);
    // Below this width τ + width rounds to τ: a contact that needs finer steps is declared.
    const Scalar min_width = Scalar(8) * std::numeric_limits<Scalar>::epsilon();
    while (tau < Scalar(1)) {
      width = std::min(width, Scalar(1) - tau);
      const Scalar h = width * delta / Scalar(2);
      const Iso3 T = interpolate(A, qa, B, qb, tau + width / Scalar(2));
      if (!collide_impl(w, T, h + tol, queries)) {
        tau += width;
        width *= Scalar(2);
        continue;
      }
      if (h <= tol || width <= min_width) return tau;
      width /= Scalar(2);
    }
    return Scalar(-1);
  }

  template <class Time>
  PlanCheckResult<Scalar> run(const std::vector<Iso3>& poses, const Time& time) const {
    const std::ptrdiff_t n = std::ptrdiff_t(poses.size());
    const unsigned threads = unsigned(workspaces_.size());
    for (auto& c : chunks_) c = Chunk{};
    const Scalar tol = options_.tolerance;
    const bool continuous = options_.continuous && n > 1;
    auto body = [&](std::ptrdiff_t begin, std::ptrdiff_t end, unsigned chunk) {
      Workspace& w = workspaces_[chunk];
      Chunk& out = chunks_[chunk];
      // 1. Collisions, in time order.
      for (std::ptrdiff_t i = begin; i < end; ++i) {
        if (continuous) {
          if (i + 1 >= n) break;  // the last waypoint ends segment n − 2
          const Scalar tau =
              first_contact(w, poses[std::size_t(i)], poses[std::size_t(i + 1)], out.queries);
          if (tau < Scalar(0)) continue;
          const Scalar t0 = time(std::size_t(i)), t1 = time(std::size_t(i + 1));
          if (out.first_segment < 0) {
            out.first_segment = i;
            out.first_time = t0 + tau * (t1 - t0);
          }
        } else {
          if (!collide_impl(w, poses[std::size_t(i)], tol, out.queries)) continue;
          if (out.first_segment < 0) {
            out.first_segment = i;
            out.first_time = time(std::size_t(i));
          }
        }
        if (options_.stop_at_first_collision) break;
      }
      if (out.first_segment >= 0) {
        out.min_clearance = out.lower_bound = Scalar(0);
        return;
      }
      if (!options_.clearance) return;
      // 2. Clearance at the waypoints of this chunk (and the end of its last segment).
      const std::ptrdiff_t last = continuous ? std::min<std::ptrdiff_t>(end, n - 1) : end - 1;
      Scalar best = options_.clearance_cap, previous = Scalar(0);
      for (std::ptrdiff_t i = begin; i <= last; ++i) {
        const Iso3& T = poses[std::size_t(i)];
        // A grown-box collide that finds nothing proves d ≥ best: no distance query needed.
        const Scalar d =
            collide_impl(w, T, best, out.queries) ? distance_impl(w, T, best, out.queries) : best;
        if (d < options_.clearance_cap) out.min_clearance = std::min(out.min_clearance, d);
        if (i > begin && continuous) {
          const Quat qa(poses[std::size_t(i - 1)].linear()), qb(T.linear());
          const Scalar moved = speed(poses[std::size_t(i - 1)], qa, T, qb);
          out.lower_bound =
              std::min(out.lower_bound, std::max(Scalar(0), (previous + d - moved) / Scalar(2)));
        }
        previous = d;
        best = std::min(best, std::max(d, tol));
      }
    };
    // Chunks are independent (a chunk's last segment ends on the next chunk's first waypoint);
    // the earliest chunk's collision is the plan's first.
    if (threads > 1 && n > 1)
      parallel_for(n, body, threads);
    else
      body(0, n, 0);

    PlanCheckResult<Scalar> result;
    for (const Chunk& c : chunks_) {
      result.queries += c.queries;
      result.min_clearance = std::min(result.min_clearance, c.min_clearance);
      result.clearance_lower_bound = std::min(result.clearance_lower_bound, c.lower_bound);
      if (c.first_segment >= 0 && (result.first_collision_segment < 0 ||
                                   c.first_segment < result.first_collision_segment)) {
        result.first_collision_segment = c.first_segment;
        result.first_collision_time = c.first_time;
      }
    }
    result.collision_free = result.first_collision_segment < 0;
    if (result.collision_free) {
      if (!continuous || !options_.clearance)
        result.clearance_lower_bound = std::numeric_limits<Scalar>::quiet_NaN();
      else
        result.clearance_lower_bound =
            std::min(result.clearance_lower_bound, options_.clearance_cap);
    }
    return result;
  }

  const StaticScene<Scalar>* scene_;
  const Gripper<Scalar>* gripper_;
  PlanCheckOptions<Scalar> options_;
  mutable std::vector<Workspace> workspaces_;
  mutable std::vector<Chunk> chunks_;
};

/// Checks a plan against a scene in one call (builds a PlanChecker; prefer a PlanChecker when
/// checking many plans, it keeps its FCL objects).
/// @param[in] scene   static obstacles
/// @param[in] gripper gripper model
/// @param[in] poses   #W gripper poses T_world_gripper
/// @param[in] times   #W non-decreasing time stamps
/// @param[in] options see PlanCheckOptions
/// @throws gmap::invalid_argument as PlanChecker's constructor and PlanChecker::check.
template <class Scalar>
PlanCheckResult<Scalar> check_plan(
    const StaticScene<Scalar>& scene, const Gripper<Scalar>& gripper,
    const std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>>& poses,
    const std::vector<Scalar>& times, const PlanCheckOptions<Scalar>& options = {}) {
  return PlanChecker<Scalar>(scene, gripper, options).check(poses, times);
}

}  // namespace gmap
