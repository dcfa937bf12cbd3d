/// @file
/// Affordance for gmap::Pipeline (Afford-Net, eq. 14–17): the AffordancePolicy concept, which
/// proposes gripper rotations at a point of the commanded part (Action Proposal, eq. 14) and
/// scores a rotation there (Action Scoring, eq. 16), both for the action aᵗ the command asks for;
/// and GeometricAffordance, the geometric stand-in used until a trained Afford-Net ships.
#pragma once

#include <Eigen/Core>
#include <concepts>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/kinematics/joint.hpp"
#include "gmap/kinematics/push_pull.hpp"
#include "gmap/pipeline/perception.hpp"

namespace gmap {

/// An affordance policy. For a point of the commanded part (a row index into the cloud, labelled
/// κ in the segmentation), the part's joint and the action aᵗ (ContactMode: push 0, pull 1, from
/// the command, see commanded_action):
/// - `propose(...)` returns candidate gripper rotations R (eq. 14's R_z: columns are the
///   gripper's x, y, z axes in the cloud's frame, z the approach direction); an empty vector means
///   "use the pipeline's geometric grasp pose" (approach against the surface normal);
/// - `score(..., R, action)` returns a finite success score of grasping there with R (eq. 16's
///   a_s, higher is better).
///
/// Optionally, `prepare(cloud, segmentation, joint, kappa, action)` is called once per
/// Pipeline::run, before any propose/score of that run (to run a network over the cloud once,
/// or cache per-part quantities); and `static constexpr bool ignores_rotation = true;` declares
/// that score() does not read R, so that the pipeline builds the geometric grasp pose (a PCA
/// normal) only at the candidates it tries instead of at every point (R is then the identity).
/// \code
///   struct MyAffordance {
///     using Mat3 = Eigen::Matrix3d;
///     std::vector<Mat3> propose(const gmap::PointCloud<double>& cloud,
///                               const gmap::Segmentation<double>& segmentation,
///                               const gmap::Joint<double>& joint, Eigen::Index point,
///                               gmap::ContactMode action);
///     double score(const gmap::PointCloud<double>& cloud,
///                  const gmap::Segmentation<double>& segmentation,
///                  const gmap::Joint<double>& joint, Eigen::Index point, const Mat3& R,
///                  gmap::ContactMode action);
///     // optional:
///     void prepare(const gmap::PointCloud<double>& cloud,
///                  const gmap::Segmentation<double>& segmentation,
///                  const gmap::Joint<double>& joint, int kappa, gmap::ContactMode action);
///     static constexpr bool ignores_rotation = false;   // optional
///   };
/// \endcode
template <class A, class Scalar>
concept AffordancePolicy = requires(A& a, const PointCloud<Scalar>& cloud,
                                    const Segmentation<Scalar>& segmentation,
                                    const Joint<Scalar>& joint, Eigen::Index point,
                                    const Eigen::Matrix<Scalar, 3, 3>& R, ContactMode action) {
  {
    a.propose(cloud, segmentation, joint, point, action)
    } -> std::convertible_to<std::vector<Eigen::Matrix<Scalar, 3, 3>>>;
  { a.score(cloud, segmentation, joint, point, R, action) } -> std::convertible_to<Scalar>;
};

/// True when an affordance policy has the optional prepare(cloud, segmentation, joint, kappa,
/// action).
template <class A, class Scalar>
concept PreparedAffordance = requires(A& a, const PointCloud<Scalar>& cloud,
                                      const Segmentation<Scalar>& segmentation,
                                      const Joint<Scalar>& joint, int kappa, ContactMode action) {
  a.prepare(cloud, segmentation, joint, kappa, action);
};

/// True when an affordance policy declares `static constexpr bool ignores_rotation = true`.
template <class A>
concept AffordanceIgnoresRotation = requires {
  requires bool(A::ignores_rotation);
};

/// Geometric affordance: no proposals (the pipeline grasps against the surface normal) and a
/// leverage score that ignores R and the action.
/// Revolute: the distance from the hinge axis (the longest lever needs the least force and
/// moves the most, where people grasp a door). Prismatic: how far the point lies along the
/// pulling direction o from the part's centroid c, minus half its distance from the line through
/// c along o (the front face, near its middle).
/// prepare() caches c for the score() calls that follow on the same cloud and part (the pipeline
/// calls it once per run); without it, a prismatic score() computes c itself in O(#P).
template <class Scalar>
class GeometricAffordance {
 public:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
  /// score() does not read R (see AffordancePolicy).
  static constexpr bool ignores_rotation = true;

  /// The leverage score of a point p of a part with centroid c (c is not read for a revolute
  /// joint).
  /// @param[in] p, c   3-vectors
  /// @param[in] joint  the part's joint (unit axis)
  static Scalar leverage(const Vec3& p, const Vec3& c, const Joint<Scalar>& joint) {
    const Vec3& o = joint.axis;
    if (joint.type == JointType::revolute) {
      const Vec3 d = p - joint.origin;
      return (d - d.dot(o) * o).norm();
    }
    const Vec3 d = p - c;
    return d.dot(o) - Scalar(0.5) * (d - d.dot(o) * o).norm();
  }

  /// The centroid of the points labelled κ (zero if there are none).
  static Vec3 centroid(const PointCloud<Scalar>& cloud, const Segmentation<Scalar>& segmentation,
                       int kappa) {
    GMAP_ASSERT(Eigen::Index(segmentation.part_label.size()) == cloud.rows(),
                "GeometricAffordance: one label per point");
    Eigen::Index n = 0;
    for (int l : segmentation.part_label) n += l == kappa;
    if (n == 0) return Vec3::Zero();
    PointCloud<Scalar> part(n, 3);
    for (Eigen::Index i = 0, k = 0; i < cloud.rows(); ++i)
      if (segmentation.part_label[std::size_t(i)] == kappa) part.row(k++) = cloud.row(i);
    return part.colwise().mean().transpose();
  }

  /// Caches the centroid of part κ of this cloud for the following score() calls.
  void prepare(const PointCloud<Scalar>& cloud, const Segmentation<Scalar>& segmentation,
               const Joint<Scalar>& joint, int kappa, ContactMode /*action*/) {
    kappa_ = -1;  // a revolute score needs no centroid: nothing to cache
    if (joint.type != JointType::prismatic) return;
    c_ = centroid(cloud, segmentation, kappa);
    kappa_ = kappa;
    cloud_ = cloud.data();
    rows_ = cloud.rows();
  }

  /// No proposals: the pipeline uses its geometric grasp pose.
  std::vector<Mat3> propose(const PointCloud<Scalar>&, const Segmentation<Scalar>&,
                            const Joint<Scalar>&, Eigen::Index, ContactMode) const {
    return {};
  }

  /// leverage(p, c, joint) for p = cloud.row(point) of part κ = segmentation.part_label[point].
  /// @pre 0 ≤ point < #P, one label per point
  Scalar score(const PointCloud<Scalar>& cloud, const Segmentation<Scalar>& segmentation,
               const Joint<Scalar>& joint, Eigen::Index point, const Mat3& /*R*/,
               ContactMode /*action*/) const {
    GMAP_ASSERT(point >= 0 && point < cloud.rows(), "GeometricAffordance::score: point in range");
    const Vec3 p = cloud.row(point).transpose();
    if (joint.type == JointType::revolute) return leverage(p, Vec3::Zero(), joint);
    const int kappa = segmentation.part_label[std::size_t(point)];
    const bool cached = kappa == kappa_ && cloud.data() == cloud_ && cloud.rows() == rows_;
    return leverage(p, cached ? c_ : centroid(cloud, segmentation, kappa), joint);
  }

 private:
  int kappa_ = -1;
  const Scalar* cloud_ = nullptr;
  Eigen::Index rows_ = -1;
  Vec3 c_ = Vec3::Zero();
};

}  // namespace gmap
