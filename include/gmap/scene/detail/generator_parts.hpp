/// @file
/// Building blocks of the procedural generator: box and cylinder meshes, and the parts that
/// articulated furniture is assembled from (open carcass, shelves, side- and bottom-hinged
/// doors, drawers, bar and knob handles), with their joints.
///
/// Object frame of every generated object: x points to the FRONT (the side the doors open
/// toward and drawers slide out of), y to the object's left (the viewer's right when facing
/// the front), z up; the origin is the centre of the footprint on the floor.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/detail/generator_random.hpp"

namespace gmap::scene::detail {

using V3 = Eigen::Vector3d;

/// Accumulates triangles of one link (double precision, link frame).
struct MeshBuilder {
  std::vector<V3> V;
  std::vector<Eigen::Vector3i> F;

  /// An axis-aligned box [lo, hi], outward CCW faces.
  void box(const V3& lo, const V3& hi) {
    const int b = int(V.size());
    for (int i = 0; i < 8; ++i)
      V.emplace_back((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(),
                     (i & 4) ? hi.z() : lo.z());
    // Quads (outward normals): -x, +x, -y, +y, -z, +z.
    const int q[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},
                         {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    for (const auto& f : q) {
      F.emplace_back(b + f[0], b + f[1], b + f[2]);
      F.emplace_back(b + f[0], b + f[2], b + f[3]);
    }
  }
  /// A box given by centre and half extents.
  void box_c(const V3& c, const V3& half) { box(c - half, c + half); }

  /// A closed cylinder from p0 to p1 with `segments` sides.
  void cylinder(const V3& p0, const V3& p1, double radius, int segments = 16) {
    const V3 a = (p1 - p0).normalized();
    const V3 u = (std::abs(a.x()) < 0.9 ? V3(V3::UnitX()) : V3(V3::UnitY())).cross(a).normalized();
    const V3 w = a.cross(u);
    const int b = int(V.size());
    for (int i = 0; i < segments; ++i) {
      const double t = 6.283185307179586 * i / segments;
      const V3 r = radius * (std::cos(t) * u + std::sin(t) * w);
      V.push_back(p0 + r);
      V.push_back(p1 + r);
    }
    const int c0 = int(V.size());
    V.push_back(p0);
    V.push_back(p1);
    for (int i = 0; i < segments; ++i) {
      const int j = (i + 1) % segments;
      const int a0 = b + 2 * i, a1 = b + 2 * i + 1, b0 = b + 2 * j, b1 = b + 2 * j + 1;
      F.emplace_back(a0, b0, b1);
      F.emplace_back(a0, b1, a1);
      F.emplace_back(c0, b0, a0);
      F.emplace_back(c0 + 1, a1, b1);
    }
  }

  template <class Scalar>
  TriangleMesh<Scalar> mesh() const {
    TriangleMesh<Scalar> m;
    m.V.resize(Eigen::Index(V.size()), 3);
    m.F.resize(Eigen::Index(F.size()), 3);
    for (std::size_t i = 0; i < V.size(); ++i)
      m.V.row(Eigen::Index(i)) = V[i].cast<Scalar>().transpose();
    for (std::size_t i = 0; i < F.size(); ++i) m.F.row(Eigen::Index(i)) = F[i].transpose();
    return m;
  }
};

/// Handle styles.
enum class HandleStyle { bar, knob, none };

/// Assembles an ArticulatedObject<double>: links[0] is the base; parts are children of the
/// base through revolute or prismatic joints whose closed end is `lower` = 0.
struct ObjectBuilder {
  ArticulatedObject<double> obj;
  std::vector<MeshBuilder> meshes;
  int n_doors = 0, n_drawers = 0;

  ObjectBuilder(const std::string& name, const std::string& category) {
    obj.name = name;
    obj.category = category;
    // Category builders hold references into `meshes` across add_part calls: never reallocate.
    meshes.reserve(kMaxLinks);
    add_link("base");
  }

  static constexpr std::size_t kMaxLinks = 64;

  int add_link(const std::string& semantic) {
    if (meshes.size() >= kMaxLinks)
      gmap::detail::raise<runtime_error>("scene::generate_object", "too many links");
    Link<double> l;
    l.name = "link_" + std::to_string(obj.links.size());
    l.semantic = semantic;
    obj.links.push_back(l);
    meshes.emplace_back();
    return int(obj.links.size()) - 1;
  }
  MeshBuilder& base() { return meshes[0]; }

  /// A movable part attached to the base at joint frame `origin` (axis-aligned joint frame).
  int add_part(const std::string& semantic, ArticulationType type, const V3& origin, const V3& axis,
               double upper) {
    const int l = add_link(semantic);
    ArticulatedJoint<double> j;
    j.name = "joint_" + std::to_string(obj.joints.size());
    j.type = type;
    j.parent = 0;
    j.child = l;
    j.T_parent_joint = Eigen::Isometry3d::Identity();
    j.T_parent_joint.translation() = origin;
    j.axis = axis;
    j.lower = 0;
    j.upper = upper;
    j.closed_end = ClosedEnd::lower;
    obj.joints.push_back(j);
    return l;
  }

  /// Open-front carcass of depth D (x), width W (y), height H (z), wall thickness t, bottom at
  /// z0; optional back panel. Front face at x = D/2.
  void carcass(double W, double D, double H, double t, double z0 = 0, bool back = true) {
    MeshBuilder& m = base();
    if (back) m.box(V3(-D / 2, -W / 2, z0), V3(-D / 2 + t, W / 2, z0 + H));
    m.box(V3(-D / 2, -W / 2, z0), V3(D / 2, -W / 2 + t, z0 + H));
    m.box(V3(-D / 2, W / 2 - t, z0), V3(D / 2, W / 2, z0 + H));
    m.box(V3(-D / 2, -W / 2 + t, z0), V3(D / 2, W / 2 - t, z0 + t));
    m.box(V3(-D / 2, -W / 2 + t, z0 + H - t), V3(D / 2, W / 2 - t, z0 + H));
  }

  /// A handle on a part's front face (the face x = x_face of the part's link frame), centred at
  /// (y, z); `vertical` bar or horizontal bar of length `len`, or a knob.
  static void handle(MeshBuilder& m, HandleStyle style, double x_face, double y, double z,
                     double len, bool vertical, Rng& rng) {
    if (style == HandleStyle::none) return;
    const double standoff = rng.uniform(0.02, 0.04);
    const double r = rng.uniform(0.006, 0.012);
    if (style == HandleStyle::knob) {
      const double kr = rng.uniform(0.012, 0.022);
      m.cylinder(V3(x_face, y, z), V3(x_face + standoff * 0.6, y, z), r * 0.8, 12);
      m.cylinder(V3(x_face + standoff * 0.6, y, z), V3(x_face + standoff, y, z), kr, 16);
      return;
    }
    const V3 d = vertical ? V3(0, 0, len / 2) : V3(0, len / 2, 0);
    const V3 c(x_face + standoff, y, z);
    m.cylinder(c - d, c + d, r, 12);
    const double post = r * 0.9;
    const V3 e = d * 0.85;
    m.box(V3(x_face, y, z) - e - V3(0, post, post),
          V3(x_face + standoff, y, z) - e + V3(0, post, post));
    m.box(V3(x_face, y, z) + e - V3(0, post, post),
          V3(x_face + standoff, y, z) + e + V3(0, post, post));
  }

  /// A side-hinged overlay door covering the opening y ∈ [y0, y1], z ∈ [z0, z1] of a front at
  /// x = x_front. hinge_left: hinge on the +y side. Opens toward +x by up to `range` rad.
  int side_door(double x_front, double y0, double y1, double z0, double z1, double thick,
                bool hinge_left, double range, HandleStyle hs, Rng& rng,
                const std::string& semantic = "door") {
    const double w = y1 - y0, h = z1 - z0;
    // Rotation about +z moves a point at −y of the hinge toward +x (see the file comment).
    const V3 origin(x_front, hinge_left ? y1 : y0, z0);
    const V3 axis = hinge_left ? V3(V3::UnitZ()) : V3(-V3::UnitZ());
    const int l = add_part(semantic, ArticulationType::revolute, origin, axis, range);
    MeshBuilder& m = meshes[std::size_t(l)];
    const double s = hinge_left ? -1.0 : 1.0;  // direction from the hinge to the free edge
    m.box(V3(0, std::min(0.0, s * w), 0), V3(thick, std::max(0.0, s * w), h));
    const double inset = std::min(0.05, 0.15 * w);
    handle(m, hs, thick, s * (w - inset), h * rng.uniform(0.4, 0.6), std::min(0.3, 0.45 * h), true,
           rng);
    ++n_doors;
    return l;
  }

  /// A bottom-hinged door (oven, dishwasher): hinge along y at the bottom of the opening, opens
  /// toward +x (rotation about +y).
  int bottom_door(double x_front, double y0, double y1, double z0, double z1, double thick,
                  double range, HandleStyle hs, Rng& rng) {
    const double w = y1 - y0, h = z1 - z0;
    const V3 origin(x_front, 0.5 * (y0 + y1), z0);
    const int l = add_part("door", ArticulationType::revolute, origin, V3::UnitY(), range);
    MeshBuilder& m = meshes[std::size_t(l)];
    m.box(V3(0, -w / 2, 0), V3(thick, w / 2, h));
    handle(m, hs, thick, 0, h - std::min(0.06, 0.12 * h), std::min(0.7 * w, 0.5), false, rng);
    ++n_doors;
    return l;
  }

  /// A drawer filling the opening y ∈ [y0, y1], z ∈ [z0, z1]: an overlay front at x = x_front and
  /// a box of depth `depth` behind it; slides along +x by up to `range` m.
  int drawer(double x_front, double y0, double y1, double z0, double z1, double thick, double depth,
             double range, HandleStyle hs, Rng& rng) {
    const double w = y1 - y0, h = z1 - z0;
    const V3 origin(x_front, 0.5 * (y0 + y1), z0);
    const int l = add_part("drawer", ArticulationType::prismatic, origin, V3::UnitX(), range);
    MeshBuilder& m = meshes[std::size_t(l)];
    m.box(V3(0, -w / 2, 0), V3(thick, w / 2, h));
    const double bt = std::min(0.012, 0.3 * thick + 0.004);  // box walls
    const double bw = w / 2 - 0.015, bh = std::max(0.03, h - 0.03);
    m.box(V3(-depth, -bw, 0.01), V3(0, bw, 0.01 + bt));
    m.box(V3(-depth, -bw, 0.01), V3(0, -bw + bt, bh));
    m.box(V3(-depth, bw - bt, 0.01), V3(0, bw, bh));
    m.box(V3(-depth, -bw, 0.01), V3(-depth + bt, bw, bh));
    handle(m, hs, thick, 0, h * 0.5 + (hs == HandleStyle::knob ? 0 : 0.0), std::min(0.6 * w, 0.3),
           false, rng);
    ++n_drawers;
    return l;
  }

  template <class Scalar>
  ArticulatedObject<Scalar> finish() {
    for (std::size_t i = 0; i < obj.links.size(); ++i) {
      obj.links[i].meshes.clear();
      if (!meshes[i].F.empty()) obj.links[i].meshes.push_back(meshes[i].mesh<double>());
    }
    return obj.template cast<Scalar>();
  }
};

inline HandleStyle random_handle(Rng& rng, double p_knob = 0.3) {
  return rng.bernoulli(p_knob) ? HandleStyle::knob : HandleStyle::bar;
}

}  // namespace gmap::scene::detail
