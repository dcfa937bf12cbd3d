// Shared by the tests that need a PNG file: an encoder built from the PNG and zlib
// specifications alone (stored, i.e. uncompressed, deflate blocks; CRC-32; Adler-32), independent
// of stb and libpng, so a decoder's output can be checked against what was written.
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

namespace gmap::test {

inline void put_be32(std::string& s, std::uint32_t v) {
  for (int k = 3; k >= 0; --k) s += char((v >> (8 * k)) & 0xff);
}

inline std::uint32_t crc32(
    const std::string& bytes) {  // PNG's CRC (ISO 3309, reflected 0xEDB88320)
  std::uint32_t c = 0xffffffffu;
  for (unsigned char b : bytes) {
    c ^= b;
    for (int k = 0; k < 8; ++k) c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1u)));
  }
  return c ^ 0xffffffffu;
}

inline void chunk(std::string& png, const char* type, const std::string& data) {
  put_be32(png, std::uint32_t(data.size()));
  const std::string td = std::string(type, 4) + data;
  png += td;
  put_be32(png, crc32(td));
}

// A PNG of `bit_depth` (8 or 16) and `color_type` (0 gray, 2 RGB) with one byte-string row per
// scanline, compressed with stored (uncompressed) deflate blocks.
inline std::string make_png(int w, int h, int bit_depth, int color_type,
                            const std::vector<std::string>& rows) {
  std::string raw;
  for (const auto& r : rows) raw += '\0' + r;  // filter type 0 (None)
  std::string z = "\x78\x01";                  // zlib header: deflate, 32K window, check bits
  for (std::size_t i = 0; i < raw.size() || i == 0; i += 65535) {
    const std::size_t n = std::min<std::size_t>(65535, raw.size() - i);
    z += char(i + n >= raw.size() ? 1 : 0);  // BFINAL, BTYPE = 00 (stored)
    z += char(n & 0xff);
    z += char(n >> 8);
    z += char(~n & 0xff);
    z += char((~n >> 8) & 0xff);
    z += raw.substr(i, n);
    if (raw.empty()) break;
  }
  std::uint32_t a = 1, b = 0;  // Adler-32
  for (unsigned char c : raw) a = (a + c) % 65521, b = (b + a) % 65521;
  put_be32(z, (b << 16) | a);
  std::string png = "\x89PNG\r\n\x1a\n";
  std::string ihdr;
  put_be32(ihdr, std::uint32_t(w));
  put_be32(ihdr, std::uint32_t(h));
  ihdr += char(bit_depth);
  ihdr += char(color_type);
  ihdr += std::string(3, '\0');  // compression, filter, interlace
  chunk(png, "IHDR", ihdr);
  chunk(png, "IDAT", z);
  chunk(png, "IEND", "");
  return png;
}

inline std::string depth_png(int w, int h, const std::vector<std::uint16_t>& units) {
  std::vector<std::string> rows(static_cast<std::size_t>(h));
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) {
      const std::uint16_t d = units[std::size_t(v * w + u)];
      rows[std::size_t(v)] += char(d >> 8);  // PNG samples are big-endian
      rows[std::size_t(v)] += char(d & 0xff);
    }
  return make_png(w, h, 16, 0, rows);
}

}  // namespace gmap::test
