// A small software rasterizer for the gmap tool's pictures (issue 20, §3): an RGB canvas with a
// depth buffer, z-tested point splats, overlay lines, discs, rectangles and text (Debian's
// stb_easy_font glyph quads), seen through a pinhole view. Pixel (u, v): u to the right, v down;
// pixel centres are integers, as in gmap::scene::PinholeCamera.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "gmap/core/error.hpp"

// Text needs stb (as the PNG writer does: without it the tool draws no picture at all).
#if defined(GMAP_HAS_STB)
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#endif
#include <stb_easy_font.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#endif

namespace gmap_tool {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

/// A pinhole view of the cloud's frame: x = T_view_cloud · p, pixel (fx·x/z + cx, fy·y/z + cy).
struct View {
  int width = 640, height = 480;
  double fx = 615, fy = 615, cx = 319.5, cy = 239.5;
  Eigen::Isometry3d T_view_cloud = Eigen::Isometry3d::Identity();

  /// The pixel (u, v) and depth z of p, or nothing when p is not in front of the view (z ≤ 1 mm).
  std::optional<Eigen::Vector3d> project(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d x = T_view_cloud * p;
    if (!(x.z() > 1e-3)) return std::nullopt;
    return Eigen::Vector3d(fx * x.x() / x.z() + cx, fy * x.y() / x.z() + cy, x.z());
  }
};

/// An RGB image with a depth buffer (for the cloud's splats; overlays ignore it).
class Canvas {
 public:
  Canvas(int width, int height, Rgb background)
      : w_(width),
        h_(height),
        rgb_(std::size_t(width) * std::size_t(height), background),
        z_(rgb_.size(), std::numeric_limits<float>::infinity()) {
    if (width < 1 || height < 1 || width > 16384 || height > 16384)
      gmap::detail::raise<gmap::invalid_argument>("Canvas", "size ", width, "×", height,
                                                  " outside 1..16384; pass a sane image size");
  }

  int width() const { return w_; }
  int height() const { return h_; }
  Rgb at(int u, int v) const { return rgb_[index(u, v)]; }
  /// Interleaved RGB bytes, row-major (what stbi_write_png takes).
  std::vector<std::uint8_t> bytes() const {
    std::vector<std::uint8_t> out(rgb_.size() * 3);
    for (std::size_t i = 0; i < rgb_.size(); ++i)
      out[3 * i] = rgb_[i].r, out[3 * i + 1] = rgb_[i].g, out[3 * i + 2] = rgb_[i].b;
    return out;
  }

  void set(int u, int v, Rgb c) {
    if (inside(u, v)) rgb_[index(u, v)] = c;
  }

  /// A disc of `radius` pixels at (u, v) drawn where it is nearer than what is there (z-test).
  void splat(double u, double v, double z, int radius, Rgb c) {
    const int u0 = int(std::lround(u)), v0 = int(std::lround(v));
    for (int dv = -radius; dv <= radius; ++dv)
      for (int du = -radius; du <= radius; ++du) {
        if (du * du + dv * dv > radius * radius + radius) continue;
        const int x = u0 + du, y = v0 + dv;
        if (!inside(x, y)) continue;
        const std::size_t i = index(x, y);
        if (float(z) < z_[i]) z_[i] = float(z), rgb_[i] = c;
      }
  }

  /// A filled disc (no z-test).
  void disc(double u, double v, double radius, Rgb c) {
    const int r = int(std::ceil(radius));
    for (int y = int(std::floor(v)) - r; y <= int(std::ceil(v)) + r; ++y)
      for (int x = int(std::floor(u)) - r; x <= int(std::ceil(u)) + r; ++x)
        if ((x - u) * (x - u) + (y - v) * (y - v) <= radius * radius) set(x, y, c);
  }

  /// A ring between radii r_in and r_out (no z-test).
  void ring(double u, double v, double r_in, double r_out, Rgb c) {
    const int r = int(std::ceil(r_out));
    for (int y = int(std::floor(v)) - r; y <= int(std::ceil(v)) + r; ++y)
      for (int x = int(std::floor(u)) - r; x <= int(std::ceil(u)) + r; ++x) {
        const double d2 = (x - u) * (x - u) + (y - v) * (y - v);
        if (d2 >= r_in * r_in && d2 <= r_out * r_out) set(x, y, c);
      }
  }

  /// A segment `thickness` pixels wide (no z-test); with dash > 0, dash pixels on, dash off.
  void line(double u0, double v0, double u1, double v1, double thickness, Rgb c, int dash = 0) {
    const double len = std::hypot(u1 - u0, v1 - v0);
    if (!std::isfinite(len)) return;
    // Clip to a generous box so that a point projected far away does not cost millions of steps.
    const double limit = 4.0 * (w_ + h_);
    if (std::abs(u0) > limit || std::abs(v0) > limit || std::abs(u1) > limit ||
        std::abs(v1) > limit) {
      if (!clip(u0, v0, u1, v1, -limit, limit)) return;
    }
    const int steps = std::max(1, int(std::ceil(std::hypot(u1 - u0, v1 - v0) * 2)));
    for (int k = 0; k <= steps; ++k) {
      const double t = double(k) / steps;
      if (dash > 0 && int(t * std::hypot(u1 - u0, v1 - v0) / dash) % 2 == 1) continue;
      disc(u0 + t * (u1 - u0), v0 + t * (v1 - v0), thickness / 2, c);
    }
  }

  /// A filled rectangle [u0, u1] × [v0, v1] (inclusive).
  void rect(int u0, int v0, int u1, int v1, Rgb c) {
    for (int y = std::max(0, v0); y <= std::min(h_ - 1, v1); ++y)
      for (int x = std::max(0, u0); x <= std::min(w_ - 1, u1); ++x) rgb_[index(x, y)] = c;
  }

  /// ASCII text with its top-left corner at (u, v), each glyph pixel `scale` pixels wide.
  void text(int u, int v, const std::string& s, Rgb c, int scale = 2) {
#if defined(GMAP_HAS_STB)
    std::vector<char> buf(s.begin(), s.end());
    buf.push_back('\0');
    std::vector<float> quads(buf.size() * 270 + 64);  // ~ 270 floats per glyph at most
    unsigned char colour[4] = {255, 255, 255, 255};
    const int n = stb_easy_font_print(0, 0, buf.data(), colour, quads.data(),
                                      int(quads.size() * sizeof(float)));
    for (int q = 0; q < n; ++q) {  // 4 vertices of 16 bytes (x, y, z, rgba) per quad
      const float* vx = quads.data() + 16 * q;
      const float x0 = vx[0], y0 = vx[1], x1 = vx[8], y1 = vx[9];
      rect(u + int(std::lround(x0 * scale)), v + int(std::lround(y0 * scale)),
           u + int(std::lround(x1 * scale)) - 1, v + int(std::lround(y1 * scale)) - 1, c);
    }
#else
    (void)u, (void)v, (void)s, (void)c, (void)scale;
#endif
  }

  /// Width in pixels of `s` drawn by text() at `scale`.
  static int text_width(const std::string& s, int scale = 2) {
#if defined(GMAP_HAS_STB)
    std::vector<char> buf(s.begin(), s.end());
    buf.push_back('\0');
    return stb_easy_font_width(buf.data()) * scale;
#else
    return int(s.size()) * 6 * scale;
#endif
  }
  static int text_height(int scale = 2) { return 7 * scale; }

 private:
  bool inside(int u, int v) const { return u >= 0 && v >= 0 && u < w_ && v < h_; }
  std::size_t index(int u, int v) const {
    return std::size_t(v) * std::size_t(w_) + std::size_t(u);
  }

  /// Liang–Barsky clipping of a segment to [lo, hi]²; false when nothing is left.
  static bool clip(double& u0, double& v0, double& u1, double& v1, double lo, double hi) {
    double t0 = 0, t1 = 1;
    const double du = u1 - u0, dv = v1 - v0;
    const double p[4] = {-du, du, -dv, dv}, q[4] = {u0 - lo, hi - u0, v0 - lo, hi - v0};
    for (int i = 0; i < 4; ++i) {
      if (p[i] == 0) {
        if (q[i] < 0) return false;
        continue;
      }
      const double t = q[i] / p[i];
      if (p[i] < 0)
        t0 = std::max(t0, t);
      else
        t1 = std::min(t1, t);
    }
    if (t0 > t1) return false;
    const double a = u0, b = v0;
    u0 = a + t0 * du, v0 = b + t0 * dv, u1 = a + t1 * du, v1 = b + t1 * dv;
    return true;
  }

  int w_, h_;
  std::vector<Rgb> rgb_;
  std::vector<float> z_;
};

/// Projects the 3-D segment p0–p1 and draws it; the part behind the view is cut off (near plane
/// z = 1 cm) so that a segment crossing the camera plane is still drawn correctly.
inline void draw_segment(Canvas& c, const View& view, Eigen::Vector3d p0, Eigen::Vector3d p1,
                         double thickness, Rgb colour, int dash = 0) {
  const double near = 1e-2;
  const double z0 = (view.T_view_cloud * p0).z(), z1 = (view.T_view_cloud * p1).z();
  if (z0 < near && z1 < near) return;
  if (z0 < near) p0 = p0 + (near - z0) / (z1 - z0) * (p1 - p0);
  if (z1 < near) p1 = p1 + (near - z1) / (z0 - z1) * (p0 - p1);
  const auto a = view.project(p0), b = view.project(p1);
  if (a && b) c.line(a->x(), a->y(), b->x(), b->y(), thickness, colour, dash);
}

}  // namespace gmap_tool
