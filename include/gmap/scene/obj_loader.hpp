/// @file
/// gmap::scene::load_obj: a triangle mesh from a Wavefront OBJ file. With the gmap::tinyobjloader
/// target (GMAP_HAS_TINYOBJLOADER, Debian's libtinyobjloader-dev) the file is read by
/// tinyobjloader; without it, by gmap's own minimal reader (`v` and `f` records only), which is
/// also exposed as read_obj_minimal. Both return every vertex of the file in file order and
/// every face fan-triangulated, so their results are comparable one to one. Materials, normals
/// and texture coordinates are ignored (a dangling `map_Kd` texture is harmless).
#pragma once

#include <Eigen/Core>
#include <charconv>
#include <cmath>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/urdf_loader.hpp"

#if defined(GMAP_HAS_TINYOBJLOADER)
#include <tiny_obj_loader.h>
#endif

namespace gmap::scene {

/// Parses OBJ text with gmap's minimal reader: `v x y z [w]` and `f i[/t][/n] ...` records
/// (1-based or negative relative indices, polygons fan-triangulated); other records are skipped.
/// @param[in] text    the OBJ document
/// @param[in] source  the file name for error messages
/// @return V: #V×3 all vertices in file order; F: #F×3 triangles
/// @throws gmap::runtime_error "[gmap] scene::read_obj_minimal: <source>:<line>: ..." for a
///         malformed number, a face with fewer than 3 vertices or an index out of range.
template <class Scalar>
TriangleMesh<Scalar> read_obj_minimal(std::string_view text, const std::string& source);

namespace detail {

/// read_obj_minimal with the errors reported under `fn` (load_obj's name when it validates).
template <class Scalar>
TriangleMesh<Scalar> read_obj_minimal(std::string_view text, const std::string& source,
                                      const char* fn) {
  std::vector<Scalar> v;
  std::vector<int> f;
  std::vector<long> poly;
  int line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    std::string_view line = text.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (const std::size_t hash = line.find('#'); hash != std::string_view::npos)
      line = line.substr(0, hash);
    // Tokenize on blanks.
    auto next = [&](std::string_view& rest) {
      std::size_t b = 0;
      while (b < rest.size() && (rest[b] == ' ' || rest[b] == '\t' || rest[b] == '\r')) ++b;
      std::size_t e = b;
      while (e < rest.size() && !(rest[e] == ' ' || rest[e] == '\t' || rest[e] == '\r')) ++e;
      const std::string_view tok = rest.substr(b, e - b);
      rest = rest.substr(e);
      return tok;
    };
    std::string_view rest = line;
    const std::string_view key = next(rest);
    if (key == "v") {
      for (int k = 0; k < 3; ++k) {
        const std::string_view tok = next(rest);
        double x = 0;
        const char* b = tok.data();
        const char* e = tok.data() + tok.size();
        if (b != e && *b == '+') ++b;
        const auto r = std::from_chars(b, e, x);
        // Finite in Scalar too: 1e99 is a double but overflows a float.
        if (tok.empty() || r.ec != std::errc() || r.ptr != e || !std::isfinite(x) ||
            !std::isfinite(static_cast<double>(Scalar(x))))
          gmap::detail::raise<runtime_error>(fn, source, ":", line_no, ": vertex coordinate \"",
                                             std::string(tok), "\" is not a finite number");
        v.push_back(Scalar(x));
      }
    } else if (key == "f") {
      poly.clear();
      for (std::string_view tok = next(rest); !tok.empty(); tok = next(rest)) {
        const std::string_view idx = tok.substr(0, tok.find('/'));
        long i = 0;
        const auto r = std::from_chars(idx.data(), idx.data() + idx.size(), i);
        const long nv = static_cast<long>(v.size() / 3);
        if (idx.empty() || r.ec != std::errc() || r.ptr != idx.data() + idx.size() || i == 0)
          gmap::detail::raise<runtime_error>(fn, source, ":", line_no, ": face index \"",
                                             std::string(tok), "\" is not a non-zero integer");
        const long zero_based = i > 0 ? i - 1 : nv + i;
        if (zero_based < 0 || zero_based >= nv)
          gmap::detail::raise<runtime_error>(fn, source, ":", line_no, ": face index ", i,
                                             " refers to no vertex (", nv, " so far)");
        poly.push_back(zero_based);
      }
      if (poly.size() < 3)
        gmap::detail::raise<runtime_error>(fn, source, ":", line_no, ": a face has ", poly.size(),
                                           " vertices; faces need at least 3");
      for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
        f.push_back(static_cast<int>(poly[0]));
        f.push_back(static_cast<int>(poly[k]));
        f.push_back(static_cast<int>(poly[k + 1]));
      }
    }
  }
  TriangleMesh<Scalar> m;
  m.V = Eigen::Map<const Eigen::Matrix<Scalar, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      v.data(), static_cast<Eigen::Index>(v.size() / 3), 3);
  m.F = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      f.data(), static_cast<Eigen::Index>(f.size() / 3), 3);
  return m;
}

}  // namespace detail

template <class Scalar>
TriangleMesh<Scalar> read_obj_minimal(std::string_view text, const std::string& source) {
  return detail::read_obj_minimal<Scalar>(text, source, "scene::read_obj_minimal");
}

/// True when load_obj uses tinyobjloader (built with the gmap::tinyobjloader target).
inline constexpr bool obj_loader_uses_tinyobjloader() {
#if defined(GMAP_HAS_TINYOBJLOADER)
  return true;
#else
  return false;
#endif
}

/// Loads an OBJ file as one triangle mesh (all objects/groups merged, polygons triangulated).
/// The `v` and `f` records are first checked by gmap's strict reader (read_obj_minimal's rules):
/// tinyobjloader reads an unparsable or NaN coordinate as 0 and drops, with a warning only, a
/// face with an index out of range or fewer than 3 vertices; such a file is refused here, with
/// its line. tinyobjloader's result must then have the strict reader's vertex and triangle
/// counts.
/// @param[in] path  the .obj file
/// @return V: #V×3 vertices in file order; F: #F×3 triangles
/// @throws gmap::runtime_error "[gmap] scene::load_obj: <path>…" if it cannot be read or parsed
///         (a bad record: "<path>:<line>: …").
template <class Scalar>
TriangleMesh<Scalar> load_obj(const std::string& path) {
  constexpr const char* fn = "scene::load_obj";
#if defined(GMAP_HAS_TINYOBJLOADER)
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  // Materials are not used; an empty search path keeps tinyobjloader from opening .mtl files.
  config.mtl_search_path = "";
  tinyobj::ObjReader reader;
  TriangleMesh<Scalar> strict;
  {
    // Read the file ourselves so a missing file gives gmap's error, then parse from memory
    // without a material reader.
    const std::string text = read_text_file(path, fn);
    strict = detail::read_obj_minimal<Scalar>(text, path, fn);
    if (!reader.ParseFromString(text, std::string(), config))
      gmap::detail::raise<runtime_error>(fn, path, ": tinyobjloader: ", reader.Error(),
                                         "; fix or re-export the OBJ");
  }
  const auto& attrib = reader.GetAttrib();
  TriangleMesh<Scalar> m;
  const auto nv = static_cast<Eigen::Index>(attrib.vertices.size() / 3);
  m.V.resize(nv, 3);
  for (Eigen::Index i = 0; i < nv; ++i)
    for (int c = 0; c < 3; ++c) {
      const auto x = attrib.vertices[static_cast<std::size_t>(3 * i + c)];
      if (!std::isfinite(x))
        gmap::detail::raise<runtime_error>(fn, path, ": vertex ", i + 1, " is not finite");
      m.V(i, c) = Scalar(x);
    }
  std::size_t nf = 0;
  for (const auto& shape : reader.GetShapes()) nf += shape.mesh.num_face_vertices.size();
  m.F.resize(static_cast<Eigen::Index>(nf), 3);
  Eigen::Index row = 0;
  for (const auto& shape : reader.GetShapes()) {
    std::size_t offset = 0;
    for (const auto count : shape.mesh.num_face_vertices) {
      if (count != 3)
        gmap::detail::raise<runtime_error>(fn, path, ": a face of shape '", shape.name, "' has ",
                                           int(count), " vertices after triangulation");
      for (int k = 0; k < 3; ++k) {
        const int vi = shape.mesh.indices[offset + static_cast<std::size_t>(k)].vertex_index;
        if (vi < 0 || vi >= nv)
          gmap::detail::raise<runtime_error>(fn, path, ": face index ", vi + 1, " out of range");
        m.F(row, k) = vi;
      }
      offset += 3;
      ++row;
    }
  }
  if (m.V.rows() != strict.V.rows() || m.F.rows() != strict.F.rows())
    gmap::detail::raise<runtime_error>(
        fn, path, ": tinyobjloader read ", m.V.rows(), " vertices and ", m.F.rows(),
        " triangles where the file's "
        "v and f records hold ",
        strict.V.rows(), " and ", strict.F.rows(), "; fix or re-export the OBJ");
  return m;
#else
  return detail::read_obj_minimal<Scalar>(read_text_file(path, fn), path, fn);
#endif
}

}  // namespace gmap::scene
