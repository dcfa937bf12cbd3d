/// @file
/// Point clouds to and from PLY files: `gmap::io::write_ply` (binary little-endian, atomic
/// write through a temporary file + rename), `gmap::io::read_ply` and `gmap::io::parse_ply` (from
/// a file or from bytes in memory: ascii, binary little- and big-endian; the `vertex` element's
/// x, y, z and optional red, green, blue). Thread safety: every function is reentrant (no shared
/// state but write_ply's atomic temporary-name counter).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <thread>
#include <type_traits>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/io/color_matrix.hpp"

namespace gmap::io {

/// What `read_ply` returns: the vertex positions and, when the file has them, their colours.
/// @tparam Scalar the type the positions are converted to (the file may store float or double).
template <class Scalar = float>
struct PlyCloud {
  RowMatrix<Scalar> points;  ///< #P by 3 positions x, y, z
  ColorMatrix colors;        ///< #P by 3 colours if the file has red/green/blue, else 0 by 3
  /// True when the file carried per-vertex red, green and blue.
  bool has_colors() const { return colors.rows() == points.rows() && colors.rows() > 0; }
};

namespace detail {

enum class PlyType { i8, u8, i16, u16, i32, u32, f32, f64, invalid };

inline PlyType ply_type(const std::string& s) {
  if (s == "char" || s == "int8") return PlyType::i8;
  if (s == "uchar" || s == "uint8") return PlyType::u8;
  if (s == "short" || s == "int16") return PlyType::i16;
  if (s == "ushort" || s == "uint16") return PlyType::u16;
  if (s == "int" || s == "int32") return PlyType::i32;
  if (s == "uint" || s == "uint32") return PlyType::u32;
  if (s == "float" || s == "float32") return PlyType::f32;
  if (s == "double" || s == "float64") return PlyType::f64;
  return PlyType::invalid;
}

inline std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::i8:
    case PlyType::u8:
      return 1;
    case PlyType::i16:
    case PlyType::u16:
      return 2;
    case PlyType::i32:
    case PlyType::u32:
    case PlyType::f32:
      return 4;
    case PlyType::f64:
      return 8;
    default:
      return 0;
  }
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::invalid;
  bool is_list = false;
  PlyType count_type = PlyType::invalid;
};

struct PlyElement {
  std::string name;
  std::int64_t count = 0;
  std::vector<PlyProperty> properties;
};

/// Reads one binary value of type `t` at `p` (file byte order `big`) as double.
inline double ply_load(const char* p, PlyType t, bool big) {
  unsigned char b[8];
  const std::size_t n = ply_size(t);
  std::memcpy(b, p, n);
  if (big != (std::endian::native == std::endian::big)) std::reverse(b, b + n);
  switch (t) {
    case PlyType::i8: {
      std::int8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case PlyType::u8: {
      std::uint8_t v;
      std::memcpy(&v, b, 1);
      return v;
    }
    case PlyType::i16: {
      std::int16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case PlyType::u16: {
      std::uint16_t v;
      std::memcpy(&v, b, 2);
      return v;
    }
    case PlyType::i32: {
      std::int32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::u32: {
      std::uint32_t v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::f32: {
      float v;
      std::memcpy(&v, b, 4);
      return v;
    }
    case PlyType::f64: {
      double v;
      std::memcpy(&v, b, 8);
      return v;
    }
    default:
      return 0;
  }
}

/// A colour channel as a byte: integer types are clamped to 0..255, floating types are taken as
/// 0..1 and scaled.
inline std::uint8_t ply_color(double v, PlyType t) {
  if (t == PlyType::f32 || t == PlyType::f64) v *= 255.0;
  if (!(v > 0)) return 0;
  if (v > 255) return 255;
  return std::uint8_t(std::lround(v));
}

}  // namespace detail

/// Writes a point cloud as a binary little-endian PLY with one `vertex` element (x, y, z as
/// float for float input, double otherwise) and, when `colors` has rows, red/green/blue uchar.
/// The file is first written to a temporary file in the same folder and then renamed over
/// `path`, so readers never see a half-written file.
/// @param[in] path    destination file; its folder must exist
/// @param[in] P       #P by 3 positions (#P may be 0)
/// @param[in] colors  #P by 3 colours (0..255), or 0 rows for none
/// @throws gmap::invalid_argument if P is not #P by 3 or colors has the wrong shape
/// @throws gmap::runtime_error naming the file if it cannot be written
template <class DerivedP, class DerivedC>
void write_ply(const std::string& path, const Eigen::MatrixBase<DerivedP>& P,
               const Eigen::MatrixBase<DerivedC>& colors) {
  using Scalar = typename DerivedP::Scalar;
  using Stored = std::conditional_t<std::is_same_v<Scalar, float>, float, double>;
  static_assert(
      std::is_same_v<typename DerivedC::Scalar, std::uint8_t>,
      "gmap::io::write_ply: colors must hold std::uint8_t (0..255), e.g. io::ColorMatrix");
  if (P.cols() != 3)
    gmap::detail::raise<invalid_argument>("write_ply", "P has ", P.cols(),
                                          " columns; pass the points as a #P by 3 matrix");
  const bool with_colors = colors.rows() > 0;
  if (with_colors && (colors.rows() != P.rows() || colors.cols() != 3))
    gmap::detail::raise<invalid_argument>(
        "write_ply", "colors is ", colors.rows(), " by ", colors.cols(), " but P has ", P.rows(),
        " rows; pass one RGB row per point (#P by 3) or an empty matrix");

  std::ostringstream header;
  header << "ply\nformat binary_little_endian 1.0\ncomment written by gmap\nelement vertex "
         << P.rows() << "\n";
  const char* tname = std::is_same_v<Stored, float> ? "float" : "double";
  header << "property " << tname << " x\nproperty " << tname << " y\nproperty " << tname << " z\n";
  if (with_colors) header << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  header << "end_header\n";

  const std::size_t stride = 3 * sizeof(Stored) + (with_colors ? 3 : 0);
  std::string body(std::size_t(P.rows()) * stride, '\0');
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    char* row = body.data() + std::size_t(i) * stride;
    for (int c = 0; c < 3; ++c) {
      Stored v = Stored(P(i, c));
      if constexpr (std::endian::native == std::endian::big) {
        unsigned char b[sizeof(Stored)];
        std::memcpy(b, &v, sizeof(Stored));
        std::reverse(b, b + sizeof(Stored));
        std::memcpy(row + c * sizeof(Stored), b, sizeof(Stored));
      } else {
        std::memcpy(row + c * sizeof(Stored), &v, sizeof(Stored));
      }
    }
    if (with_colors)
      for (int c = 0; c < 3; ++c) row[3 * sizeof(Stored) + c] = char(colors(i, c));
  }

  // A unique temporary name in the destination folder (rename is atomic within one filesystem).
  static std::atomic<unsigned> counter{0};
  std::ostringstream tmp_name;
  tmp_name << path << ".tmp" << std::hex << std::hash<std::thread::id>{}(std::this_thread::get_id())
           << "_" << counter.fetch_add(1);
  const std::string tmp = tmp_name.str();
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      gmap::detail::raise<runtime_error>("write_ply", "cannot create '", tmp, "' to write '", path,
                                         "'; check that the folder exists and is writable");
    const std::string h = header.str();
    out.write(h.data(), std::streamsize(h.size()));
    out.write(body.data(), std::streamsize(body.size()));
    out.close();
    if (!out) {
      std::error_code ignore;
      std::filesystem::remove(tmp, ignore);
      gmap::detail::raise<runtime_error>("write_ply", "writing '", path,
                                         "' failed; check free disk space");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignore;
    std::filesystem::remove(tmp, ignore);
    gmap::detail::raise<runtime_error>("write_ply", "cannot rename the temporary file onto '", path,
                                       "': ", ec.message());
  }
}

/// Writes a point cloud without colours (see the three-argument overload).
/// @param[in] path  destination file
/// @param[in] P     #P by 3 positions
/// @throws gmap::invalid_argument, gmap::runtime_error as the three-argument overload
template <class DerivedP>
void write_ply(const std::string& path, const Eigen::MatrixBase<DerivedP>& P) {
  write_ply(path, P, ColorMatrix(0, 3));
}

/// Parses PLY bytes held in memory (the whole file): the `vertex` element's x, y, z of any
/// numeric type, and red/green/blue (or r/g/b) when all three are present; other properties and
/// elements (faces, normals, ...) are skipped. Every count in the header is checked against the
/// bytes that follow it before anything is allocated, so a corrupt or hostile header is refused
/// with an error instead of a huge allocation or a long loop.
/// @tparam Scalar the type of the returned positions
/// @param[in] bytes  the file's contents (ascii, binary_little_endian or binary_big_endian)
/// @param[in] name   what the error messages call the input (a path, "<memory>")
/// @return the positions (#P by 3) and colours (#P by 3, or 0 rows)
/// @throws gmap::runtime_error naming the input if it is not a PLY file, has no vertex element
///         with x/y/z, or is truncated or malformed (including counts larger than the data)
template <class Scalar = float>
PlyCloud<Scalar> parse_ply(std::string_view bytes, const std::string& name = "<memory>") {
  using gmap::detail::raise;
  using namespace detail;
  const std::string& path = name;
  std::size_t pos = 0;  // read cursor into bytes
  std::string line;
  auto next_line = [&]() -> bool {
    if (pos >= bytes.size()) return false;
    std::size_t e = bytes.find('\n', pos);
    if (e == std::string_view::npos) e = bytes.size();
    line.assign(bytes.data() + pos, e - pos);
    pos = e < bytes.size() ? e + 1 : e;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    return true;
  };
  if (!next_line() || line != "ply")
    raise<runtime_error>("read_ply", "'", path, "' is not a PLY file (first line is not 'ply')");
  enum class Format { ascii, little, big } format = Format::ascii;
  bool have_format = false, have_end = false;
  std::vector<PlyElement> elements;
  while (next_line()) {
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word.empty() || word == "comment" || word == "obj_info") continue;
    if (word == "format") {
      std::string f;
      ls >> f;
      if (f == "ascii")
        format = Format::ascii;
      else if (f == "binary_little_endian")
        format = Format::little;
      else if (f == "binary_big_endian")
        format = Format::big;
      else
        raise<runtime_error>("read_ply", "'", path, "' has unknown format '", f, "'");
      have_format = true;
    } else if (word == "element") {
      PlyElement e;
      std::string rest;
      if (!(ls >> e.name >> e.count) || e.count < 0 || (ls >> rest))
        raise<runtime_error>("read_ply", "'", path, "' has a malformed line '", line,
                             "'; expected 'element NAME COUNT' with a count >= 0");
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty())
        raise<runtime_error>("read_ply", "'", path, "' has a property before any element");
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.is_list = true;
        p.count_type = ply_type(ct);
        p.type = ply_type(it);
        if (p.count_type == PlyType::invalid || p.count_type == PlyType::f32 ||
            p.count_type == PlyType::f64)
          raise<runtime_error>("read_ply", "'", path, "' has a bad list count type in '", line,
                               "'");
      } else {
        p.type = ply_type(t);
        ls >> p.name;
      }
      if (p.type == PlyType::invalid || p.name.empty())
        raise<runtime_error>("read_ply", "'", path, "' has a malformed property '", line, "'");
      elements.back().properties.push_back(p);
    } else if (word == "end_header") {
      have_end = true;
      break;
    } else {
      raise<runtime_error>("read_ply", "'", path, "' has an unknown header line '", line, "'");
    }
  }
  if (!have_format || !have_end)
    raise<runtime_error>("read_ply", "'", path,
                         "' has an incomplete header (no format line or no end_header)");

  std::size_t vertex_element = elements.size();
  for (std::size_t e = 0; e < elements.size(); ++e)
    if (elements[e].name == "vertex") {
      vertex_element = e;
      break;
    }
  if (vertex_element == elements.size())
    raise<runtime_error>("read_ply", "'", path, "' has no 'vertex' element");

  // The fewest bytes one instance of an element can take: binary, the sizes of its scalar
  // properties and list counts; ascii, one character and one separator per property (a line
  // break for an element without properties). The counts up to and including 'vertex' must fit
  // in the bytes after the header, which bounds every allocation and loop below by the input.
  const bool ascii = format == Format::ascii;
  std::size_t budget = bytes.size() - pos + (ascii ? 1 : 0);  // ascii: last line may lack '\n'
  for (std::size_t e = 0; e <= vertex_element; ++e) {
    std::size_t least = 0;
    for (const auto& p : elements[e].properties)
      least += ascii ? 2 : ply_size(p.is_list ? p.count_type : p.type);
    if (ascii) least = std::max<std::size_t>(least, 1);
    if (least == 0) continue;  // binary element without properties: takes no bytes
    const auto count = std::uint64_t(elements[e].count);
    if (count > budget / least)
      raise<runtime_error>("read_ply", "'", path, "' declares ", elements[e].count, " '",
                           elements[e].name, "' elements but only ", bytes.size() - pos,
                           " bytes follow the header; the file is truncated or corrupt");
    budget -= std::size_t(count) * least;
  }

  const PlyElement& ve = elements[vertex_element];
  int col[6] = {-1, -1, -1, -1, -1, -1};
  for (std::size_t k = 0; k < ve.properties.size(); ++k) {
    const auto& p = ve.properties[k];
    if (p.is_list) continue;
    const std::string& n = p.name;
    int slot = n == "x"                     ? 0
               : n == "y"                   ? 1
               : n == "z"                   ? 2
               : (n == "red" || n == "r")   ? 3
               : (n == "green" || n == "g") ? 4
               : (n == "blue" || n == "b")  ? 5
                                            : -1;
    if (slot >= 0 && col[slot] < 0) col[slot] = int(k);
  }
  if (col[0] < 0 || col[1] < 0 || col[2] < 0)
    raise<runtime_error>("read_ply", "'", path, "' has no x, y, z vertex properties");
  const bool colors = col[3] >= 0 && col[4] >= 0 && col[5] >= 0;

  PlyCloud<Scalar> cloud;
  cloud.points.resize(ve.count, 3);
  cloud.colors.resize(colors ? ve.count : 0, 3);
  std::vector<double> values(ve.properties.size());
  auto store = [&](std::int64_t i) {
    for (int c = 0; c < 3; ++c) cloud.points(i, c) = Scalar(values[std::size_t(col[c])]);
    if (colors)
      for (int c = 0; c < 3; ++c)
        cloud.colors(i, c) =
            ply_color(values[std::size_t(col[3 + c])], ve.properties[std::size_t(col[3 + c])].type);
  };
  auto truncated = [&](std::int64_t i) {
    raise<runtime_error>("read_ply", "'", path, "' is truncated or malformed at vertex ", i, " of ",
                         ve.count);
  };

  if (ascii) {
    // One element instance per line; elements before 'vertex' are skipped line by line.
    for (std::size_t e = 0; e < vertex_element; ++e)
      for (std::int64_t i = 0; i < elements[e].count; ++i)
        if (!next_line())
          raise<runtime_error>("read_ply", "'", path, "' ends inside element '", elements[e].name,
                               "'");
    for (std::int64_t i = 0; i < ve.count; ++i) {
      if (!next_line()) truncated(i);
      const char* s = line.c_str();
      char* end = nullptr;
      for (std::size_t k = 0; k < ve.properties.size(); ++k) {
        const auto& p = ve.properties[k];
        std::size_t n = 1;
        if (p.is_list) {
          // A list count must be a whole number no larger than what the line can hold.
          const double cnt = std::strtod(s, &end);
          if (end == s || !(cnt >= 0) || cnt > double(line.size()) || cnt != std::floor(cnt))
            truncated(i);
          s = end;
          n = std::size_t(cnt);
        }
        for (std::size_t j = 0; j < n; ++j) {
          double v = std::strtod(s, &end);
          if (end == s) truncated(i);
          s = end;
          if (!p.is_list) values[k] = v;
        }
      }
      store(i);
    }
    return cloud;
  }

  const bool big = format == Format::big;
  const char* data = bytes.data();
  auto need = [&](std::size_t n) { return n <= bytes.size() - pos; };
  auto skip_instance = [&](const PlyElement& el) -> bool {
    for (const auto& p : el.properties) {
      if (p.is_list) {
        const std::size_t cs = ply_size(p.count_type);
        if (!need(cs)) return false;
        const double cnt = ply_load(data + pos, p.count_type, big);
        pos += cs;
        if (cnt < 0) return false;
        const std::size_t bytes_of_list = std::size_t(cnt) * ply_size(p.type);
        if (!need(bytes_of_list)) return false;
        pos += bytes_of_list;
      } else {
        if (!need(ply_size(p.type))) return false;
        pos += ply_size(p.type);
      }
    }
    return true;
  };
  for (std::size_t e = 0; e < vertex_element; ++e) {
    if (elements[e].properties.empty()) continue;  // takes no bytes, whatever its count
    for (std::int64_t i = 0; i < elements[e].count; ++i)
      if (!skip_instance(elements[e]))
        raise<runtime_error>("read_ply", "'", path, "' ends inside element '", elements[e].name,
                             "'");
  }
  for (std::int64_t i = 0; i < ve.count; ++i) {
    for (std::size_t k = 0; k < ve.properties.size(); ++k) {
      const auto& p = ve.properties[k];
      if (p.is_list) {
        const std::size_t cs = ply_size(p.count_type);
        if (!need(cs)) truncated(i);
        const double cnt = ply_load(data + pos, p.count_type, big);
        pos += cs;
        if (cnt < 0) truncated(i);
        const std::size_t bytes_of_list = std::size_t(cnt) * ply_size(p.type);
        if (!need(bytes_of_list)) truncated(i);
        pos += bytes_of_list;
      } else {
        if (!need(ply_size(p.type))) truncated(i);
        values[k] = ply_load(data + pos, p.type, big);
        pos += ply_size(p.type);
      }
    }
    store(i);
  }
  return cloud;
}

/// Reads the `vertex` element of a PLY file (ascii, binary_little_endian or binary_big_endian):
/// x, y, z of any numeric type, and red/green/blue (or r/g/b) when all three are present.
/// Other properties and elements (faces, normals, ...) are skipped. See parse_ply.
/// @tparam Scalar the type of the returned positions
/// @param[in] path  the file
/// @return the positions (#P by 3) and colours (#P by 3, or 0 rows)
/// @throws gmap::runtime_error naming the file if it cannot be opened, is not a PLY file, has no
///         vertex element with x/y/z, or is truncated or malformed
template <class Scalar = float>
PlyCloud<Scalar> read_ply(const std::string& path) {
  return parse_ply<Scalar>(gmap::detail::read_file(path, "read_ply"), path);
}

}  // namespace gmap::io
