/// @file
/// gmap::Gripper: a parallel-jaw gripper (palm and two fingers as boxes) for collision checking
/// with FCL (paper, "Trajectory Planning": the planned gripper path is checked against the scene).
#pragma once

#include <fcl/geometry/shape/box.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <type_traits>

#include "gmap/core/error.hpp"

namespace gmap {

/// Sizes of a parallel-jaw gripper, metres. The defaults follow the Franka Emika hand: a palm
/// about 0.204 m wide along the closing direction, 0.063 m deep and 0.058 m tall; fingers about
/// 0.02 × 0.02 × 0.05 m; a maximum opening of 0.08 m between the finger pads.
///
/// Frame G of the gripper (the frame a plan's poses T_world_gripper refer to):
/// - +z is the approach direction: the fingers point along +z, the palm lies behind them (−z);
/// - the fingers close along ±y; x completes the right-handed frame;
/// - the origin is the tool centre point: midway between the two finger pads, at half the finger
///   length (the point that should coincide with a grasped handle).
template <class Scalar>
struct GripperGeometry {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  Vec3 palm_size =
      Vec3(Scalar(0.063), Scalar(0.204), Scalar(0.058));  ///< x, y, z extents of the palm
  Vec3 finger_size = Vec3(Scalar(0.02), Scalar(0.02), Scalar(0.05));  ///< x, y, z of each finger
  Scalar opening = Scalar(0.08);  ///< gap between the finger pads, 0 ≤ opening ≤ max_opening
  Scalar max_opening = Scalar(0.08);  ///< the widest opening the jaws allow
};

/// A parallel-jaw gripper as three FCL boxes (palm, finger +y, finger −y) posed in the gripper
/// frame G (see GripperGeometry for the convention). The box shapes are allocated once at
/// construction; `set_opening` only moves the fingers' poses in G.
///
/// @tparam Scalar float or double (FCL 0.7 is templated on its scalar).
template <class Scalar>
class Gripper {
 public:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  static_assert(std::is_floating_point_v<Scalar>, "gmap::Gripper: Scalar must be float or double");

  /// Number of boxes: palm, finger +y, finger −y.
  static constexpr int parts = 3;

  /// Builds the gripper.
  /// @param[in] geometry sizes and opening (metres)
  /// @throws gmap::invalid_argument if a size is not finite and positive, or the opening is not in
  ///         [0, max_opening].
  explicit Gripper(const GripperGeometry<Scalar>& geometry = {}) : geometry_(geometry) {
    const auto positive = [](const Vec3& v) {
      return v.allFinite() && (v.array() > Scalar(0)).all();
    };
    if (!positive(geometry_.palm_size) || !positive(geometry_.finger_size))
      detail::raise<invalid_argument>(
          "Gripper", "palm and finger sizes must be finite and positive; got palm ",
          geometry_.palm_size.transpose(), ", finger ", geometry_.finger_size.transpose(),
          "; pass sizes in metres > 0");
    if (!std::isfinite(geometry_.max_opening) || !(geometry_.max_opening > Scalar(0)))
      detail::raise<invalid_argument>("Gripper", "max_opening must be finite and positive, got ",
                                      geometry_.max_opening);
    for (int i = 0; i < parts; ++i) {
      const Vec3& s = i == 0 ? geometry_.palm_size : geometry_.finger_size;
      shapes_[i] = std::make_shared<fcl::Box<Scalar>>(s.x(), s.y(), s.z());
    }
    set_opening(geometry_.opening);
  }

  /// Moves the fingers so that the gap between their pads is `opening`.
  /// @throws gmap::invalid_argument if opening is not finite or outside [0, max_opening].
  void set_opening(Scalar opening) {
    if (!std::isfinite(opening) || opening < Scalar(0) || opening > geometry_.max_opening)
      detail::raise<invalid_argument>("Gripper::set_opening", "opening ", opening,
                                      " is outside [0, max_opening = ", geometry_.max_opening,
                                      "]; pass a finite gap in metres within the jaw range");
    geometry_.opening = opening;
    const Vec3& f = geometry_.finger_size;
    const Vec3& p = geometry_.palm_size;
    const Scalar y = opening / Scalar(2) + f.y() / Scalar(2);
    poses_[0] = Iso3::Identity();
    poses_[0].translation() = Vec3(Scalar(0), Scalar(0), -f.z() / Scalar(2) - p.z() / Scalar(2));
    poses_[1] = Iso3::Identity();
    poses_[1].translation() = Vec3(Scalar(0), y, Scalar(0));
    poses_[2] = Iso3::Identity();
    poses_[2].translation() = Vec3(Scalar(0), -y, Scalar(0));
    radius_ = Scalar(0);
    for (int i = 0; i < parts; ++i) {
      // Farthest corner of box i from the origin of G: |centre| + half diagonal bounds it.
      const Vec3 half = size(i) / Scalar(2);
      radius_ = std::max(radius_, (poses_[i].translation().cwiseAbs() + half).norm());
    }
  }

  /// The geometry (sizes and current opening).
  const GripperGeometry<Scalar>& geometry() const { return geometry_; }
  /// Pose T_gripper_part of box i (0 palm, 1 finger +y, 2 finger −y) in the gripper frame G.
  const Iso3& part_pose(int i) const { return poses_[i]; }
  /// Extents (x, y, z) of box i.
  const Vec3& size(int i) const { return i == 0 ? geometry_.palm_size : geometry_.finger_size; }
  /// The FCL shape of box i (shared, immutable).
  const std::shared_ptr<fcl::Box<Scalar>>& shape(int i) const { return shapes_[i]; }
  /// An upper bound on the distance from the origin of G to any point of the gripper; a rotation
  /// by θ about any axis through the origin moves no point of the gripper farther than θ·radius().
  Scalar radius() const { return radius_; }
  /// The smallest extent of any box (a scene voxel must be smaller, see PlanChecker).
  Scalar smallest_extent() const {
    return std::min(geometry_.palm_size.minCoeff(), geometry_.finger_size.minCoeff());
  }

 private:
  GripperGeometry<Scalar> geometry_;
  std::array<std::shared_ptr<fcl::Box<Scalar>>, parts> shapes_;
  std::array<Iso3, parts> poses_;
  Scalar radius_ = Scalar(0);
};

using Gripperf = Gripper<float>;
using Gripperd = Gripper<double>;

}  // namespace gmap
