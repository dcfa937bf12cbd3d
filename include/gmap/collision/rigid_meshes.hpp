/// @file
/// gmap::RigidMeshes: rigid triangle-mesh bodies (e.g. the links of an articulated object) as
/// FCL bounding-volume hierarchies, built once, then tested for intersection pairwise at any
/// poses (only the transforms change between queries).
#pragma once

#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/collision_object.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstddef>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

#include "gmap/core/error.hpp"

namespace gmap {

/// A set of rigid bodies, each the union of triangle meshes given in the body's own frame, as
/// FCL BVHs (fcl::BVHModel<OBBRSS>). Two bodies collide when a triangle of one intersects a
/// triangle of the other (surfaces: a body wholly inside another without touching its surface is
/// not reported). A body without triangles never collides.
///
/// Not thread-safe: intersects() moves the bodies' FCL objects to the poses it is given.
/// @tparam Scalar float or double (FCL 0.7 is templated on its scalar)
template <class Scalar>
class RigidMeshes {
 public:
  static_assert(std::is_floating_point_v<Scalar>,
                "gmap::RigidMeshes: Scalar must be float or double");
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  using Vertices = Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>;
  using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

  /// Adds an empty body; returns its index (0, 1, ...).
  std::size_t add_body() {
    bodies_.emplace_back();
    return bodies_.size() - 1;
  }

  /// Adds a mesh (V: #V × 3 in the body's frame, F: #F × 3 vertex indices) to body `body`.
  /// Must precede finalize().
  /// @throws gmap::invalid_argument for an unknown body, non-finite vertices or an index outside
  ///         [0, #V); gmap::runtime_error after finalize()
  void add_mesh(std::size_t body, const Vertices& V, const Faces& F) {
    if (finalized_)
      detail::raise<runtime_error>("RigidMeshes::add_mesh",
                                   "called after finalize(); add every mesh first");
    if (body >= bodies_.size())
      detail::raise<invalid_argument>("RigidMeshes::add_mesh", "body ", body, " does not exist (",
                                      bodies_.size(), " bodies); call add_body() first");
    if (!V.allFinite())
      detail::raise<invalid_argument>("RigidMeshes::add_mesh",
                                      "vertices must be finite; remove NaN/inf vertices");
    if (F.size() > 0 && (F.minCoeff() < 0 || F.maxCoeff() >= V.rows()))
      detail::raise<invalid_argument>("RigidMeshes::add_mesh", "face indices must be in [0, ",
                                      V.rows(), "); fix the mesh's faces");
    Body& b = bodies_[body];
    const int base = int(b.vertices.size());
    for (Eigen::Index i = 0; i < V.rows(); ++i) b.vertices.emplace_back(V(i, 0), V(i, 1), V(i, 2));
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      b.triangles.emplace_back(base + F(f, 0), base + F(f, 1), base + F(f, 2));
  }

  /// Builds every body's BVH (once; later queries only move them).
  void finalize() {
    if (finalized_) return;
    for (Body& b : bodies_) {
      if (b.triangles.empty()) continue;
      auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSS<Scalar>>>();
      model->beginModel(int(b.triangles.size()), int(b.vertices.size()));
      model->addSubModel(b.vertices, b.triangles);
      model->endModel();
      b.object = std::make_unique<fcl::CollisionObject<Scalar>>(std::move(model));
      b.vertices = {};
      b.triangles = {};
    }
    finalized_ = true;
  }

  /// Number of bodies.
  std::size_t size() const { return bodies_.size(); }

  /// Whether body `a` at pose T_a intersects body `b` at pose T_b (poses: world from body).
  /// @throws gmap::invalid_argument for an unknown body or a == b; gmap::runtime_error before
  ///         finalize()
  bool intersects(std::size_t a, const Iso3& T_a, std::size_t b, const Iso3& T_b) {
    if (!finalized_)
      detail::raise<runtime_error>("RigidMeshes::intersects", "call finalize() first");
    if (a >= bodies_.size() || b >= bodies_.size() || a == b)
      detail::raise<invalid_argument>("RigidMeshes::intersects", "bodies ", a, " and ", b,
                                      " must be two different bodies of ", bodies_.size());
    fcl::CollisionObject<Scalar>* oa = bodies_[a].object.get();
    fcl::CollisionObject<Scalar>* ob = bodies_[b].object.get();
    if (!oa || !ob) return false;
    oa->setTransform(T_a);
    oa->computeAABB();
    ob->setTransform(T_b);
    ob->computeAABB();
    result_.clear();
    fcl::collide(oa, ob, request_, result_);
    return result_.isCollision();
  }

 private:
  struct Body {
    std::vector<fcl::Vector3<Scalar>> vertices;
    std::vector<fcl::Triangle> triangles;
    std::unique_ptr<fcl::CollisionObject<Scalar>> object;
  };
  std::vector<Body> bodies_;
  bool finalized_ = false;
  fcl::CollisionRequest<Scalar> request_;
  fcl::CollisionResult<Scalar> result_;
};

}  // namespace gmap
