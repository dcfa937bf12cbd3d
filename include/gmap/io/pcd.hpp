/// @file
/// Point clouds to and from PCL's PCD files (format v0.7, as written by pcl::io::savePCDFile and
/// the RealSense / ROS tools), without a PCL dependency: `gmap::io::parse_pcd` / `read_pcd`
/// (DATA ascii, binary and binary_compressed; fields x, y, z of any numeric type, and rgb or rgba
/// when present; other fields skipped) and `gmap::io::write_pcd` (ascii or binary, atomic write
/// through a temporary file + rename). Thread safety: every function is reentrant.
///
/// The format (PCL's documentation, "The PCD (Point Cloud Data) file format"): a text header of
/// `VERSION`, `FIELDS`, `SIZE` (bytes per value), `TYPE` (F float, I signed, U unsigned), `COUNT`
/// (values per field, default 1), `WIDTH`, `HEIGHT` (1 for an unorganized cloud), `VIEWPOINT`
/// (tx ty tz qw qx qy qz), `POINTS` (= WIDTH · HEIGHT) and `DATA`, `#` lines being comments.
/// `ascii` data is one point per line; `binary` data is the points' records back to back (each
/// record: every field's values in FIELDS order, little-endian); `binary_compressed` data is a
/// little-endian uint32 compressed size, a uint32 uncompressed size and the LZF-compressed
/// fields stored one after the other (all x, then all y, ...). A packed colour (`rgb` F 4 or
/// `rgba` U 4) holds 0x00RRGGBB in the bits of its 4 bytes.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "gmap/backend/backend.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/io/color_matrix.hpp"
#include "gmap/io/npy.hpp"

namespace gmap::io {

/// What `read_pcd` returns.
/// @tparam Scalar the type the positions are converted to
template <class Scalar = float>
struct PcdCloud {
  RowMatrix<Scalar> points;  ///< #P by 3, in the file's order; an organized cloud's invalid
                             ///< points stay NaN as in the file (drop them before perception)
  ColorMatrix colors;        ///< #P by 3 if the file has rgb or rgba, else 0 by 3
  std::int64_t width = 0;    ///< WIDTH (points per row of an organized cloud)
  std::int64_t height = 1;   ///< HEIGHT (1: unorganized)
  /// VIEWPOINT: the acquisition pose, tx ty tz qw qx qy qz (identity by default).
  Eigen::Matrix<double, 7, 1> viewpoint =
      (Eigen::Matrix<double, 7, 1>() << 0, 0, 0, 1, 0, 0, 0).finished();
  /// True when the file carried a packed colour per point.
  bool has_colors() const { return colors.rows() == points.rows() && colors.rows() > 0; }
};

/// The DATA encodings write_pcd can write.
enum class PcdData { ascii, binary };

namespace detail {

[[noreturn]] inline void pcd_bad(const std::string& name, int line, const std::string& what) {
  if (line > 0)
    gmap::detail::raise<runtime_error>("read_pcd", "'", name, "':", line, ": ", what,
                                       "; see PCL's PCD v0.7 format");
  gmap::detail::raise<runtime_error>("read_pcd", "'", name, "': ", what,
                                     "; see PCL's PCD v0.7 format");
}

/// LZF decompression (the format of Marc Lehmann's liblzf, used by PCL's binary_compressed):
/// a control byte c < 32 copies the c + 1 literal bytes that follow; otherwise the top 3 bits
/// are a length (7: add the next byte) and the low 5 bits with the next byte an offset back into
/// the output, from which length + 2 bytes are copied (they may overlap the bytes being written).
/// @return false if the input is malformed or does not produce exactly `out.size()` bytes
inline bool lzf_decompress(std::string_view in, std::string& out) {
  std::size_t ip = 0, op = 0;
  while (ip < in.size()) {
    const unsigned ctrl = static_cast<unsigned char>(in[ip++]);
    if (ctrl < 32) {
      const std::size_t len = ctrl + 1;
      if (len > in.size() - ip || len > out.size() - op) return false;
      std::memcpy(out.data() + op, in.data() + ip, len);
      ip += len;
      op += len;
    } else {
      std::size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= in.size()) return false;
        len += static_cast<unsigned char>(in[ip++]);
      }
      if (ip >= in.size()) return false;
      const std::size_t back =
          ((std::size_t(ctrl & 0x1f) << 8) | static_cast<unsigned char>(in[ip++])) + 1;
      len += 2;
      if (back > op || len > out.size() - op) return false;
      for (std::size_t k = 0; k < len; ++k, ++op) out[op] = out[op - back];
    }
  }
  return op == out.size();
}

/// The blank-separated words of a line (spaces and tabs), into `tok` (cleared first).
inline void pcd_split(std::string_view line, std::vector<std::string_view>& tok) {
  tok.clear();
  for (std::size_t i = 0; i < line.size();) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    std::size_t e = i;
    while (e < line.size() && line[e] != ' ' && line[e] != '\t') ++e;
    if (e > i) tok.push_back(line.substr(i, e - i));
    i = e;
  }
}

/// One value of type (T, size) at p (little-endian) as a double; u32 holds the raw bits of a
/// 4-byte value (for packed colours).
inline double pcd_load(const char* p, char type, int size, std::uint32_t* u32 = nullptr) {
  unsigned char b[8];
  std::memcpy(b, p, std::size_t(size));
  std::uint64_t bits = 0;
  for (int k = size - 1; k >= 0; --k) bits = (bits << 8) | b[k];
  if (u32) *u32 = std::uint32_t(bits);
  if (type == 'F') {
    if (size == 4) return double(std::bit_cast<float>(std::uint32_t(bits)));
    return std::bit_cast<double>(bits);
  }
  if (type == 'U') return double(bits);
  // 'I': sign-extend.
  const int shift = 64 - 8 * size;
  return double(std::int64_t(bits << shift) >> shift);
}

}  // namespace detail

/// Parses a PCD v0.7 (or v0.6/v0.5: same header without VERSION/VIEWPOINT requirements) file
/// from memory. Fields x, y and z are required; `rgb` or `rgba` (4 bytes, one value) gives the
/// colours; every other field (normals, intensity, histograms with COUNT > 1, padding `_`) is
/// skipped. Counts are checked against the bytes present before anything is allocated.
/// @tparam Scalar the type of the returned positions
/// @param[in] bytes  the file's contents
/// @param[in] name   what the error messages call the input (the file's path)
/// @return the points (#P by 3), colours (#P by 3 or 0 rows), width, height and viewpoint
/// @throws gmap::runtime_error "[gmap] read_pcd: '<name>':<line>: …" for a bad header line and
///         "[gmap] read_pcd: '<name>': …" for data that is truncated, malformed or does not
///         decompress
template <class Scalar = float>
PcdCloud<Scalar> parse_pcd(std::string_view bytes, const std::string& name = "<memory>") {
  using detail::pcd_bad;
  struct Field {
    std::string name;
    int size = 0;
    char type = 0;
    std::int64_t count = 1;
    std::size_t offset = 0;  // in a binary record
  };
  std::vector<Field> fields;
  PcdCloud<Scalar> cloud;
  std::int64_t points = -1;
  bool have_width = false, have_height = false, have_size = false, have_type = false;
  std::string data;
  std::vector<std::string_view> seen;  // header keywords read so far
  std::size_t pos = 0;
  int line_no = 0;
  auto parse_int = [&](std::string_view tok, std::int64_t lo, std::int64_t hi, const char* what) {
    std::int64_t v = 0;
    const auto r = std::from_chars(tok.data(), tok.data() + tok.size(), v);
    if (tok.empty() || r.ec != std::errc() || r.ptr != tok.data() + tok.size() || v < lo || v > hi)
      pcd_bad(name, line_no,
              std::string(what) + " '" + gmap::detail::printable(tok) + "' is not an integer in [" +
                  std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return v;
  };
  // ---- header
  while (data.empty()) {
    if (pos >= bytes.size()) pcd_bad(name, line_no, "the header ends before its DATA line");
    std::size_t eol = bytes.find('\n', pos);
    if (eol == std::string_view::npos) eol = bytes.size();
    std::string_view line = bytes.substr(pos, eol - pos);
    pos = eol + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    std::vector<std::string_view> tok;
    detail::pcd_split(line, tok);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string_view key = tok[0];
    const std::size_t n = tok.size() - 1;
    // Each keyword once: a second FIELDS would leave the SIZE and TYPE read before it
    // describing other fields (a fuzzer's finding: an unset size reached the value decoder).
    if (std::find(seen.begin(), seen.end(), key) != seen.end())
      pcd_bad(name, line_no, "'" + gmap::detail::printable(key) + "' appears twice in the header");
    seen.push_back(key);
    auto need_per_field = [&](const char* k) {
      if (fields.empty()) pcd_bad(name, line_no, std::string(k) + " before FIELDS");
      if (n != fields.size())
        pcd_bad(name, line_no,
                std::string(k) + " has " + std::to_string(n) + " entries for " +
                    std::to_string(fields.size()) + " fields");
    };
    if (key == "VERSION") {
      continue;  // 0.5 to 0.7 share what is read here
    } else if (key == "FIELDS" || key == "COLUMNS") {
      if (n == 0 || n > 4096) pcd_bad(name, line_no, "FIELDS needs 1 to 4096 names");
      fields.assign(n, Field{});
      for (std::size_t k = 0; k < n; ++k) fields[k].name = std::string(tok[k + 1]);
    } else if (key == "SIZE") {
      need_per_field("SIZE");
      for (std::size_t k = 0; k < n; ++k) {
        fields[k].size = int(parse_int(tok[k + 1], 1, 8, "SIZE"));
        if (fields[k].size != 1 && fields[k].size != 2 && fields[k].size != 4 &&
            fields[k].size != 8)
          pcd_bad(name, line_no, "SIZE " + std::to_string(fields[k].size) + " is not 1, 2, 4 or 8");
      }
      have_size = true;
    } else if (key == "TYPE") {
      need_per_field("TYPE");
      for (std::size_t k = 0; k < n; ++k) {
        if (tok[k + 1].size() != 1 ||
            std::string_view("FIU").find(tok[k + 1][0]) == std::string_view::npos)
          pcd_bad(name, line_no,
                  "TYPE '" + gmap::detail::printable(tok[k + 1]) + "' is not F, I or U");
        fields[k].type = tok[k + 1][0];
      }
      have_type = true;
    } else if (key == "COUNT") {
      need_per_field("COUNT");
      for (std::size_t k = 0; k < n; ++k)
        fields[k].count = parse_int(tok[k + 1], 1, std::int64_t(1) << 20, "COUNT");
    } else if (key == "WIDTH") {
      if (n != 1) pcd_bad(name, line_no, "WIDTH needs one value");
      cloud.width = parse_int(tok[1], 0, std::int64_t(1) << 40, "WIDTH");
      have_width = true;
    } else if (key == "HEIGHT") {
      if (n != 1) pcd_bad(name, line_no, "HEIGHT needs one value");
      cloud.height = parse_int(tok[1], 1, std::int64_t(1) << 40, "HEIGHT");
      have_height = true;
    } else if (key == "VIEWPOINT") {
      if (n != 7) pcd_bad(name, line_no, "VIEWPOINT needs 7 numbers (tx ty tz qw qx qy qz)");
      for (int k = 0; k < 7; ++k) {
        double v = 0;
        const std::string_view t = tok[std::size_t(k) + 1];
        const auto r = std::from_chars(t.data(), t.data() + t.size(), v);
        if (r.ec != std::errc() || r.ptr != t.data() + t.size() || !std::isfinite(v))
          pcd_bad(name, line_no,
                  "VIEWPOINT value '" + gmap::detail::printable(t) + "' is not a finite number");
        cloud.viewpoint(k) = v;
      }
    } else if (key == "POINTS") {
      if (n != 1) pcd_bad(name, line_no, "POINTS needs one value");
      points = parse_int(tok[1], 0, std::int64_t(1) << 40, "POINTS");
    } else if (key == "DATA") {
      if (n != 1 || (tok[1] != "ascii" && tok[1] != "binary" && tok[1] != "binary_compressed"))
        pcd_bad(name, line_no, "DATA must be ascii, binary or binary_compressed");
      data = std::string(tok[1]);
    } else {
      pcd_bad(name, line_no, "unknown header line '" + gmap::detail::printable(key) + "'");
    }
  }
  if (fields.empty() || !have_size || !have_type)
    pcd_bad(name, line_no, "the header needs FIELDS, SIZE and TYPE before DATA");
  if (!have_width || !have_height) pcd_bad(name, line_no, "the header needs WIDTH and HEIGHT");
  if (cloud.width > (std::int64_t(1) << 40) / cloud.height)
    pcd_bad(name, line_no, "WIDTH × HEIGHT is too large");
  if (points < 0) points = cloud.width * cloud.height;
  if (points != cloud.width * cloud.height)
    pcd_bad(name, line_no,
            "POINTS " + std::to_string(points) +
                " is not WIDTH × HEIGHT = " + std::to_string(cloud.width * cloud.height));
  // Field lookup, record layout.
  int fx = -1, fy = -1, fz = -1, fc = -1;
  std::size_t record = 0;
  std::int64_t values_per_point = 0;
  for (std::size_t k = 0; k < fields.size(); ++k) {
    Field& f = fields[k];
    if (f.type == 'F' && f.size != 4 && f.size != 8)
      pcd_bad(name, line_no,
              "field '" + gmap::detail::printable(f.name) + "' is F of size " +
                  std::to_string(f.size) + "; floats are 4 or 8 bytes");
    f.offset = record;
    record += std::size_t(f.size) * std::size_t(f.count);
    values_per_point += f.count;
    const bool one = f.count == 1;
    if (f.name == "x" && one) fx = int(k);
    if (f.name == "y" && one) fy = int(k);
    if (f.name == "z" && one) fz = int(k);
    if ((f.name == "rgb" || f.name == "rgba") && one && f.size == 4) fc = int(k);
  }
  if (fx < 0 || fy < 0 || fz < 0)
    pcd_bad(name, line_no, "the cloud has no x, y and z fields (one value each)");
  const std::string_view body = bytes.substr(std::min(pos, bytes.size()));
  const std::size_t P = std::size_t(points);

  auto allocate = [&] {
    cloud.points.resize(Eigen::Index(P), 3);
    if (fc >= 0) cloud.colors.resize(Eigen::Index(P), 3);
  };
  auto set_color = [&](std::size_t i, std::uint32_t packed) {
    cloud.colors(Eigen::Index(i), 0) = std::uint8_t((packed >> 16) & 0xff);
    cloud.colors(Eigen::Index(i), 1) = std::uint8_t((packed >> 8) & 0xff);
    cloud.colors(Eigen::Index(i), 2) = std::uint8_t(packed & 0xff);
  };
  const int xyz[3] = {fx, fy, fz};

  if (data == "ascii") {
    // Every point takes at least 2 bytes per value ("0 " or "0\n"): check before allocating.
    if (P > 0 && (body.size() + 1) / 2 / std::size_t(values_per_point) < P)
      pcd_bad(name, 0,
              "POINTS " + std::to_string(P) + " needs more bytes than the " +
                  std::to_string(body.size()) + " after the header");
    allocate();
    std::size_t at = 0;
    int ln = line_no;
    std::vector<std::string_view> tok;
    for (std::size_t i = 0; i < P; ++i) {
      // The next non-empty line.
      std::string_view line;
      do {
        if (at >= body.size())
          pcd_bad(name, 0,
                  "ascii data ends after " + std::to_string(i) + " of " + std::to_string(P) +
                      " points");
        std::size_t eol = body.find('\n', at);
        if (eol == std::string_view::npos) eol = body.size();
        line = body.substr(at, eol - at);
        at = eol + 1;
        ++ln;
        if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
      } while (line.find_first_not_of(" \t") == std::string_view::npos);
      detail::pcd_split(line, tok);
      if (std::int64_t(tok.size()) != values_per_point)
        pcd_bad(name, ln,
                "point " + std::to_string(i) + " has " + std::to_string(tok.size()) +
                    " values; the fields need " + std::to_string(values_per_point));
      std::size_t first = 0;  // index of the field's first value on the line
      for (std::size_t k = 0; k < fields.size(); ++k) {
        const Field& f = fields[k];
        const bool wanted = int(k) == fx || int(k) == fy || int(k) == fz || int(k) == fc;
        if (wanted) {
          const std::string_view t = tok[first];
          double v = 0;
          const char* b = t.data();
          const char* e = t.data() + t.size();
          if (b != e && *b == '+') ++b;
          // nan is PCL's invalid point in an organized cloud; from_chars reads "nan" and "inf".
          const auto r = std::from_chars(b, e, v);
          if (r.ec != std::errc() || r.ptr != e)
            pcd_bad(name, ln,
                    "value '" + gmap::detail::printable(t) + "' of field '" +
                        gmap::detail::printable(f.name) + "' is not a number");
          if (int(k) == fc) {
            std::uint32_t packed = 0;
            if (f.type == 'F') {
              packed = std::bit_cast<std::uint32_t>(float(v));
            } else {
              if (!(v >= 0 && v <= 4294967295.0) || v != std::floor(v))
                pcd_bad(
                    name, ln,
                    "colour '" + gmap::detail::printable(t) + "' is not a 32-bit unsigned integer");
              packed = std::uint32_t(v);
            }
            set_color(i, packed);
          } else {
            for (int c = 0; c < 3; ++c)
              if (xyz[c] == int(k)) cloud.points(Eigen::Index(i), c) = Scalar(v);
          }
        }
        first += std::size_t(f.count);
      }
    }
    return cloud;
  }

  // Binary layouts: the point records back to back (binary) or the fields one after the other
  // (binary_compressed, after LZF decompression).
  std::string storage;  // binary_compressed: the decompressed fields
  const bool soa = data == "binary_compressed";
  if (P > 0 && record > (std::numeric_limits<std::size_t>::max() / 2) / P)
    pcd_bad(name, 0, "the records' total size overflows");
  const std::size_t need = P * record;
  if (soa) {
    if (body.size() < 8) pcd_bad(name, 0, "binary_compressed data needs its two 4-byte sizes");
    std::uint32_t csize = 0, usize = 0;
    detail::pcd_load(body.data(), 'U', 4, &csize);
    detail::pcd_load(body.data() + 4, 'U', 4, &usize);
    if (csize > body.size() - 8)
      pcd_bad(name, 0,
              "the compressed size " + std::to_string(csize) + " exceeds the " +
                  std::to_string(body.size() - 8) + " bytes present");
    if (usize != need)
      pcd_bad(name, 0,
              "the uncompressed size " + std::to_string(usize) + " is not POINTS × " +
                  std::to_string(record) + " bytes per point = " + std::to_string(need));
    // LZF expands at most 88× (a 3-byte back reference copies 264 bytes): refuse a size claim
    // the compressed bytes cannot produce before allocating it.
    if (usize > std::uint64_t(csize) * 88 + 32)
      pcd_bad(name, 0,
              "the uncompressed size " + std::to_string(usize) + " cannot come from " +
                  std::to_string(csize) + " compressed bytes");
    storage.assign(usize, '\0');
    if (!detail::lzf_decompress(body.substr(8, csize), storage))
      pcd_bad(name, 0,
              "the binary_compressed data does not decompress (LZF) to " + std::to_string(usize) +
                  " bytes");
  } else if (body.size() < need) {
    pcd_bad(name, 0,
            "binary data holds " + std::to_string(body.size()) + " bytes; POINTS × " +
                std::to_string(record) + " bytes per point need " + std::to_string(need));
  }
  allocate();
  const char* base = soa ? storage.data() : body.data();
  auto at = [&](int k, std::size_t i) {
    const Field& f = fields[std::size_t(k)];
    if (soa) return base + P * f.offset + i * std::size_t(f.size);
    return base + i * record + f.offset;
  };
  for (std::size_t i = 0; i < P; ++i) {
    for (int c = 0; c < 3; ++c) {
      const Field& f = fields[std::size_t(xyz[c])];
      cloud.points(Eigen::Index(i), c) = Scalar(detail::pcd_load(at(xyz[c], i), f.type, f.size));
    }
    if (fc >= 0) {
      std::uint32_t packed = 0;
      detail::pcd_load(at(fc, i), fields[std::size_t(fc)].type, 4, &packed);
      set_color(i, packed);
    }
  }
  return cloud;
}

/// Reads a PCD file (see parse_pcd).
/// @throws gmap::runtime_error naming the file if it cannot be read or is not a valid PCD file
template <class Scalar = float>
PcdCloud<Scalar> read_pcd(const std::filesystem::path& path) {
  return parse_pcd<Scalar>(gmap::detail::read_file(path, "read_pcd"), path.string());
}

/// Writes a point cloud as a PCD v0.7 file (fields x y z of the points' type, F 4 for float and
/// F 8 otherwise, and `rgb` F 4 packed when colours are given), unorganized (HEIGHT 1), through
/// a temporary file renamed over `path`, so a reader never sees a half-written file.
/// @param[in] path    destination file; its folder must exist
/// @param[in] P       #P by 3 positions
/// @param[in] colors  #P by 3 colours, or 0 rows for none
/// @param[in] format  PcdData::binary (default) or PcdData::ascii (17 significant digits for
///                    double, 9 for float: the values read back exactly)
/// @throws gmap::invalid_argument if P is not #P by 3 or colors has the wrong shape
/// @throws gmap::runtime_error naming the file if it cannot be written
template <class DerivedP>
void write_pcd(const std::filesystem::path& path, const Eigen::MatrixBase<DerivedP>& P,
               const ColorMatrix& colors = ColorMatrix(), PcdData format = PcdData::binary) {
  using Stored =
      std::conditional_t<std::is_same_v<typename DerivedP::Scalar, float>, float, double>;
  static_assert(std::endian::native == std::endian::little,
                "gmap::io::write_pcd writes little-endian data on little-endian hosts only");
  if (P.cols() != 3)
    gmap::detail::raise<invalid_argument>("write_pcd", "P has ", P.cols(),
                                          " columns; pass the points as a #P by 3 matrix");
  const bool rgb = colors.rows() > 0;
  if (rgb && colors.rows() != P.rows())
    gmap::detail::raise<invalid_argument>("write_pcd", "colors has ", colors.rows(),
                                          " rows but P has ", P.rows(),
                                          "; pass one RGB row per point or an empty matrix");
  const int sz = int(sizeof(Stored));
  std::ostringstream out;
  out << "# .PCD v0.7 - Point Cloud Data file format (written by gmap)\nVERSION 0.7\n";
  out << "FIELDS x y z" << (rgb ? " rgb" : "") << "\nSIZE " << sz << ' ' << sz << ' ' << sz
      << (rgb ? " 4" : "") << "\nTYPE F F F" << (rgb ? " F" : "") << "\nCOUNT 1 1 1"
      << (rgb ? " 1" : "") << "\nWIDTH " << P.rows()
      << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " << P.rows() << "\nDATA "
      << (format == PcdData::ascii ? "ascii" : "binary") << "\n";
  auto packed = [&](Eigen::Index i) {
    return (std::uint32_t(colors(i, 0)) << 16) | (std::uint32_t(colors(i, 1)) << 8) |
           std::uint32_t(colors(i, 2));
  };
  std::string bytes = out.str();
  if (format == PcdData::ascii) {
    std::ostringstream body;
    body.precision(std::numeric_limits<Stored>::max_digits10);
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      body << Stored(P(i, 0)) << ' ' << Stored(P(i, 1)) << ' ' << Stored(P(i, 2));
      if (rgb) body << ' ' << std::uint32_t(packed(i));  // read back as F: see below
      body << '\n';
    }
    if (rgb) {
      // An ascii rgb field of TYPE F holds the float whose bits are the packed colour; PCL
      // writes it so. Write the field as U 4 instead (same bits, exact in text).
      const std::string::size_type t = bytes.find("TYPE F F F F");
      bytes.replace(t, 12, "TYPE F F F U");
    }
    bytes += body.str();
  } else {
    const std::size_t rec = 3 * sizeof(Stored) + (rgb ? 4 : 0);
    std::string body(std::size_t(P.rows()) * rec, '\0');
    for (Eigen::Index i = 0; i < P.rows(); ++i) {
      char* r = body.data() + std::size_t(i) * rec;
      for (int c = 0; c < 3; ++c) {
        const Stored v = Stored(P(i, c));
        std::memcpy(r + std::size_t(c) * sizeof(Stored), &v, sizeof(Stored));  // little-endian
      }
      if (rgb) {
        const std::uint32_t v = packed(i);
        std::memcpy(r + 3 * sizeof(Stored), &v, 4);
      }
    }
    bytes += body;
  }
  detail::write_file_atomic(path, bytes, "write_pcd");
}

}  // namespace gmap::io
