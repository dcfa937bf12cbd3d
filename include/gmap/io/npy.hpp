/// @file
/// NumPy `.npy` (format version 1.0) read/write: float32, float64, int32, int64 and uint8,
/// little-endian, C order. The GMAP dataset layout (point_cloud.npy, seg_label.npy, ...) uses it.
/// Thread safety: reentrant; writers of one path from several threads or processes each use their
/// own temporary file, and the last rename wins (tests/io/npy.cpp).
#pragma once

#include <unistd.h>
#include <Eigen/Core>

#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <string_view>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"

namespace gmap::io {

/// Element types `.npy` files may hold here, with their NumPy descr ('<f4', '<f8', '<i4', '<i8',
/// '|u1').
enum class NpyDType { f32, f64, i32, i64, u8 };

/// A `.npy` array as read from disk: dtype, shape (C order) and the raw little-endian bytes.
struct NpyArray {
  NpyDType dtype = NpyDType::f32;
  std::vector<std::int64_t> shape;  ///< e.g. {N, 3}; {} for a 0-d array
  std::vector<unsigned char> data;  ///< prod(shape)·itemsize bytes, C order, little-endian

  /// Number of elements, prod(shape) (0 when any extent is 0).
  /// @throws gmap::runtime_error if an extent is negative or the product overflows std::int64_t
  std::int64_t numel() const {
    for (auto d : shape)
      if (d == 0) return 0;
    std::int64_t n = 1;
    for (auto d : shape) {
      if (d < 0 || n > std::numeric_limits<std::int64_t>::max() / d)
        gmap::detail::raise<runtime_error>("NpyArray::numel",
                                           "the shape's product overflows "
                                           "std::int64_t (or an extent is negative); the array "
                                           "is corrupt");
      n *= d;
    }
    return n;
  }

  /// The elements converted to T (any arithmetic type), in C order.
  template <class T>
  std::vector<T> values() const;
};

namespace detail {

inline std::size_t npy_itemsize(NpyDType t) {
  switch (t) {
    case NpyDType::f32:
      return 4;
    case NpyDType::f64:
      return 8;
    case NpyDType::i32:
      return 4;
    case NpyDType::i64:
      return 8;
    case NpyDType::u8:
      return 1;
  }
  return 0;
}

inline const char* npy_descr(NpyDType t) {
  switch (t) {
    case NpyDType::f32:
      return "<f4";
    case NpyDType::f64:
      return "<f8";
    case NpyDType::i32:
      return "<i4";
    case NpyDType::i64:
      return "<i8";
    case NpyDType::u8:
      return "|u1";
  }
  return "";
}

template <class T>
constexpr NpyDType npy_dtype_of() {
  if constexpr (std::is_same_v<T, float>)
    return NpyDType::f32;
  else if constexpr (std::is_same_v<T, double>)
    return NpyDType::f64;
  else if constexpr (std::is_same_v<T, std::int32_t>)
    return NpyDType::i32;
  else if constexpr (std::is_same_v<T, std::int64_t>)
    return NpyDType::i64;
  else if constexpr (std::is_same_v<T, std::uint8_t>)
    return NpyDType::u8;
  else
    static_assert(sizeof(T) == 0,
                  "gmap::io npy: element type must be float, double, int32_t, int64_t or uint8_t");
}

// This library targets little-endian hosts (x86-64, aarch64); .npy files are written '<'.
static_assert(std::endian::native == std::endian::little,
              "gmap::io npy: only little-endian hosts are supported");

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so that a
/// reader never sees a half-written file. The temporary's name is unique to the process, thread
/// and call (`<path>.tmp-<pid>-<thread>-<n>`), so concurrent writers of one path never share it;
/// it is removed when the write fails.
inline void write_file_atomic(const std::filesystem::path& path, const std::string& bytes,
                              const char* function) {
  static std::atomic<unsigned> counter{0};
  const std::filesystem::path tmp =
      path.string() + ".tmp-" + std::to_string(::getpid()) + "-" +
      std::to_string(std::hash<std::thread::id>{}(std::this_thread::get_id()) % 1000000007u) + "-" +
      std::to_string(counter.fetch_add(1));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      gmap::detail::raise<runtime_error>(
          function, "cannot open '", tmp.string(),
          "' for writing; check that the folder exists and is writable");
    out.write(bytes.data(), std::streamsize(bytes.size()));
    out.close();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      gmap::detail::raise<runtime_error>(function, "writing '", tmp.string(),
                                         "' failed; is the disk full?");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    gmap::detail::raise<runtime_error>(function, "cannot rename '", tmp.string(), "' to '",
                                       path.string(), "'; check permissions");
  }
}

inline std::string npy_header(NpyDType dtype, const std::vector<std::int64_t>& shape) {
  std::string dict = "{'descr': '";
  dict += npy_descr(dtype);
  dict += "', 'fortran_order': False, 'shape': (";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    dict += std::to_string(shape[i]);
    if (shape.size() == 1 || i + 1 < shape.size()) dict += ",";
    if (i + 1 < shape.size()) dict += " ";
  }
  dict += "), }";
  // Magic (6) + version (2) + header length (2) + dict + padding + '\n' is a multiple of 64.
  std::size_t total = 10 + dict.size() + 1;
  std::size_t padded = (total + 63) / 64 * 64;
  dict.append(padded - total, ' ');
  dict += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  const std::uint16_t len = std::uint16_t(dict.size());
  out += char(len & 0xff);
  out += char(len >> 8);
  out += dict;
  return out;
}

[[noreturn]] inline void npy_bad(const std::string& path, const std::string& what) {
  gmap::detail::raise<runtime_error>("read_npy", "'", path,
                                     "' is not a valid .npy v1.0 file: ", what,
                                     "; write it with numpy.save or gmap::io::write_npy");
}

}  // namespace detail

/// Writes an n-d array of T (float, double, int32_t, int64_t, uint8_t) to `path` as `.npy` v1.0,
/// through a temporary file and a rename.
/// @param[in] path   output file (its folder must exist)
/// @param[in] data   prod(shape) elements in C order
/// @param[in] shape  the array's shape, e.g. {N, 3}
/// @throws gmap::invalid_argument if data.size() != prod(shape) or a dimension is negative
/// @throws gmap::runtime_error if the file cannot be written
template <class T>
void write_npy(const std::filesystem::path& path, const T* data,
               const std::vector<std::int64_t>& shape) {
  constexpr NpyDType dt = detail::npy_dtype_of<T>();
  std::int64_t n = 1;
  for (auto d : shape) {
    if (d < 0)
      gmap::detail::raise<invalid_argument>("write_npy", "negative dimension ", d, " in shape");
    n *= d;
  }
  if (n > 0 && data == nullptr)
    gmap::detail::raise<invalid_argument>("write_npy", "null data for ", n, " elements");
  std::string bytes = detail::npy_header(dt, shape);
  const std::size_t header = bytes.size();
  bytes.resize(header + std::size_t(n) * sizeof(T));
  if (n > 0) std::memcpy(bytes.data() + header, data, std::size_t(n) * sizeof(T));
  detail::write_file_atomic(path, bytes, "write_npy");
}

/// Writes an Eigen matrix as a 2-D `.npy` array (rows × cols, C order whatever M's storage
/// order), or as a 1-D array of length rows·cols when `as_vector` is true.
/// @param[in] M  any dense matrix of float, double, int32_t, int64_t or uint8_t
/// @throws gmap::runtime_error if the file cannot be written
template <class Derived>
void write_npy_matrix(const std::filesystem::path& path, const Eigen::DenseBase<Derived>& M,
                      bool as_vector = false) {
  using T = typename Derived::Scalar;
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> R = M;
  std::vector<std::int64_t> shape;
  if (as_vector)
    shape = {std::int64_t(R.size())};
  else
    shape = {std::int64_t(R.rows()), std::int64_t(R.cols())};
  write_npy(path, R.data(), shape);
}

/// Parses the bytes of a `.npy` v1.0 (or v2.0/3.0 header) file held in memory: '<f4', '<f8',
/// '<i4', '<i8' or '|u1' data in C order. The shape is checked against the bytes present before
/// anything is allocated.
/// @param[in] bytes  the file's contents
/// @param[in] name   what the error messages call the input (a path, "<memory>")
/// @throws gmap::runtime_error "[gmap] read_npy: '<name>' ..." if the bytes are truncated, have a
///         bad magic or header, are Fortran-ordered, big-endian or of another dtype
inline NpyArray parse_npy(std::string_view bytes, const std::string& name = "<memory>") {
  const std::string& p = name;
  if (bytes.size() < 10 || std::memcmp(bytes.data(), "\x93NUMPY", 6) != 0)
    detail::npy_bad(p, "bad magic string");
  const int major = static_cast<unsigned char>(bytes[6]);
  std::size_t hlen = 0, hstart = 0;
  if (major == 1) {
    hlen = std::size_t(static_cast<unsigned char>(bytes[8])) |
           (std::size_t(static_cast<unsigned char>(bytes[9])) << 8);
    hstart = 10;
  } else if (major == 2 || major == 3) {
    if (bytes.size() < 12) detail::npy_bad(p, "truncated header");
    for (int i = 0; i < 4; ++i)
      hlen |= std::size_t(static_cast<unsigned char>(bytes[8 + i])) << (8 * i);
    hstart = 12;
  } else {
    detail::npy_bad(p, "unsupported format version " + std::to_string(major));
  }
  if (bytes.size() < hstart + hlen) detail::npy_bad(p, "truncated header");
  const std::string h(bytes.substr(hstart, hlen));
  auto value_of = [&](const std::string& key) -> std::string {
    std::size_t k = h.find("'" + key + "'");
    if (k == std::string::npos) k = h.find("\"" + key + "\"");
    if (k == std::string::npos) detail::npy_bad(p, "header has no '" + key + "'");
    std::size_t c = h.find(':', k);
    if (c == std::string::npos) detail::npy_bad(p, "header key '" + key + "' has no value");
    ++c;
    while (c < h.size() && h[c] == ' ') ++c;
    return h.substr(c);
  };
  NpyArray a;
  {
    const std::string v = value_of("descr");
    if (v.size() < 2 || (v[0] != '\'' && v[0] != '"')) detail::npy_bad(p, "bad descr");
    const std::size_t e = v.find(v[0], 1);
    if (e == std::string::npos) detail::npy_bad(p, "bad descr");
    const std::string d = v.substr(1, e - 1);
    if (d == "<f4")
      a.dtype = NpyDType::f32;
    else if (d == "<f8")
      a.dtype = NpyDType::f64;
    else if (d == "<i4")
      a.dtype = NpyDType::i32;
    else if (d == "<i8")
      a.dtype = NpyDType::i64;
    else if (d == "|u1" || d == "<u1" || d == "|b1")
      a.dtype = NpyDType::u8;
    else
      detail::npy_bad(p, "unsupported dtype '" + d + "' (need <f4, <f8, <i4, <i8 or |u1)");
  }
  {
    const std::string v = value_of("fortran_order");
    if (v.rfind("False", 0) != 0) {
      if (v.rfind("True", 0) == 0) detail::npy_bad(p, "Fortran order is not supported");
      detail::npy_bad(p, "bad fortran_order");
    }
  }
  {
    const std::string v = value_of("shape");
    if (v.empty() || v[0] != '(') detail::npy_bad(p, "bad shape");
    const std::size_t e = v.find(')');
    if (e == std::string::npos) detail::npy_bad(p, "bad shape");
    const std::string body = v.substr(1, e - 1);
    std::size_t i = 0;
    while (i < body.size()) {
      while (i < body.size() && (body[i] == ' ' || body[i] == ',')) ++i;
      if (i >= body.size()) break;
      if (body[i] < '0' || body[i] > '9') detail::npy_bad(p, "bad shape entry");
      std::int64_t d = 0;
      while (i < body.size() && body[i] >= '0' && body[i] <= '9') {
        d = d * 10 + (body[i] - '0');
        if (d > (std::int64_t(1) << 48)) detail::npy_bad(p, "shape entry too large");
        ++i;
      }
      if (i < body.size() && body[i] == 'L') ++i;  // Python 2 long suffix
      a.shape.push_back(d);
    }
  }
  // The element count is checked against the bytes present before it is multiplied out, so a
  // shape whose product overflows or exceeds the file is refused, never wrapped.
  const std::size_t item = detail::npy_itemsize(a.dtype);
  const std::size_t have = bytes.size() - hstart - hlen;
  std::size_t n = 1;
  bool empty = false;
  for (auto d : a.shape) empty = empty || d == 0;
  if (!empty)
    for (auto d : a.shape) {
      if (n > have / item / std::size_t(d))
        detail::npy_bad(
            p, "truncated data (" + std::to_string(have) + " bytes, fewer than the shape needs)");
      n *= std::size_t(d);
    }
  const std::size_t need = empty ? 0 : n * item;
  if (have < need)
    detail::npy_bad(p, "truncated data (" + std::to_string(have) + " bytes, shape needs " +
                           std::to_string(need) + ")");
  a.data.assign(bytes.begin() + std::ptrdiff_t(hstart + hlen),
                bytes.begin() + std::ptrdiff_t(hstart + hlen + need));
  return a;
}

/// Reads a `.npy` v1.0 (or v2.0/3.0 header) file holding '<f4', '<f8', '<i4', '<i8' or '|u1'
/// data in C order (see parse_npy).
/// @throws gmap::runtime_error naming the file if it cannot be read, is truncated, has a bad
///         magic or header, is Fortran-ordered, big-endian or of another dtype
inline NpyArray read_npy(const std::filesystem::path& path) {
  return parse_npy(gmap::detail::read_file(path, "read_npy"), path.string());
}

template <class T>
std::vector<T> NpyArray::values() const {
  static_assert(std::is_arithmetic_v<T>, "NpyArray::values: T must be arithmetic");
  static_assert(!std::is_same_v<T, char> && !std::is_same_v<T, wchar_t> &&
                    !std::is_same_v<T, char8_t> && !std::is_same_v<T, char16_t> &&
                    !std::is_same_v<T, char32_t>,
                "NpyArray::values: use std::int8_t or std::uint8_t, not a character type");
  const std::size_t n = std::size_t(numel());
  std::vector<T> out;
  if (data.size() / detail::npy_itemsize(dtype) < n)
    gmap::detail::raise<runtime_error>("NpyArray::values", "holds ", data.size(),
                                       " bytes but its shape needs ", n, " elements of ",
                                       detail::npy_itemsize(dtype), " bytes");
  out.resize(n);
  // A value that T cannot hold (NaN, ±inf, out of T's range, a fraction for an integer T) is
  // refused: the conversion would be undefined behaviour or silent garbage.
  auto bad = [](std::size_t i, double v) {
    gmap::detail::raise<runtime_error>("NpyArray::values", "element ", i, " (", v,
                                       ") cannot be represented in the requested type; read the "
                                       "array with a wider or floating-point type");
  };
  auto load = [&](auto tag) {
    using S = decltype(tag);
    for (std::size_t i = 0; i < n; ++i) {
      S s;
      std::memcpy(&s, data.data() + i * sizeof(S), sizeof(S));
      if constexpr (std::is_same_v<T, bool>) {
        if (!(s == S(0) || s == S(1))) bad(i, double(s));
      } else if constexpr (std::is_integral_v<T> && std::is_floating_point_v<S>) {
        // T holds the whole numbers of [lo, hi), both exact doubles: -2^digits (or 0) .. 2^digits.
        const double hi = std::ldexp(1.0, std::numeric_limits<T>::digits);
        const double lo = std::is_signed_v<T> ? -hi : 0.0;
        if (!(double(s) >= lo && double(s) < hi) || double(s) != std::trunc(double(s)))
          bad(i, double(s));
      } else if constexpr (std::is_integral_v<T> && std::is_integral_v<S>) {
        if (!std::in_range<T>(s)) bad(i, double(s));
      }
      out[i] = T(s);
    }
  };
  switch (dtype) {
    case NpyDType::f32:
      load(float{});
      break;
    case NpyDType::f64:
      load(double{});
      break;
    case NpyDType::i32:
      load(std::int32_t{});
      break;
    case NpyDType::i64:
      load(std::int64_t{});
      break;
    case NpyDType::u8:
      load(std::uint8_t{});
      break;
  }
  return out;
}

/// Reads a 1-D or 2-D `.npy` file into a row-major matrix of T (a 1-D array of length n becomes
/// n × 1), converting the element type.
/// @param[in] expected_cols  if > 0, the number of columns required (e.g. 3 for a cloud)
/// @throws gmap::runtime_error if the file is invalid, has rank > 2 or the wrong column count
template <class T>
Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> read_npy_matrix(
    const std::filesystem::path& path, Eigen::Index expected_cols = 0) {
  const NpyArray a = read_npy(path);
  Eigen::Index rows = 0, cols = 0;
  if (a.shape.size() == 1)
    rows = Eigen::Index(a.shape[0]), cols = 1;
  else if (a.shape.size() == 2)
    rows = Eigen::Index(a.shape[0]), cols = Eigen::Index(a.shape[1]);
  else
    gmap::detail::raise<runtime_error>("read_npy_matrix", "'", path.string(), "' has rank ",
                                       a.shape.size(), "; expected a 1-D or 2-D array");
  if (expected_cols > 0 && cols != expected_cols)
    gmap::detail::raise<runtime_error>("read_npy_matrix", "'", path.string(), "' has ", cols,
                                       " columns; expected ", expected_cols);
  const std::vector<T> v = a.values<T>();
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> M(rows, cols);
  for (Eigen::Index i = 0; i < M.size(); ++i) M.data()[i] = v[std::size_t(i)];
  return M;
}

}  // namespace gmap::io
