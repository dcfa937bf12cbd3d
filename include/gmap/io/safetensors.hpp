/// @file
/// Reading and writing safetensors weight files (https://github.com/huggingface/safetensors
/// format): an 8-byte little-endian u64 header length N, N bytes of UTF-8 JSON
/// `{"name": {"dtype": "F32", "shape": [...], "data_offsets": [begin, end]}, ...,
/// "__metadata__": {"key": "value"}}`, then the raw little-endian data buffer. Offsets are
/// relative to the start of the buffer; the tensors must tile it exactly (sorted by offset, each
/// begins where the previous ends, the last ends at the end of the file), as the reference
/// implementation requires.
/// Thread safety: reentrant; writers of one path from several threads or processes each use their
/// own temporary file, and the last rename wins (tests/io/npy.cpp).
#pragma once

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <system_error>
#include <utility>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/io/detail/json.hpp"
#include "gmap/io/tensor.hpp"

namespace gmap::io {

/// The free-form string → string `__metadata__` entry of a safetensors header.
using Metadata = std::map<std::string, std::string>;

/// Bytes per element of `dtype` on disk (F16/BF16 2, F32/I32 4, F64/I64 8, U8/BOOL 1).
inline std::size_t dtype_size(DType dtype) {
  switch (dtype) {
    case DType::F16:
    case DType::BF16:
      return 2;
    case DType::F32:
    case DType::I32:
      return 4;
    case DType::F64:
    case DType::I64:
      return 8;
    case DType::U8:
    case DType::BOOL:
      return 1;
  }
  return 0;
}

/// The safetensors spelling of `dtype` ("F32", "BF16", ...).
inline const char* dtype_name(DType dtype) {
  switch (dtype) {
    case DType::F16:
      return "F16";
    case DType::BF16:
      return "BF16";
    case DType::F32:
      return "F32";
    case DType::F64:
      return "F64";
    case DType::I64:
      return "I64";
    case DType::I32:
      return "I32";
    case DType::U8:
      return "U8";
    case DType::BOOL:
      return "BOOL";
  }
  return "?";
}

/// The DType spelled `name` in a safetensors header, or nullopt for an unsupported one.
inline std::optional<DType> dtype_from_name(std::string_view name) {
  for (DType d : {DType::F16, DType::BF16, DType::F32, DType::F64, DType::I64, DType::I32,
                  DType::U8, DType::BOOL})
    if (name == dtype_name(d)) return d;
  return std::nullopt;
}

namespace detail {

/// IEEE binary16 bits → double (exact: every half is a double).
inline double half_to_double(std::uint16_t h) {
  const int sign = (h >> 15) & 1, exponent = (h >> 10) & 0x1F, mantissa = h & 0x3FF;
  double v;
  if (exponent == 0)
    v = std::ldexp(double(mantissa), -24);  // zero and subnormals
  else if (exponent == 31)
    v = mantissa ? std::numeric_limits<double>::quiet_NaN()
                 : std::numeric_limits<double>::infinity();
  else
    v = std::ldexp(double(1024 + mantissa), exponent - 25);
  return sign ? -v : v;
}

/// bfloat16 bits → double (exact: bfloat16 is the upper half of a binary32).
inline double bfloat16_to_double(std::uint16_t b) {
  const std::uint32_t bits = std::uint32_t(b) << 16;
  float f;
  std::memcpy(&f, &bits, 4);
  return double(f);
}

/// Rounds |x| to the nearest integer, ties to even, without depending on the FPU rounding mode.
inline double round_half_even(double q) {
  double r = std::floor(q);
  const double diff = q - r;
  if (diff > 0.5 || (diff == 0.5 && std::fmod(r, 2.0) != 0.0)) r += 1.0;
  return r;
}

/// double → the bits of a binary float with `exponent_bits` / `mantissa_bits` (IEEE layout),
/// correctly rounded (nearest, ties to even) in one step, overflowing to ±inf.
inline std::uint32_t encode_small_float(double x, int exponent_bits, int mantissa_bits) {
  const std::uint32_t sign = std::signbit(x) ? 1u : 0u;
  const std::uint32_t sign_bit = sign << (exponent_bits + mantissa_bits);
  const std::uint32_t exp_all_ones = (1u << exponent_bits) - 1u;
  const std::uint32_t inf_bits = sign_bit | (exp_all_ones << mantissa_bits);
  if (std::isnan(x)) return inf_bits | (1u << (mantissa_bits - 1));  // quiet NaN
  const double a = std::fabs(x);
  if (std::isinf(a)) return inf_bits;
  const int bias = (1 << (exponent_bits - 1)) - 1, emin = 1 - bias;
  if (a < std::ldexp(1.0, emin)) {
    // Subnormal range: the spacing is 2^(emin - mantissa_bits). m == 2^mantissa_bits rounds up
    // into the smallest normal, whose bit pattern is exactly that integer.
    const double m = round_half_even(std::ldexp(a, mantissa_bits - emin));
    return sign_bit | std::uint32_t(m);
  }
  int k;
  std::frexp(a, &k);  // a = f·2^k, f ∈ [0.5, 1)  =>  a ∈ [2^E, 2^(E+1)) with E = k − 1
  int e = k - 1;
  double m = round_half_even(std::ldexp(a, mantissa_bits - e));  // ∈ [2^mb, 2^(mb+1)]
  if (m == std::ldexp(1.0, mantissa_bits + 1)) m = std::ldexp(1.0, mantissa_bits), ++e;
  if (e > bias) return inf_bits;
  return sign_bit | (std::uint32_t(e + bias) << mantissa_bits) |
         (std::uint32_t(m) - (1u << mantissa_bits));
}

/// double → IEEE binary16 bits, round to nearest even.
inline std::uint16_t double_to_half(double x) {
  return std::uint16_t(encode_small_float(x, 5, 10));
}

/// double → bfloat16 bits, round to nearest even.
inline std::uint16_t double_to_bfloat16(double x) {
  return std::uint16_t(encode_small_float(x, 8, 7));
}

inline std::uint64_t st_load_le(const std::uint8_t* p, int bytes) {
  std::uint64_t v = 0;
  for (int k = bytes - 1; k >= 0; --k) v = (v << 8) | p[k];
  return v;
}

inline void st_store_le(std::uint8_t* p, std::uint64_t v, int bytes) {
  for (int k = 0; k < bytes; ++k) p[k] = std::uint8_t(v >> (8 * k));
}

/// One element of `dtype` at `p` (little-endian) as a double.
inline double decode_element(const std::uint8_t* p, DType dtype) {
  switch (dtype) {
    case DType::F16:
      return half_to_double(std::uint16_t(st_load_le(p, 2)));
    case DType::BF16:
      return bfloat16_to_double(std::uint16_t(st_load_le(p, 2)));
    case DType::F32: {
      const auto bits = std::uint32_t(st_load_le(p, 4));
      float f;
      std::memcpy(&f, &bits, 4);
      return double(f);
    }
    case DType::F64: {
      const std::uint64_t bits = st_load_le(p, 8);
      double d;
      std::memcpy(&d, &bits, 8);
      return d;
    }
    case DType::I64:
      return double(std::int64_t(st_load_le(p, 8)));
    case DType::I32:
      return double(std::int32_t(std::uint32_t(st_load_le(p, 4))));
    case DType::U8:
      return double(p[0]);
    case DType::BOOL:
      return p[0] ? 1.0 : 0.0;
  }
  return 0.0;
}

/// Stores v as one element of `dtype` at p; false when v is not representable in an integer
/// dtype (fraction, out of range, NaN) or not 0/1 for BOOL.
inline bool encode_element(std::uint8_t* p, DType dtype, double v) {
  switch (dtype) {
    case DType::F16:
      st_store_le(p, double_to_half(v), 2);
      return true;
    case DType::BF16:
      st_store_le(p, double_to_bfloat16(v), 2);
      return true;
    case DType::F32: {
      const float f = float(v);
      std::uint32_t bits;
      std::memcpy(&bits, &f, 4);
      st_store_le(p, bits, 4);
      return true;
    }
    case DType::F64: {
      std::uint64_t bits;
      std::memcpy(&bits, &v, 8);
      st_store_le(p, bits, 8);
      return true;
    }
    case DType::I64:
      // 2^63 is accepted and saturates to INT64_MAX: it is what INT64_MAX becomes as a double,
      // so a file read with read_safetensors can always be written back.
      if (!(v >= -9223372036854775808.0 && v <= 9223372036854775808.0) || v != std::floor(v))
        return false;
      st_store_le(p,
                  v == 9223372036854775808.0
                      ? std::uint64_t(std::numeric_limits<std::int64_t>::max())
                      : std::uint64_t(std::int64_t(v)),
                  8);
      return true;
    case DType::I32:
      if (!(v >= -2147483648.0 && v <= 2147483647.0) || v != std::floor(v)) return false;
      st_store_le(p, std::uint32_t(std::int32_t(v)), 4);
      return true;
    case DType::U8:
      if (!(v >= 0.0 && v <= 255.0) || v != std::floor(v)) return false;
      p[0] = std::uint8_t(v);
      return true;
    case DType::BOOL:
      if (v != 0.0 && v != 1.0) return false;
      p[0] = v != 0.0 ? 1 : 0;
      return true;
  }
  return false;
}

/// The largest header the reader accepts (the reference implementation's limit, 100 MB).
inline constexpr std::uint64_t max_header_bytes = 100'000'000;

struct HeaderEntry {
  std::string name;
  DType dtype;
  std::vector<std::int64_t> shape;
  std::uint64_t begin, end;
};

/// The parser behind read_safetensors / parse_safetensors. Errors read
/// "[gmap] <function>: <source>: <problem>".
inline TensorMap parse_safetensors(std::span<const std::uint8_t> bytes, const std::string& source,
                                   const char* function, Metadata* metadata) {
  auto fail = [&](auto&&... pieces) -> void {
    gmap::detail::raise<runtime_error>(function, source, ": ", pieces...);
  };
  if (bytes.size() < 8)
    fail("truncated file: ", bytes.size(),
         " bytes, but a safetensors file starts with an 8-byte header length");
  const std::uint64_t n = st_load_le(bytes.data(), 8);
  if (n > bytes.size() - 8)
    fail("truncated file: the header length is ", n, " bytes but only ", bytes.size() - 8,
         " bytes follow the length field");
  if (n > max_header_bytes)
    fail("header length ", n, " exceeds the limit of ", max_header_bytes, " bytes");
  const std::string_view text(reinterpret_cast<const char*>(bytes.data() + 8), std::size_t(n));
  if (text.empty() || text.front() != '{')
    fail("bad JSON header: it must be a JSON object starting with '{'");
  gmap::detail::json::Value root;
  try {
    root = gmap::detail::json::parse(text);
  } catch (const gmap::detail::json::parse_error& e) {
    fail("bad JSON header: ", e.what());
  }
  if (!root.is_object()) fail("bad JSON header: the header is not a JSON object");

  const std::span<const std::uint8_t> buffer = bytes.subspan(8 + std::size_t(n));
  std::vector<HeaderEntry> entries;
  bool seen_metadata = false;
  Metadata meta;
  for (const auto& [name, v] : root.object) {
    if (name == "__metadata__") {
      if (seen_metadata) fail("duplicate \"__metadata__\" entry");
      seen_metadata = true;
      if (!v.is_object()) fail("\"__metadata__\" must be an object of strings");
      for (const auto& [key, s] : v.object) {
        if (!s.is_string()) fail("\"__metadata__\" entry '", key, "' is not a string");
        if (!meta.emplace(key, s.text).second) fail("duplicate \"__metadata__\" key '", key, "'");
      }
      continue;
    }
    if (!v.is_object()) fail("tensor '", name, "': its entry is not a JSON object");
    const gmap::detail::json::Value* dt = v.find("dtype");
    const gmap::detail::json::Value* shape = v.find("shape");
    const gmap::detail::json::Value* offsets = v.find("data_offsets");
    if (!dt || !dt->is_string()) fail("tensor '", name, "': missing or non-string \"dtype\"");
    if (!shape || !shape->is_array()) fail("tensor '", name, "': missing or non-array \"shape\"");
    if (!offsets || !offsets->is_array() || offsets->array.size() != 2)
      fail("tensor '", name, "': \"data_offsets\" must be an array [begin, end]");
    HeaderEntry e;
    e.name = name;
    const auto dtype = dtype_from_name(dt->text);
    if (!dtype)
      fail("tensor '", name, "': unknown dtype '", dt->text,
           "'; supported: F16, BF16, F32, F64, I64, I32, U8, BOOL");
    e.dtype = *dtype;
    std::uint64_t numel = 1;
    for (const auto& d : shape->array) {
      std::uint64_t dim;
      if (!d.as_u64(dim) || dim > std::uint64_t(std::numeric_limits<std::int64_t>::max()))
        fail("tensor '", name, "': shape entries must be non-negative integers");
      if (__builtin_mul_overflow(numel, dim, &numel))
        fail("tensor '", name, "': the shape's element count overflows 64 bits");
      e.shape.push_back(std::int64_t(dim));
    }
    if (!offsets->array[0].as_u64(e.begin) || !offsets->array[1].as_u64(e.end))
      fail("tensor '", name, "': data_offsets must be non-negative integers");
    if (e.begin > e.end)
      fail("tensor '", name, "': data_offsets [", e.begin, ", ", e.end, "] end before they begin");
    if (e.end > buffer.size())
      fail("tensor '", name, "': data_offsets [", e.begin, ", ", e.end,
           "] are out of range of the ", buffer.size(), "-byte data buffer (truncated file?)");
    std::uint64_t nbytes;
    if (__builtin_mul_overflow(numel, std::uint64_t(dtype_size(e.dtype)), &nbytes) ||
        nbytes != e.end - e.begin)
      fail("tensor '", name, "': size mismatch: shape × ", dtype_name(e.dtype), " needs ", numel,
           " × ", dtype_size(e.dtype), " bytes but data_offsets span ", e.end - e.begin);
    entries.push_back(std::move(e));
  }
  // Names: reject duplicates (the JSON object keeps them in order for exactly this check).
  {
    std::vector<const std::string*> names;
    for (const auto& e : entries) names.push_back(&e.name);
    std::sort(names.begin(), names.end(), [](auto* a, auto* b) { return *a < *b; });
    for (std::size_t k = 1; k < names.size(); ++k)
      if (*names[k] == *names[k - 1]) fail("duplicate tensor name '", *names[k], "'");
  }
  // Offsets: sorted by (begin, end), each tensor must start where the previous one ended.
  std::vector<const HeaderEntry*> order;
  for (const auto& e : entries) order.push_back(&e);
  std::sort(order.begin(), order.end(), [](auto* a, auto* b) {
    return a->begin != b->begin ? a->begin < b->begin : a->end < b->end;
  });
  std::uint64_t cursor = 0;
  const HeaderEntry* previous = nullptr;
  for (const HeaderEntry* e : order) {
    if (e->begin < cursor)
      fail("tensors '", previous->name, "' and '", e->name, "' have overlapping data_offsets");
    if (e->begin > cursor)
      fail("tensor '", e->name, "': data_offsets begin at ", e->begin, " but the previous tensor",
           previous ? " '" + previous->name + "'" : std::string(), " ends at ", cursor,
           " (the buffer must have no holes)");
    cursor = e->end;
    previous = e;
  }
  if (cursor != buffer.size())
    fail("the tensors cover ", cursor, " bytes of the data buffer but it holds ", buffer.size(),
         " (trailing bytes or missing tensors)");

  TensorMap map;
  for (auto& e : entries) {
    Tensor t;
    t.dtype = e.dtype;
    t.shape = std::move(e.shape);
    const std::size_t size = dtype_size(e.dtype);
    const std::size_t count = std::size_t((e.end - e.begin) / size);
    t.values.resize(count);
    const std::uint8_t* p = buffer.data() + e.begin;
    for (std::size_t k = 0; k < count; ++k) t.values[k] = decode_element(p + k * size, e.dtype);
    map.emplace(std::move(e.name), std::move(t));
  }
  if (metadata) *metadata = std::move(meta);
  return map;
}

}  // namespace detail

/// Parses a safetensors file held in memory (what read_safetensors does after reading the file;
/// the entry point the fuzzer drives).
/// @param[in]  bytes     the whole file
/// @param[out] metadata  if not null, receives the `__metadata__` entries (empty if none)
/// @param[in]  source    name used in error messages
/// @return every tensor by name, values converted exactly to double (I64 beyond 2^53 rounds)
/// @throws gmap::runtime_error "[gmap] parse_safetensors: <source>: <problem>" for a truncated
///   buffer, a header length beyond the buffer, bad JSON (or invalid UTF-8), a missing field,
///   an unknown dtype, a shape × dtype size that differs from data_offsets, offsets that are out
///   of range, overlap or leave holes, trailing bytes, or duplicate names.
inline TensorMap parse_safetensors(std::span<const std::uint8_t> bytes,
                                   Metadata* metadata = nullptr,
                                   const std::string& source = "<memory>") {
  return detail::parse_safetensors(bytes, source, "parse_safetensors", metadata);
}

/// Serializes tensors (and optional metadata) to safetensors bytes: the header lists tensors in
/// name order with contiguous offsets and is padded with spaces to a multiple of 8 bytes, each
/// tensor is written in its own `dtype` (floats rounded to nearest even; F16/BF16 overflow to
/// ±inf as in PyTorch).
/// @throws gmap::invalid_argument if a tensor's value count differs from prod(shape), a
///   dimension is negative, a name is "__metadata__" or not UTF-8, or a value does not
///   fit an integer dtype (fractional, out of range, not 0/1 for BOOL).
inline std::vector<std::uint8_t> serialize_safetensors(
    const TensorMap& map, const Metadata& metadata = {},
    const char* function = "serialize_safetensors") {
  auto bad = [&](auto&&... pieces) -> void {
    gmap::detail::raise<invalid_argument>(function, pieces...);
  };
  std::string header = "{";
  bool first = true;
  if (!metadata.empty()) {
    header += "\"__metadata__\":{";
    for (const auto& [k, v] : metadata) {
      if (!gmap::detail::json::valid_utf8(k) || !gmap::detail::json::valid_utf8(v))
        bad("metadata entry '", k, "' is not valid UTF-8; encode it as UTF-8");
      if (!first) header += ',';
      first = false;
      header += gmap::detail::json::quote(k) + ":" + gmap::detail::json::quote(v);
    }
    header += "}";
    first = false;
  }
  std::uint64_t offset = 0;
  for (const auto& [name, t] : map) {
    if (name == "__metadata__" || !gmap::detail::json::valid_utf8(name))
      bad("invalid tensor name '", name, "'; names must be UTF-8 and not __metadata__");
    std::int64_t numel = 1;
    for (auto d : t.shape) {
      if (d < 0) bad("tensor '", name, "' has a negative dimension ", d);
      if (__builtin_mul_overflow(numel, d, &numel)) bad("tensor '", name, "': shape overflows");
    }
    if (std::uint64_t(numel) != t.values.size())
      bad("tensor '", name, "' holds ", t.values.size(), " values but its shape needs ", numel,
          "; fix shape or values");
    const std::uint64_t end = offset + std::uint64_t(numel) * dtype_size(t.dtype);
    if (!first) header += ',';
    first = false;
    header +=
        gmap::detail::json::quote(name) + ":{\"dtype\":\"" + dtype_name(t.dtype) + "\",\"shape\":[";
    for (std::size_t k = 0; k < t.shape.size(); ++k) {
      if (k) header += ',';
      header += std::to_string(t.shape[k]);
    }
    header += "],\"data_offsets\":[" + std::to_string(offset) + "," + std::to_string(end) + "]}";
    offset = end;
  }
  header += "}";
  while (header.size() % 8 != 0) header += ' ';  // keeps the data buffer 8-byte aligned
  std::vector<std::uint8_t> out(8 + header.size() + std::size_t(offset));
  detail::st_store_le(out.data(), header.size(), 8);
  std::memcpy(out.data() + 8, header.data(), header.size());
  std::uint8_t* p = out.data() + 8 + header.size();
  for (const auto& [name, t] : map) {
    const std::size_t size = dtype_size(t.dtype);
    for (double v : t.values) {
      if (!detail::encode_element(p, t.dtype, v))
        bad("tensor '", name, "': value ", v, " cannot be stored as ", dtype_name(t.dtype),
            "; round it or choose a floating-point dtype");
      p += size;
    }
  }
  return out;
}

namespace detail {

/// Writes `bytes` to `path` through a temporary file in the same folder renamed on success, so
/// that readers never see a half-written file and a failed write leaves the old file intact.
inline void st_write_file_atomically(const std::filesystem::path& path,
                                     std::span<const std::uint8_t> bytes, const char* function) {
  static std::atomic<std::uint64_t> counter{0};
  const auto stamp = std::uint64_t(std::chrono::steady_clock::now().time_since_epoch().count());
  std::filesystem::path tmp = path;
  tmp += ".tmp-" + std::to_string(stamp) + "-" + std::to_string(counter.fetch_add(1));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      gmap::detail::raise<runtime_error>(function, path.string(),
                                         ": cannot create the temporary file '", tmp.string(),
                                         "'; check that the folder exists and is writable");
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    out.close();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      gmap::detail::raise<runtime_error>(function, path.string(),
                                         ": writing the temporary file failed (disk full?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    gmap::detail::raise<runtime_error>(function, path.string(), ": cannot rename '", tmp.string(),
                                       "' onto it: ", ec.message());
  }
}

/// Reads a whole file (gmap::detail::read_file: errors name `function` and the path).
inline std::vector<std::uint8_t> st_read_file(const std::filesystem::path& path,
                                              const char* function) {
  return gmap::detail::read_file<std::vector<std::uint8_t>>(path, function);
}

}  // namespace detail

/// Reads a safetensors file.
/// @param[in]  path      the file
/// @param[out] metadata  if not null, receives the header's `__metadata__` (empty if none)
/// @return every tensor by name; `Tensor::dtype` is the dtype on disk, values are converted
///   exactly to double (F16, BF16, F32, F64, I32, U8, BOOL; I64 beyond 2^53 rounds)
/// @throws gmap::runtime_error "[gmap] read_safetensors: <path>: <problem>" if the file cannot
///   be read or is malformed (see parse_safetensors for the list of problems).
inline TensorMap read_safetensors(const std::filesystem::path& path, Metadata* metadata = nullptr) {
  const std::vector<std::uint8_t> bytes = detail::st_read_file(path, "read_safetensors");
  return detail::parse_safetensors(bytes, path.string(), "read_safetensors", metadata);
}

/// Writes tensors to a safetensors file, each in its own `Tensor::dtype` (F32 by default; F64,
/// F16, BF16, I64, I32, U8, BOOL too), through a temporary file in the same folder that is
/// renamed onto `path` on success.
/// @param[in] path      destination (replaced if it exists)
/// @param[in] map       the tensors
/// @param[in] metadata  optional `__metadata__` strings
/// @throws gmap::invalid_argument for an inconsistent tensor (see serialize_safetensors);
///   gmap::runtime_error "[gmap] write_safetensors: <path>: <problem>" if writing fails.
inline void write_safetensors(const std::filesystem::path& path, const TensorMap& map,
                              const Metadata& metadata = {}) {
  const std::vector<std::uint8_t> bytes = serialize_safetensors(map, metadata, "write_safetensors");
  detail::st_write_file_atomically(path, bytes, "write_safetensors");
}

}  // namespace gmap::io
