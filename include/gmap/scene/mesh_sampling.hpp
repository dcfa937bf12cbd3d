/// @file
/// gmap::scene::MeshSampler: area-weighted uniform sampling of the surface of a posed
/// ArticulatedObject, with the link id of every point — a camera-free source of labelled clouds
/// for tests and a fallback when no ray caster is available. Seeded and deterministic.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/scene/articulated_object.hpp"

namespace gmap::scene {

/// Samples points uniformly by area over all triangles of an object's links.
///
/// Triangle t is picked with probability area_t / Σ area (areas do not change under the rigid
/// link motions, so they are computed once), then a point uniformly inside it with
/// p = (1 − √r₁)·a + √r₁(1 − r₂)·b + √r₁·r₂·c (Osada et al. 2002, "Shape distributions", eq. 1),
/// r₁, r₂ uniform in [0, 1) from std::mt19937_64 (whose output the C++ standard fixes, so a
/// seed gives the same points on every platform).
///
/// Lifetime: the sampler keeps a reference to `obj`; the object must outlive it and its meshes
/// must not change. sample() allocates only when the outputs need resizing.
template <class Scalar>
class MeshSampler {
 public:
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;

  /// Precomputes the triangle areas of every link mesh.
  /// @throws gmap::invalid_argument if a face index is out of range or the total area is zero.
  explicit MeshSampler(const ArticulatedObject<Scalar>& obj) : obj_(obj) {
    double total = 0;
    for (std::size_t l = 0; l < obj.links.size(); ++l)
      for (std::size_t m = 0; m < obj.links[l].meshes.size(); ++m) {
        const auto& mesh = obj.links[l].meshes[m];
        if (mesh.F.size() > 0 && (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= mesh.V.rows()))
          gmap::detail::raise<invalid_argument>("scene::MeshSampler", "a mesh of link '",
                                                obj.links[l].name,
                                                "' has face indices outside [0, #V)");
        for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
          const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).template cast<double>();
          const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).template cast<double>();
          const Eigen::Vector3d c = mesh.V.row(mesh.F(f, 2)).template cast<double>();
          const double area = 0.5 * (b - a).cross(c - a).norm();
          if (!(area > 0)) continue;  // degenerate (or NaN) triangles are never sampled
          total += area;
          cumulative_.push_back(total);
          tri_.push_back({static_cast<int>(l), static_cast<int>(m), static_cast<int>(f)});
        }
      }
    if (!(total > 0) || !std::isfinite(total))
      gmap::detail::raise<invalid_argument>("scene::MeshSampler", "object '", obj.name,
                                            "' has no triangle with positive finite area; add "
                                            "link meshes");
    total_area_ = total;
  }

  /// Total surface area Σ area_t of all link meshes (m²).
  double total_area() const { return total_area_; }

  /// Draws N surface points of the object posed by T_world_link.
  /// @param[in]  T_world_link  #links poses (forward_kinematics)
  /// @param[in]  N             number of points, N ≥ 0
  /// @param[in]  seed          random seed
  /// @param[out] P             N by 3 points in the world frame
  /// @param[out] link_id       N link indices (into obj.links)
  /// @throws gmap::invalid_argument if N < 0 or T_world_link has the wrong size.
  template <class DerivedP, class DerivedL>
  void sample(const std::vector<Iso3>& T_world_link, Eigen::Index N, std::uint64_t seed,
              Eigen::PlainObjectBase<DerivedP>& P,
              Eigen::PlainObjectBase<DerivedL>& link_id) const {
    using std::sqrt;
    if (N < 0)
      gmap::detail::raise<invalid_argument>("scene::MeshSampler::sample", "N = ", N, " < 0");
    if (T_world_link.size() != obj_.links.size())
      gmap::detail::raise<invalid_argument>("scene::MeshSampler::sample", "got ",
                                            T_world_link.size(), " link poses for ",
                                            obj_.links.size(),
                                            " links; pass forward_kinematics' "
                                            "output");
    P.resize(N, 3);
    link_id.resize(N, 1);
    std::mt19937_64 rng(seed);
    // 53 random bits -> [0, 1): exact and the same on every platform.
    auto uniform = [&rng] { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };
    for (Eigen::Index i = 0; i < N; ++i) {
      const double u = uniform() * total_area_;
      std::size_t t = static_cast<std::size_t>(
          std::upper_bound(cumulative_.begin(), cumulative_.end(), u) - cumulative_.begin());
      if (t >= tri_.size()) t = tri_.size() - 1;
      const Tri& tr = tri_[t];
      const auto& mesh =
          obj_.links[static_cast<std::size_t>(tr.link)].meshes[static_cast<std::size_t>(tr.mesh)];
      const Scalar r1 = sqrt(Scalar(uniform())), r2 = Scalar(uniform());
      const Eigen::Matrix<Scalar, 3, 1> p =
          (Scalar(1) - r1) * mesh.V.row(mesh.F(tr.face, 0)).transpose() +
          r1 * (Scalar(1) - r2) * mesh.V.row(mesh.F(tr.face, 1)).transpose() +
          r1 * r2 * mesh.V.row(mesh.F(tr.face, 2)).transpose();
      P.row(i) = (T_world_link[static_cast<std::size_t>(tr.link)] * p).transpose();
      link_id(i) = tr.link;
    }
  }

 private:
  struct Tri {
    int link, mesh, face;
  };
  const ArticulatedObject<Scalar>& obj_;
  std::vector<double> cumulative_;
  std::vector<Tri> tri_;
  double total_area_ = 0;
};

/// One-shot wrapper: MeshSampler(obj).sample(T_world_link, N, seed, P, link_id).
/// @throws as MeshSampler's constructor and sample().
template <class Scalar, class DerivedP, class DerivedL>
void sample_surface(const ArticulatedObject<Scalar>& obj,
                    const std::vector<Eigen::Transform<Scalar, 3, Eigen::Isometry>>& T_world_link,
                    Eigen::Index N, std::uint64_t seed, Eigen::PlainObjectBase<DerivedP>& P,
                    Eigen::PlainObjectBase<DerivedL>& link_id) {
  MeshSampler<Scalar>(obj).sample(T_world_link, N, seed, P, link_id);
}

}  // namespace gmap::scene
