/// @file
/// gmap::scene::parse_urdf / load_urdf: an ArticulatedObject from a URDF file, with gmap's own
/// XML reader (no urdfdom), tolerant of what PartNet-Mobility files contain and strict about
/// what they must not: <limit> without effort/velocity, "-0.0", continuous joints, links without
/// geometry (helper links), repeated <visual> names and mesh paths relative to the URDF are
/// accepted; a value that is not a number (3763's upper="-z0.008…") is refused with an error
/// naming the file, the joint and the attribute.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/detail/xml.hpp"

namespace gmap::scene {

/// Geometry kinds of a URDF <visual>.
enum class UrdfGeometry { mesh, box, cylinder, sphere };

/// One <visual> of a link, before its mesh is loaded.
template <class Scalar>
struct UrdfVisual {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using Iso3 = Eigen::Transform<Scalar, 3, Eigen::Isometry>;
  int link = -1;                          ///< index into the object's links
  std::string name;                       ///< <visual name> (not unique in PartNet-Mobility)
  Iso3 T_link_visual = Iso3::Identity();  ///< <visual><origin>
  UrdfGeometry geometry = UrdfGeometry::mesh;
  std::string filename;       ///< mesh: resolved path (relative to the URDF's folder)
  Vec3 scale = Vec3::Ones();  ///< mesh scale
  Vec3 size = Vec3::Zero();   ///< box size
  Scalar radius = Scalar(0);  ///< cylinder, sphere
  Scalar length = Scalar(0);  ///< cylinder
};

/// A parsed URDF: the object (links without meshes, joints) and the visuals to load.
template <class Scalar>
struct UrdfModel {
  ArticulatedObject<Scalar> object;
  std::vector<UrdfVisual<Scalar>> visuals;
};

}  // namespace gmap::scene

namespace gmap::detail {

/// Context for URDF error messages: "<file>: joint 'x': ...".
struct UrdfContext {
  const std::string& file;
  std::string where;  // e.g. "joint 'joint_2'"
  [[noreturn]] void fail(const std::string& what, const std::string& fix) const {
    raise<runtime_error>("scene::load_urdf", file, ": ", where.empty() ? "" : where + ": ", what,
                         "; ", fix);
  }
};

/// Parses whitespace-separated finite numbers; strict (the whole token must be a number).
template <class Scalar>
void urdf_numbers(const UrdfContext& ctx, const XmlElement& el, const char* key,
                  const std::string& value, Scalar* out, int n) {
  std::size_t i = 0;
  int k = 0;
  auto bad = [&](const std::string& token) {
    ctx.fail(std::string("attribute '") + key + "' of <" + el.name + "> (line " +
                 std::to_string(el.line) + ") is \"" + value + "\": \"" + token +
                 "\" is not a finite number",
             "fix the value in the URDF");
  };
  while (true) {
    while (i < value.size() &&
           (value[i] == ' ' || value[i] == '\t' || value[i] == '\n' || value[i] == '\r'))
      ++i;
    if (i >= value.size()) break;
    std::size_t e = i;
    while (e < value.size() &&
           !(value[e] == ' ' || value[e] == '\t' || value[e] == '\n' || value[e] == '\r'))
      ++e;
    const std::string token = value.substr(i, e - i);
    if (k >= n)
      ctx.fail(std::string("attribute '") + key + "' of <" + el.name + "> (line " +
                   std::to_string(el.line) + ") is \"" + value + "\": more than " +
                   std::to_string(n) + " numbers",
               "give exactly " + std::to_string(n));
    const char* b = token.data();
    const char* end = token.data() + token.size();
    if (b != end && *b == '+') ++b;  // from_chars rejects a leading '+', XML Schema allows it
    double v = 0;
    const auto r = std::from_chars(b, end, v);
    // Finite in Scalar too: 1e99 is a double but overflows a float.
    if (r.ec != std::errc() || r.ptr != end || !std::isfinite(v) ||
        !std::isfinite(static_cast<double>(Scalar(v))))
      bad(token);
    out[k++] = Scalar(v) + Scalar(0);  // + 0 turns "-0.0" into +0
    i = e;
  }
  if (k != n)
    ctx.fail(std::string("attribute '") + key + "' of <" + el.name + "> (line " +
                 std::to_string(el.line) + ") is \"" + value + "\": " + std::to_string(k) +
                 " numbers",
             "give exactly " + std::to_string(n));
}

template <class Scalar>
Eigen::Matrix<Scalar, 3, 1> urdf_vec3(const UrdfContext& ctx, const XmlElement& el, const char* key,
                                      const Eigen::Matrix<Scalar, 3, 1>& dflt) {
  const std::string* v = el.attribute(key);
  if (!v) return dflt;
  Eigen::Matrix<Scalar, 3, 1> out;
  urdf_numbers(ctx, el, key, *v, out.data(), 3);
  return out;
}

template <class Scalar>
Scalar urdf_scalar(const UrdfContext& ctx, const XmlElement& el, const char* key, Scalar dflt) {
  const std::string* v = el.attribute(key);
  if (!v) return dflt;
  Scalar out;
  urdf_numbers(ctx, el, key, *v, &out, 1);
  return out;
}

/// <origin xyz rpy> → transform (URDF: R = Rz(yaw)·Ry(pitch)·Rx(roll)); identity if absent.
template <class Scalar>
Eigen::Transform<Scalar, 3, Eigen::Isometry> urdf_origin(const UrdfContext& ctx,
                                                         const XmlElement* origin) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  Eigen::Transform<Scalar, 3, Eigen::Isometry> T =
      Eigen::Transform<Scalar, 3, Eigen::Isometry>::Identity();
  if (!origin) return T;
  const Vec3 xyz = urdf_vec3<Scalar>(ctx, *origin, "xyz", Vec3::Zero());
  const Vec3 rpy = urdf_vec3<Scalar>(ctx, *origin, "rpy", Vec3::Zero());
  T.linear() = (Eigen::AngleAxis<Scalar>(rpy.z(), Vec3::UnitZ()) *
                Eigen::AngleAxis<Scalar>(rpy.y(), Vec3::UnitY()) *
                Eigen::AngleAxis<Scalar>(rpy.x(), Vec3::UnitX()))
                   .toRotationMatrix();
  T.translation() = xyz;
  return T;
}

inline const std::string& urdf_required(const UrdfContext& ctx, const XmlElement& el,
                                        const char* key) {
  const std::string* v = el.attribute(key);
  if (!v)
    ctx.fail(std::string("<") + el.name + "> (line " + std::to_string(el.line) +
                 ") has no attribute '" + key + "'",
             std::string("add ") + key + "=\"...\"");
  return *v;
}

/// Resolves a URDF mesh filename: "package://pkg/rest" and relative paths are taken relative to
/// the URDF's folder, "file://" is stripped, absolute paths are kept.
inline std::string urdf_resolve(const std::string& urdf_path, std::string filename) {
  namespace fs = std::filesystem;
  if (filename.rfind("file://", 0) == 0) filename = filename.substr(7);
  if (filename.rfind("package://", 0) == 0) {
    const std::size_t slash = filename.find('/', 10);
    filename = slash == std::string::npos ? std::string() : filename.substr(slash + 1);
  }
  const fs::path p(filename);
  if (p.is_absolute()) return p.lexically_normal().string();
  return (fs::path(urdf_path).parent_path() / p).lexically_normal().string();
}

}  // namespace gmap::detail

namespace gmap::scene {

/// Parses URDF text into an object (links in parent-first order, links[0] the root; joints in
/// the same order as their child links) and the list of visuals to load.
///
/// Joint semantics: revolute/prismatic need <limit> (lower/upper default to 0 per the URDF
/// spec; effort and velocity are optional); continuous joints get [−π, π]; fixed joints ignore
/// <axis> and <limit>; the axis defaults to (1, 0, 0) and is normalized. floating and planar
/// joints are refused. <collision> and <inertial> are ignored.
/// @param[in] text       the URDF document
/// @param[in] urdf_path  the file it came from: named in errors, mesh paths resolve against its
///                       folder
/// @throws gmap::runtime_error "[gmap] scene::load_urdf: <file>: joint 'j': attribute 'upper' of
///         <limit> ... is not a finite number; ..." for malformed values, and likewise for
///         missing names, unknown links, duplicate names, unsupported joint types, zero axes,
///         lower > upper, a link with two parents, several roots or a cycle.
template <class Scalar>
UrdfModel<Scalar> parse_urdf(std::string_view text, const std::string& urdf_path) {
  using Vec3 = Eigen::Matrix<Scalar, 3, 1>;
  using gmap::detail::UrdfContext;
  using gmap::detail::XmlElement;
  const XmlElement root = gmap::detail::parse_xml(text, urdf_path);
  UrdfContext top{urdf_path, ""};
  if (root.name != "robot")
    top.fail("the root element is <" + root.name + ">, not <robot>", "pass a URDF file");

  // Pass 1: links (document order) and their visuals.
  std::vector<Link<Scalar>> links;
  std::vector<UrdfVisual<Scalar>> visuals;
  std::map<std::string, int> link_of;
  for (const auto& el : root.children) {
    if (el.name != "link") continue;
    const std::string& name = gmap::detail::urdf_required(top, el, "name");
    UrdfContext ctx{urdf_path, "link '" + name + "'"};
    if (link_of.count(name)) ctx.fail("the link name is used twice", "rename one of them");
    link_of[name] = static_cast<int>(links.size());
    Link<Scalar> link;
    link.name = name;
    for (const auto& v : el.children) {
      if (v.name != "visual") continue;
      UrdfVisual<Scalar> vis;
      vis.link = link_of[name];
      if (const std::string* n = v.attribute("name")) vis.name = *n;
      vis.T_link_visual = gmap::detail::urdf_origin<Scalar>(ctx, v.child("origin"));
      const XmlElement* g = v.child("geometry");
      if (!g || g->children.empty())
        ctx.fail("a <visual> (line " + std::to_string(v.line) + ") has no <geometry>",
                 "add a <mesh>, <box>, <cylinder> or <sphere>");
      const XmlElement& shape = g->children.front();
      if (shape.name == "mesh") {
        vis.geometry = UrdfGeometry::mesh;
        vis.filename = gmap::detail::urdf_resolve(
            urdf_path, gmap::detail::urdf_required(ctx, shape, "filename"));
        vis.scale = gmap::detail::urdf_vec3<Scalar>(ctx, shape, "scale", Vec3::Ones());
      } else if (shape.name == "box") {
        vis.geometry = UrdfGeometry::box;
        gmap::detail::urdf_required(ctx, shape, "size");
        vis.size = gmap::detail::urdf_vec3<Scalar>(ctx, shape, "size", Vec3::Zero());
        if (!(vis.size.minCoeff() > Scalar(0)))
          ctx.fail(
              "<box> (line " + std::to_string(shape.line) + ") has a size that is not positive",
              "give three positive extents in metres");
      } else if (shape.name == "cylinder") {
        vis.geometry = UrdfGeometry::cylinder;
        gmap::detail::urdf_required(ctx, shape, "radius");
        gmap::detail::urdf_required(ctx, shape, "length");
        vis.radius = gmap::detail::urdf_scalar<Scalar>(ctx, shape, "radius", Scalar(0));
        vis.length = gmap::detail::urdf_scalar<Scalar>(ctx, shape, "length", Scalar(0));
        if (!(vis.radius > Scalar(0) && vis.length > Scalar(0)))
          ctx.fail("<cylinder> (line " + std::to_string(shape.line) +
                       ") has a radius or length that is not positive",
                   "give a positive radius and length in metres");
      } else if (shape.name == "sphere") {
        vis.geometry = UrdfGeometry::sphere;
        gmap::detail::urdf_required(ctx, shape, "radius");
        vis.radius = gmap::detail::urdf_scalar<Scalar>(ctx, shape, "radius", Scalar(0));
        if (!(vis.radius > Scalar(0)))
          ctx.fail("<sphere> (line " + std::to_string(shape.line) +
                       ") has a radius that is not positive",
                   "give a positive radius in metres");
      } else {
        ctx.fail("unsupported geometry <" + shape.name + ">",
                 "use <mesh>, <box>, <cylinder> or <sphere>");
      }
      visuals.push_back(std::move(vis));
    }
    links.push_back(std::move(link));
  }
  if (links.empty()) top.fail("the robot has no <link>", "add at least one link");

  // Pass 2: joints.
  std::vector<ArticulatedJoint<Scalar>> joints;
  std::map<std::string, int> joint_names;
  std::vector<int> parent_joint_of(links.size(), -1);
  for (const auto& el : root.children) {
    if (el.name != "joint") continue;
    const std::string& name = gmap::detail::urdf_required(top, el, "name");
    UrdfContext ctx{urdf_path, "joint '" + name + "'"};
    if (joint_names.count(name)) ctx.fail("the joint name is used twice", "rename one of them");
    joint_names[name] = static_cast<int>(joints.size());
    ArticulatedJoint<Scalar> J;
    J.name = name;
    const std::string& type = gmap::detail::urdf_required(ctx, el, "type");
    if (type == "revolute") {
      J.type = ArticulationType::revolute;
    } else if (type == "prismatic") {
      J.type = ArticulationType::prismatic;
    } else if (type == "continuous") {
      J.type = ArticulationType::continuous;
    } else if (type == "fixed") {
      J.type = ArticulationType::fixed;
    } else {
      ctx.fail("attribute 'type' is \"" + type + "\", which gmap does not support",
               "use revolute, prismatic, continuous or fixed");
    }
    auto link_ref = [&](const char* tag) {
      const XmlElement* e = el.child(tag);
      if (!e)
        ctx.fail(std::string("no <") + tag + ">", std::string("add <") + tag + " link=\"...\"/>");
      const std::string& l = gmap::detail::urdf_required(ctx, *e, "link");
      const auto it = link_of.find(l);
      if (it == link_of.end())
        ctx.fail(std::string("<") + tag + " link=\"" + l + "\"> names no <link>",
                 "add the link or fix the name");
      return it->second;
    };
    J.parent = link_ref("parent");
    J.child = link_ref("child");
    if (J.parent == J.child) ctx.fail("parent and child are the same link", "fix the joint");
    if (parent_joint_of[J.child] >= 0)
      ctx.fail("link '" + links[J.child].name + "' is already the child of joint '" +
                   joints[parent_joint_of[J.child]].name + "'",
               "a URDF is a tree: give each link one parent joint");
    parent_joint_of[J.child] = static_cast<int>(joints.size());
    J.T_parent_joint = gmap::detail::urdf_origin<Scalar>(ctx, el.child("origin"));
    if (is_movable(J.type)) {
      J.axis = Vec3::UnitX();
      if (const XmlElement* a = el.child("axis")) {
        J.axis = gmap::detail::urdf_vec3<Scalar>(ctx, *a, "xyz", Vec3::UnitX());
        const Scalar n = J.axis.norm();
        if (!(n > Scalar(tol<Scalar>::eps_12())))
          ctx.fail("<axis xyz> is (nearly) zero", "give a non-zero axis direction");
        J.axis /= n;
      }
    }
    if (J.type == ArticulationType::revolute || J.type == ArticulationType::prismatic) {
      const XmlElement* lim = el.child("limit");
      if (!lim)
        ctx.fail("a " + type + " joint has no <limit>", "add <limit lower=\"...\" upper=\"...\"/>");
      J.lower = gmap::detail::urdf_scalar<Scalar>(ctx, *lim, "lower", Scalar(0));
      J.upper = gmap::detail::urdf_scalar<Scalar>(ctx, *lim, "upper", Scalar(0));
      if (J.lower > J.upper) {
        std::ostringstream m;
        m << "<limit> has lower = " << J.lower << " > upper = " << J.upper;
        ctx.fail(m.str(), "swap the attributes 'lower' and 'upper'");
      }
    } else if (J.type == ArticulationType::continuous) {
      J.lower = -constants<Scalar>::pi();
      J.upper = constants<Scalar>::pi();
    }
    joints.push_back(std::move(J));
  }

  // Root: the one link that is no joint's child.
  int root_link = -1;
  for (std::size_t l = 0; l < links.size(); ++l) {
    if (parent_joint_of[l] >= 0) continue;
    if (root_link >= 0)
      top.fail("links '" + links[root_link].name + "' and '" + links[l].name +
                   "' both have no parent joint",
               "connect every link but one (the base) to a parent joint");
    root_link = static_cast<int>(l);
  }
  if (root_link < 0) top.fail("every link has a parent joint (a cycle)", "remove the cycle");

  // Breadth-first order from the root; a link never reached sits on a cycle.
  std::vector<int> order{root_link};
  std::vector<int> new_index(links.size(), -1);
  new_index[root_link] = 0;
  for (std::size_t k = 0; k < order.size(); ++k)
    for (const auto& J : joints)
      if (J.parent == order[k] && new_index[J.child] < 0) {
        new_index[J.child] = static_cast<int>(order.size());
        order.push_back(J.child);
      }
  if (order.size() != links.size())
    for (std::size_t l = 0; l < links.size(); ++l)
      if (new_index[l] < 0)
        top.fail("link '" + links[l].name + "' is not connected to the root '" +
                     links[root_link].name + "' (a cycle)",
                 "fix the joints' parent/child links");

  UrdfModel<Scalar> model;
  if (const std::string* n = root.attribute("name")) model.object.name = *n;
  model.object.links.reserve(links.size());
  for (int l : order) model.object.links.push_back(std::move(links[l]));
  model.object.joints.reserve(joints.size());
  for (std::size_t k = 1; k < order.size(); ++k) {
    ArticulatedJoint<Scalar> J = joints[parent_joint_of[order[k]]];
    J.parent = new_index[J.parent];
    J.child = new_index[J.child];
    model.object.joints.push_back(std::move(J));
  }
  for (auto& v : visuals) v.link = new_index[v.link];
  model.visuals = std::move(visuals);
  return model;
}

/// A triangle mesh for a URDF primitive (box: 12 triangles; cylinder about z: `segments` sides
/// with caps; sphere: a UV sphere of `segments` × segments/2 cells), centred at the origin.
/// @throws gmap::invalid_argument for non-positive sizes or fewer than 3 segments.
template <class Scalar>
TriangleMesh<Scalar> primitive_mesh(const UrdfVisual<Scalar>& vis, int segments = 24) {
  using std::cos;
  using std::sin;
  constexpr const char* fn = "scene::primitive_mesh";
  if (segments < 3) gmap::detail::raise<invalid_argument>(fn, "segments = ", segments, " < 3");
  TriangleMesh<Scalar> m;
  const Scalar two_pi = constants<Scalar>::two_pi();
  if (vis.geometry == UrdfGeometry::box) {
    // Every entry compared: minCoeff() skips a NaN that is not the first entry.
    if (!(vis.size.array() > Scalar(0)).all())
      gmap::detail::raise<invalid_argument>(fn, "box size must be positive");
    const Eigen::Matrix<Scalar, 3, 1> h = Scalar(0.5) * vis.size;
    m.V.resize(8, 3);
    for (int i = 0; i < 8; ++i)
      m.V.row(i) << ((i & 1) ? h.x() : -h.x()), ((i & 2) ? h.y() : -h.y()),
          ((i & 4) ? h.z() : -h.z());
    m.F.resize(12, 3);
    m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6,
        1, 3, 5, 3, 7, 5;
  } else if (vis.geometry == UrdfGeometry::cylinder) {
    if (!(vis.radius > Scalar(0)) || !(vis.length > Scalar(0)))
      gmap::detail::raise<invalid_argument>(fn, "cylinder radius and length must be positive");
    const int n = segments;
    m.V.resize(2 * n + 2, 3);
    for (int k = 0; k < n; ++k) {
      const Scalar a = two_pi * Scalar(k) / Scalar(n);
      m.V.row(k) << vis.radius * cos(a), vis.radius * sin(a), -Scalar(0.5) * vis.length;
      m.V.row(n + k) << vis.radius * cos(a), vis.radius * sin(a), Scalar(0.5) * vis.length;
    }
    m.V.row(2 * n) << 0, 0, -Scalar(0.5) * vis.length;
    m.V.row(2 * n + 1) << 0, 0, Scalar(0.5) * vis.length;
    m.F.resize(4 * n, 3);
    for (int k = 0; k < n; ++k) {
      const int k1 = (k + 1) % n;
      m.F.row(4 * k) << k, k1, n + k;
      m.F.row(4 * k + 1) << k1, n + k1, n + k;
      m.F.row(4 * k + 2) << 2 * n, k1, k;
      m.F.row(4 * k + 3) << 2 * n + 1, n + k, n + k1;
    }
  } else if (vis.geometry == UrdfGeometry::sphere) {
    if (!(vis.radius > Scalar(0)))
      gmap::detail::raise<invalid_argument>(fn, "sphere radius must be positive");
    const int nu = segments, nv = (segments + 1) / 2;
    m.V.resize(nu * (nv - 1) + 2, 3);
    for (int i = 1; i < nv; ++i)
      for (int k = 0; k < nu; ++k) {
        const Scalar th = constants<Scalar>::pi() * Scalar(i) / Scalar(nv);
        const Scalar ph = two_pi * Scalar(k) / Scalar(nu);
        m.V.row((i - 1) * nu + k) << vis.radius * sin(th) * cos(ph), vis.radius * sin(th) * sin(ph),
            vis.radius * cos(th);
      }
    const int top = nu * (nv - 1), bottom = top + 1;
    m.V.row(top) << 0, 0, vis.radius;
    m.V.row(bottom) << 0, 0, -vis.radius;
    m.F.resize(2 * nu * (nv - 1), 3);
    int f = 0;
    for (int k = 0; k < nu; ++k) {
      const int k1 = (k + 1) % nu;
      m.F.row(f++) << top, k, k1;
      m.F.row(f++) << bottom, (nv - 2) * nu + k1, (nv - 2) * nu + k;
      for (int i = 0; i + 1 < nv - 1; ++i) {
        m.F.row(f++) << i * nu + k, (i + 1) * nu + k, (i + 1) * nu + k1;
        m.F.row(f++) << i * nu + k, (i + 1) * nu + k1, i * nu + k1;
      }
    }
    m.F.conservativeResize(f, 3);
  } else {
    gmap::detail::raise<invalid_argument>(fn, "a mesh visual is not a primitive; load its file");
  }
  return m;
}

/// Reads a whole file. @throws gmap::runtime_error naming the file if it cannot be read.
inline std::string read_text_file(const std::string& path, const char* fn = "scene::load_urdf") {
  return gmap::detail::read_file(path, fn);
}

/// Loads a URDF and its visual meshes into an ArticulatedObject.
///
/// Each <visual> becomes one TriangleMesh of its link, in the link frame
/// (V_link = T_link_visual · diag(scale) · V_file); a mesh file used several times is loaded
/// once. Links without visuals (helper links) keep no meshes.
/// @tparam MeshLoader  callable `TriangleMesh<Scalar>(const std::string& path)`, e.g.
///                     `gmap::scene::load_obj<Scalar>` (obj_loader.hpp)
/// @param[in] urdf_path  the .urdf file
/// @param[in] load_mesh  reads one mesh file (throws gmap::runtime_error on failure)
/// @throws gmap::runtime_error as parse_urdf, if the file cannot be read, or if a mesh cannot be
///         loaded (the message names the URDF, the link and the mesh file).
template <class Scalar, class MeshLoader>
ArticulatedObject<Scalar> load_urdf(const std::string& urdf_path, MeshLoader&& load_mesh) {
  UrdfModel<Scalar> model = parse_urdf<Scalar>(read_text_file(urdf_path), urdf_path);
  std::map<std::string, TriangleMesh<Scalar>> cache;
  for (const auto& vis : model.visuals) {
    Link<Scalar>& link = model.object.links[vis.link];
    TriangleMesh<Scalar> m;
    if (vis.geometry == UrdfGeometry::mesh) {
      auto it = cache.find(vis.filename);
      if (it == cache.end()) {
        try {
          it = cache.emplace(vis.filename, load_mesh(vis.filename)).first;
        } catch (const std::exception& e) {
          gmap::detail::raise<runtime_error>("scene::load_urdf", urdf_path, ": link '", link.name,
                                             "': cannot load mesh '", vis.filename,
                                             "': ", e.what());
        }
      }
      m = it->second;
      for (Eigen::Index r = 0; r < m.V.rows(); ++r)
        m.V.row(r) = m.V.row(r).cwiseProduct(vis.scale.transpose());
    } else {
      m = primitive_mesh(vis);
    }
    for (Eigen::Index r = 0; r < m.V.rows(); ++r)
      m.V.row(r) = (vis.T_link_visual * m.V.row(r).transpose()).transpose();
    link.meshes.push_back(std::move(m));
  }
  return std::move(model.object);
}

}  // namespace gmap::scene
