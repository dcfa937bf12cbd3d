/// @file
/// Depth images stored as 16-bit grayscale PNG (what librealsense's tools, ROS's depth_image_proc
/// and Open3D's recorders write: one unsigned depth unit per pixel, 0 = no measurement), decoded
/// with Debian's stb (libstb-dev): `gmap::io::parse_depth_png` / `read_depth_png`, and
/// `depth_metres`, the metric depths for a scene::DepthImage that scene::back_project turns into
/// a cloud; `encode_depth_png` / `write_depth_png` write one (stb's deflate, e.g. to hand a
/// rendered image to tools that expect a RealSense recording). Needs the gmap::stb CMake target
/// (GMAP_HAS_STB). Thread-safe except for the text of stb's failure reason, which stb keeps in a
/// global.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"

#if !defined(GMAP_HAS_STB)
#error "gmap/io/depth_png.hpp needs the gmap::stb target (Debian: apt-get install libstb-dev)"
#endif
#include <stb_image.h>

#include "gmap/io/npy.hpp"  // detail::write_file_atomic

// stb_image_write's deflate (exported by Debian's libstb; declared here so that this header
// does not pull in the writer's static functions).
extern "C" unsigned char* stbi_zlib_compress(unsigned char* data, int data_len, int* out_len,
                                             int quality);

namespace gmap::io {

/// A decoded depth PNG: raw depth units, row-major (index v·width + u).
struct DepthPng {
  int width = 0, height = 0;
  std::vector<std::uint16_t> raw;  ///< width · height depth units; 0 = no measurement
};

/// Decodes a 16-bit single-channel PNG held in memory.
/// @param[in] bytes  the PNG file's contents
/// @param[in] name   what the errors call it (the file's path)
/// @throws gmap::runtime_error "[gmap] read_depth_png: '<name>': …" if it is not a PNG, not
///         16-bit, has more than one channel, or does not decode
inline DepthPng parse_depth_png(std::string_view bytes, const std::string& name = "<memory>") {
  auto bad = [&](const std::string& what) {
    gmap::detail::raise<runtime_error>("read_depth_png", "'", name, "': ", what);
  };
  static constexpr unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (bytes.size() < 8 || std::memcmp(bytes.data(), signature, 8) != 0)
    bad("is not a PNG file (no PNG signature); save the depth image as a 16-bit grayscale PNG");
  if (bytes.size() > std::size_t(1) << 30) bad("is larger than 1 GiB");
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int len = int(bytes.size());
  int w = 0, h = 0, channels = 0;
  if (!stbi_info_from_memory(data, len, &w, &h, &channels))
    bad(std::string("cannot be read (stb: ") + stbi_failure_reason() + ")");
  if (!stbi_is_16_bit_from_memory(data, len))
    bad("is an 8-bit image; a depth PNG holds 16-bit depth units (is this the colour image?)");
  if (channels != 1)
    bad("has " + std::to_string(channels) + " channels; a depth PNG has one (16-bit grayscale)");
  std::unique_ptr<stbi_us, void (*)(void*)> pixels(
      stbi_load_16_from_memory(data, len, &w, &h, &channels, 1), stbi_image_free);
  if (!pixels) bad(std::string("does not decode (stb: ") + stbi_failure_reason() + ")");
  DepthPng d;
  d.width = w;
  d.height = h;
  d.raw.assign(pixels.get(), pixels.get() + std::size_t(w) * std::size_t(h));
  return d;
}

/// Reads a 16-bit depth PNG file (see parse_depth_png).
/// @throws gmap::runtime_error naming the file if it cannot be read or decoded
inline DepthPng read_depth_png(const std::filesystem::path& path) {
  return parse_depth_png(gmap::detail::read_file(path, "read_depth_png"), path.string());
}

/// Metric depths, raw · scale, row-major; 0 stays 0 (no measurement). Ready for
/// `scene::DepthImage::depth` (resize the image to width × height first).
/// @param[in] png    the decoded image
/// @param[in] scale  metres per depth unit (CameraIntrinsics::depth_scale), > 0 and finite
/// @throws gmap::invalid_argument if scale is not positive and finite
namespace detail {

inline void png_be32(std::string& s, std::uint32_t v) {
  for (int k = 3; k >= 0; --k) s += char((v >> (8 * k)) & 0xff);
}

/// A PNG chunk: length, type, data, CRC-32 (ISO 3309, polynomial 0xEDB88320) of type + data.
inline void png_chunk(std::string& png, const char* type, const std::string& data) {
  png_be32(png, std::uint32_t(data.size()));
  const std::string body = std::string(type, 4) + data;
  std::uint32_t crc = 0xffffffffu;
  for (unsigned char c : body) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  png += body;
  png_be32(png, ~crc);
}

}  // namespace detail

/// Encodes a depth image as a 16-bit grayscale PNG (big-endian samples, filter 0, deflate).
/// @throws gmap::invalid_argument if the size is not positive (at most 16384 a side) or raw
///         does not hold width · height values
inline std::string encode_depth_png(const DepthPng& png) {
  constexpr const char* fn = "encode_depth_png";
  if (png.width < 1 || png.height < 1 || png.width > 16384 || png.height > 16384)
    gmap::detail::raise<invalid_argument>(fn, "image size ", png.width, "×", png.height,
                                          " is outside 1..16384; pass the image's size");
  if (png.raw.size() != std::size_t(png.width) * std::size_t(png.height))
    gmap::detail::raise<invalid_argument>(fn, "raw holds ", png.raw.size(), " values for a ",
                                          png.width, "×", png.height,
                                          " image; pass width · height depth units");
  std::string rows;
  rows.reserve(std::size_t(png.height) * (2 * std::size_t(png.width) + 1));
  for (int v = 0; v < png.height; ++v) {
    rows += '\0';  // filter type 0
    for (int u = 0; u < png.width; ++u) {
      const std::uint16_t d = png.raw[std::size_t(v) * std::size_t(png.width) + std::size_t(u)];
      rows += char(d >> 8), rows += char(d & 0xff);
    }
  }
  int n = 0;
  unsigned char* z =
      stbi_zlib_compress(reinterpret_cast<unsigned char*>(rows.data()), int(rows.size()), &n, 8);
  if (!z) gmap::detail::raise<runtime_error>(fn, "deflate failed (out of memory?)");
  const std::string idat(reinterpret_cast<const char*>(z), std::size_t(n));
  std::free(z);
  std::string out = "\x89PNG\r\n\x1a\n", ihdr;
  detail::png_be32(ihdr, std::uint32_t(png.width));
  detail::png_be32(ihdr, std::uint32_t(png.height));
  ihdr += char(16), ihdr += char(0), ihdr += std::string(3, '\0');  // 16-bit gray, no interlace
  detail::png_chunk(out, "IHDR", ihdr);
  detail::png_chunk(out, "IDAT", idat);
  detail::png_chunk(out, "IEND", "");
  return out;
}

/// Writes encode_depth_png(png) to `path` atomically (a temporary, then renamed: a failed write
/// leaves the previous file).
/// @throws gmap::invalid_argument as encode_depth_png; gmap::runtime_error naming the file when
///         it cannot be written
inline void write_depth_png(const std::filesystem::path& path, const DepthPng& png) {
  detail::write_file_atomic(path, encode_depth_png(png), "write_depth_png");
}

inline std::vector<float> depth_metres(const DepthPng& png, double scale) {
  if (!(scale > 0) || !(scale < 1e3))
    gmap::detail::raise<invalid_argument>("depth_metres", "depth scale ", scale,
                                          " is not in (0, 1000) metres per unit; RealSense's is "
                                          "0.001 (millimetres)");
  std::vector<float> z(png.raw.size());
  for (std::size_t i = 0; i < z.size(); ++i) z[i] = float(double(png.raw[i]) * scale);
  return z;
}

}  // namespace gmap::io
