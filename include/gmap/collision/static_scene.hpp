/// @file
/// gmap::StaticScene: the static obstacles (the cloud minus the moving part) as one FCL collision
/// object, built once — an octree (fcl::OcTree over octomap) or a BVH of voxel cubes.
#pragma once

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/geometry/octree/octree.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision_object.h>
#include <octomap/OcTree.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "gmap/core/error.hpp"

namespace gmap {

/// How the static scene is represented in FCL.
enum class SceneRepresentation {
  /// fcl::OcTree over an octomap::OcTree whose occupied leaves are the voxels (the default: on
  /// 8192 points it builds ~200× faster than the BVH, 2 ms vs 0.5 s, and checks a plan ~3×
  /// faster; see benchmarks/collision/README.md).
  octree,
  /// fcl::BVHModel<OBBRSS> of the voxels' cubes (12 triangles each).
  box_bvh,
};

/// Options of StaticScene.
template <class Scalar>
struct StaticSceneOptions {
  /// Edge of a voxel, metres: every static point fills the axis-aligned cube of the grid
  /// {k·resolution} that contains it. Must be smaller than the gripper's smallest box extent.
  Scalar resolution = Scalar(0.01);
  /// Octree or BVH of cubes; both give the same set of voxels.
  SceneRepresentation representation = SceneRepresentation::octree;
};

/// The static part of a scene: every point that does not move, voxelized on the grid of cubes
/// [k·r, (k+1)·r)³ (r = resolution, k integer; octomap's key convention), as one FCL collision
/// object in the cloud's frame (identity transform). Built once; queries only move the gripper.
///
/// @tparam Scalar float or double.
template <class Scalar>
class StaticScene {
 public:
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Points = Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>;
  static_assert(std::is_floating_point_v<Scalar>,
                "gmap::StaticScene: Scalar must be float or double");

  /// Builds the scene from all points of P.
  /// @param[in] P #P by 3 points (the cloud's frame)
  /// @throws gmap::invalid_argument if P is empty, not #P by 3, holds a non-finite value, lies
  ///         outside ±32767·resolution, or the resolution is not finite and positive.
  template <class DerivedP>
  explicit StaticScene(const Eigen::MatrixBase<DerivedP>& P,
                       const StaticSceneOptions<Scalar>& options = {})
      : options_(options) {
    check_points(P);
    std::vector<Eigen::Index> keep(std::size_t(P.rows()));
    for (Eigen::Index i = 0; i < P.rows(); ++i) keep[std::size_t(i)] = i;
    build(P, keep);
  }

  /// Builds the scene from the points of P whose `moving` entry is zero (the moving part, true or
  /// non-zero, is excluded).
  /// @param[in] P      #P by 3 points
  /// @param[in] moving #P mask (any scalar type; non-zero = point of the moving part)
  /// @throws gmap::invalid_argument as above, if the mask's size is not #P, or if no static point
  ///         remains (an empty scene).
  template <class DerivedP, class DerivedM>
  StaticScene(const Eigen::MatrixBase<DerivedP>& P, const Eigen::MatrixBase<DerivedM>& moving,
              const StaticSceneOptions<Scalar>& options = {})
      : options_(options) {
    check_points(P);
    if (moving.size() != P.rows())
      detail::raise<invalid_argument>("StaticScene", "the moving mask has ", moving.size(),
                                      " entries but P has ", P.rows(),
                                      " points; pass one mask entry per point");
    std::vector<Eigen::Index> keep;
    keep.reserve(std::size_t(P.rows()));
    for (Eigen::Index i = 0; i < P.rows(); ++i)
      if (moving(i) == typename DerivedM::Scalar(0)) keep.push_back(i);
    build(P, keep);
  }

  /// Builds the scene from the points of P not listed in `moving` (indices of the moving part).
  /// @param[in] P      #P by 3 points
  /// @param[in] moving indices into P, each in [0, #P); duplicates are allowed
  /// @throws gmap::invalid_argument as above, if an index is out of range, or if no static point
  ///         remains.
  template <class DerivedP>
  StaticScene(const Eigen::MatrixBase<DerivedP>& P, const std::vector<Eigen::Index>& moving,
              const StaticSceneOptions<Scalar>& options = {})
      : options_(options) {
    check_points(P);
    std::vector<char> is_moving(std::size_t(P.rows()), 0);
    for (Eigen::Index i : moving) {
      if (i < 0 || i >= P.rows())
        detail::raise<invalid_argument>("StaticScene", "moving index ", i,
                                        " is outside [0, #P = ", P.rows(),
                                        "); pass indices of rows of P");
      is_moving[std::size_t(i)] = 1;
    }
    std::vector<Eigen::Index> keep;
    keep.reserve(std::size_t(P.rows()));
    for (Eigen::Index i = 0; i < P.rows(); ++i)
      if (!is_moving[std::size_t(i)]) keep.push_back(i);
    build(P, keep);
  }

  StaticScene(const StaticScene&) = delete;
  StaticScene& operator=(const StaticScene&) = delete;
  StaticScene(StaticScene&&) = default;
  StaticScene& operator=(StaticScene&&) = default;

  /// The FCL object to query against (identity transform; its geometry is read-only, so several
  /// threads may query it at once).
  const fcl::CollisionObject<Scalar>& object() const { return *object_; }
  /// The options it was built with.
  const StaticSceneOptions<Scalar>& options() const { return options_; }
  /// Voxel edge length r.
  Scalar resolution() const { return options_.resolution; }
  /// #V by 3 centres of the occupied voxels (each voxel is the cube centre ± r/2).
  const Points& voxels() const { return voxels_; }

 private:
  template <class DerivedP>
  void check_points(const Eigen::MatrixBase<DerivedP>& P) const {
    if (!std::isfinite(options_.resolution) || !(options_.resolution > Scalar(0)))
      detail::raise<invalid_argument>("StaticScene", "resolution must be finite and positive, got ",
                                      options_.resolution, "; pass a voxel edge in metres");
    if (P.cols() != 3)
      detail::raise<invalid_argument>("StaticScene", "P must be #P by 3, got ", P.rows(), " by ",
                                      P.cols(), "; pass one point per row");
    if (P.rows() == 0)
      detail::raise<invalid_argument>("StaticScene",
                                      "the cloud is empty; pass at least one static point");
    if (!P.allFinite())
      detail::raise<invalid_argument>("StaticScene",
                                      "P holds NaN or infinite coordinates; remove those points");
  }

  template <class DerivedP>
  void build(const Eigen::MatrixBase<DerivedP>& P, const std::vector<Eigen::Index>& keep) {
    if (keep.empty())
      detail::raise<invalid_argument>(
          "StaticScene",
          "no static point is left once the moving part is removed (empty scene); "
          "pass a cloud that contains points outside the moving part");
    // Keys as octomap computes them (floor(x / r) in double), so both representations and the
    // octree's own lookups agree on which voxel a point falls in.
    const double inv = 1.0 / double(options_.resolution);
    constexpr std::int64_t half = 32768;
    std::vector<std::uint64_t> keys;
    keys.reserve(keep.size());
    for (Eigen::Index i : keep) {
      std::uint64_t packed = 0;
      for (int c = 0; c < 3; ++c) {
        const std::int64_t k = std::int64_t(std::floor(inv * double(P(i, c))));
        if (k < -half + 1 || k >= half)
          detail::raise<invalid_argument>("StaticScene", "point ", i, " lies farther than ",
                                          (half - 1) * double(options_.resolution),
                                          " from the origin for resolution ", options_.resolution,
                                          "; centre the cloud or use a coarser resolution");
        packed |= std::uint64_t(k + half) << (16 * c);
      }
      keys.push_back(packed);
    }
    std::sort(keys.begin(), keys.end());
    keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    const Scalar r = options_.resolution;
    voxels_.resize(Eigen::Index(keys.size()), 3);
    for (std::size_t v = 0; v < keys.size(); ++v)
      for (int c = 0; c < 3; ++c) {
        const std::int64_t k = std::int64_t((keys[v] >> (16 * c)) & 0xffff) - half;
        voxels_(Eigen::Index(v), c) = Scalar((double(k) + 0.5) * double(r));
      }

    std::shared_ptr<fcl::CollisionGeometry<Scalar>> geometry;
    if (options_.representation == SceneRepresentation::octree) {
      auto tree = std::make_shared<octomap::OcTree>(double(r));
      const float occupied = tree->getClampingThresMaxLog();
      for (std::uint64_t packed : keys) {
        const octomap::OcTreeKey key(octomap::key_type(packed & 0xffff),
                                     octomap::key_type((packed >> 16) & 0xffff),
                                     octomap::key_type((packed >> 32) & 0xffff));
        tree->setNodeValue(key, occupied, /*lazy_eval=*/true);
      }
      tree->updateInnerOccupancy();  // inner nodes carry the max of their children for pruning
      geometry = std::make_shared<fcl::OcTree<Scalar>>(
          std::shared_ptr<const octomap::OcTree>(std::move(tree)));
    } else {
      auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSS<Scalar>>>();
      std::vector<fcl::Vector3<Scalar>> vertices;
      std::vector<fcl::Triangle> triangles;
      vertices.reserve(keys.size() * 8);
      triangles.reserve(keys.size() * 12);
      // Unit cube corners (bit c of the index = +half along axis c) and its 12 outward triangles.
      static constexpr int faces[12][3] = {{0, 2, 3}, {0, 3, 1}, {4, 5, 7}, {4, 7, 6},
                                           {0, 1, 5}, {0, 5, 4}, {2, 6, 7}, {2, 7, 3},
                                           {0, 4, 6}, {0, 6, 2}, {1, 3, 7}, {1, 7, 5}};
      const Scalar h = r / Scalar(2);
      for (Eigen::Index v = 0; v < voxels_.rows(); ++v) {
        const std::size_t base = vertices.size();
        for (int corner = 0; corner < 8; ++corner)
          vertices.emplace_back(voxels_(v, 0) + ((corner & 1) ? h : -h),
                                voxels_(v, 1) + ((corner & 2) ? h : -h),
                                voxels_(v, 2) + ((corner & 4) ? h : -h));
        for (const auto& f : faces) triangles.emplace_back(base + f[0], base + f[1], base + f[2]);
      }
      model->beginModel(int(triangles.size()), int(vertices.size()));
      model->addSubModel(vertices, triangles);
      model->endModel();
      geometry = std::move(model);
    }
    object_ = std::make_unique<fcl::CollisionObject<Scalar>>(geometry);
    object_->computeAABB();
  }

  StaticSceneOptions<Scalar> options_;
  Points voxels_;
  std::unique_ptr<fcl::CollisionObject<Scalar>> object_;
};

using StaticScenef = StaticScene<float>;
using StaticScened = StaticScene<double>;

}  // namespace gmap
