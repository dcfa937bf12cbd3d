/// @file
/// gmap-train's unlabelled shapes for pre-training (`gmap-train pretrain --shapes DIR`): every
/// .obj / .off mesh, ModelNet .txt point file and GMAP-layout sample (point_cloud.npy) under a
/// folder, read once, then sampled into normalized clouds whose points are a pure function of
/// (seed, step, shape), so a resumed run sees what an uninterrupted one would.
#pragma once

#include <Eigen/Geometry>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "data_loader.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/geometry/normalize.hpp"
#include "gmap/io/npy.hpp"
#include "gmap/scene/obj_loader.hpp"

namespace gmap_train {

/// One shape: a triangle mesh (sampled by area) or a point set (sub-sampled).
struct Shape {
  std::filesystem::path path;
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> V;  ///< vertices or points
  Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> F;     ///< triangles; empty for points
  std::vector<double> cumulative_area;                          ///< F.rows() running sums
};

namespace detail_shapes {

inline bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == ','; }

/// Numbers of one line (blank- or comma-separated); false if a token is not a finite number.
inline bool parse_numbers(std::string_view line, std::vector<double>& out) {
  out.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_blank(line[i])) ++i;
    std::size_t e = i;
    while (e < line.size() && !is_blank(line[e])) ++e;
    if (e > i) {
      const char* b = line.data() + i;
      if (*b == '+') ++b;
      double x = 0;
      const auto r = std::from_chars(b, line.data() + e, x);
      if (r.ec != std::errc() || r.ptr != line.data() + e || !std::isfinite(x)) return false;
      out.push_back(x);
    }
    i = e;
  }
  return true;
}

inline std::string read_file(const std::filesystem::path& p) {
  return gmap::detail::read_file(p, "read_shape");  // folders and read errors refused by name
}

/// Lines without comments ('#') and blank lines.
inline std::vector<std::string_view> content_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) eol = text.size();
    std::string_view line = text.substr(pos, eol - pos);
    pos = eol + 1;
    if (const auto h = line.find('#'); h != std::string_view::npos) line = line.substr(0, h);
    std::size_t b = 0;
    while (b < line.size() && is_blank(line[b])) ++b;
    line = line.substr(b);
    while (!line.empty() && is_blank(line.back())) line.remove_suffix(1);
    if (!line.empty()) lines.push_back(line);
  }
  return lines;
}

/// OFF: `OFF` on its own line or merged with the counts (`OFF3514 3546 0`), then V vertex lines
/// and F polygon lines `n i₁ … iₙ` (fan-triangulated).
inline void read_off(const std::filesystem::path& p, Shape& s) {
  const std::string text = read_file(p);
  const auto lines = content_lines(text);
  auto fail = [&](const std::string& what) {
    gmap::detail::raise<gmap::runtime_error>("read_shape", p.string(), ": ", what,
                                             "; expected an OFF mesh");
  };
  if (lines.empty() || lines[0].substr(0, 3) != "OFF") fail("no OFF header");
  std::vector<double> nums;
  std::size_t next = 1;
  std::string_view counts = lines[0].substr(3);
  if (!parse_numbers(counts, nums)) fail("bad header '" + std::string(lines[0]) + "'");
  if (nums.empty()) {
    if (lines.size() < 2 || !parse_numbers(lines[1], nums)) fail("no vertex/face counts");
    next = 2;
  }
  if (nums.size() < 2 || nums[0] < 1 || nums[1] < 1) fail("bad vertex/face counts");
  const auto nv = std::size_t(nums[0]), nf = std::size_t(nums[1]);
  if (lines.size() < next + nv + nf) fail("fewer lines than the header's counts");
  s.V.resize(Eigen::Index(nv), 3);
  for (std::size_t i = 0; i < nv; ++i) {
    if (!parse_numbers(lines[next + i], nums) || nums.size() < 3)
      fail("vertex line " + std::to_string(i + 1) + " is not 3 numbers");
    for (int c = 0; c < 3; ++c) s.V(Eigen::Index(i), c) = nums[std::size_t(c)];
  }
  std::vector<int> tri;
  for (std::size_t f = 0; f < nf; ++f) {
    if (!parse_numbers(lines[next + nv + f], nums) || nums.empty() || nums[0] < 3 ||
        nums.size() < 1 + std::size_t(nums[0]))
      fail("face line " + std::to_string(f + 1) + " is not 'n i1 ... in' with n >= 3");
    const auto n = std::size_t(nums[0]);
    for (std::size_t k = 1; k <= n; ++k)
      if (nums[k] < 0 || nums[k] >= double(nv) || nums[k] != std::floor(nums[k]))
        fail("face " + std::to_string(f + 1) + " has a vertex index out of range");
    for (std::size_t k = 2; k < n; ++k)
      for (std::size_t t : {std::size_t(1), k, k + 1}) tri.push_back(int(nums[t]));
  }
  s.F = Eigen::Map<const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      tri.data(), Eigen::Index(tri.size() / 3), 3);
}

/// ModelNet points: one point per line, `x,y,z[,nx,ny,nz]` (commas or blanks).
inline void read_points_txt(const std::filesystem::path& p, Shape& s) {
  const std::string text = read_file(p);
  const auto lines = content_lines(text);
  std::vector<double> nums, xyz;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (!parse_numbers(lines[i], nums) || nums.size() < 3)
      gmap::detail::raise<gmap::runtime_error>(
          "read_shape", p.string(), ":", i + 1,
          ": not 'x,y,z[,nx,ny,nz]'; a .txt under --shapes must be a point file");
    xyz.insert(xyz.end(), nums.begin(), nums.begin() + 3);
  }
  s.V = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(
      xyz.data(), Eigen::Index(xyz.size() / 3), 3);
}

}  // namespace detail_shapes

/// Reads one shape file (.obj, .off, .txt points, .npy points).
/// @throws gmap::runtime_error naming the file for a parse error, an empty shape or a mesh of
///         zero area
inline Shape read_shape(const std::filesystem::path& p) {
  Shape s;
  s.path = p;
  const std::string ext = p.extension().string();
  if (ext == ".obj") {
    auto m = gmap::scene::load_obj<double>(p.string());
    s.V = m.V;
    s.F = m.F;
  } else if (ext == ".off") {
    detail_shapes::read_off(p, s);
  } else if (ext == ".txt") {
    detail_shapes::read_points_txt(p, s);
  } else if (ext == ".npy") {
    s.V = gmap::io::read_npy_matrix<double>(p, 3);
  } else {
    gmap::detail::raise<gmap::runtime_error>("read_shape", p.string(),
                                             ": not a .obj, .off, .txt or .npy shape");
  }
  if (s.V.rows() < 1 || !s.V.allFinite())
    gmap::detail::raise<gmap::runtime_error>("read_shape", p.string(),
                                             " has no points or non-finite coordinates");
  if (s.F.rows() > 0) {
    // Triangle areas for area-weighted sampling (Osada et al. 2002).
    s.cumulative_area.resize(std::size_t(s.F.rows()));
    double total = 0;
    for (Eigen::Index t = 0; t < s.F.rows(); ++t) {
      const Eigen::Vector3d a = s.V.row(s.F(t, 0)), b = s.V.row(s.F(t, 1)), c = s.V.row(s.F(t, 2));
      total += 0.5 * (b - a).cross(c - a).norm();
      s.cumulative_area[std::size_t(t)] = total;
    }
    if (!(total > 0) || !std::isfinite(total))
      gmap::detail::raise<gmap::runtime_error>("read_shape", p.string(),
                                               ": the mesh has zero surface area");
  }
  return s;
}

/// The shape files under each folder, recursively, sorted by path:
/// - a GMAP dataset (a folder with train.txt, val.txt or test.txt, written by gmap-data): the
///   point_cloud.npy of the samples of its train split (`DIR@SPLIT` for another, as
///   gmap-train seg); labels are not read;
/// - otherwise every .obj, .off and .txt file; a folder holding point_cloud.npy is a sample
///   (only that file is read).
/// @throws gmap::runtime_error for a missing folder or one without shapes
inline std::vector<std::filesystem::path> list_shape_files(const std::vector<std::string>& dirs) {
  namespace fs = std::filesystem;
  std::vector<fs::path> out;
  for (const auto& entry : dirs) {
    const auto at = entry.rfind('@');
    const fs::path dir(at == std::string::npos ? entry : entry.substr(0, at));
    if (!fs::is_directory(dir))
      gmap::detail::raise<gmap::runtime_error>("list_shape_files", dir.string(),
                                               " is not a folder; pass --shapes DIR");
    const std::size_t before = out.size();
    auto is_dataset = [](const fs::path& d) {
      for (const char* s : {"train.txt", "val.txt", "test.txt"})
        if (fs::exists(d / s)) return true;
      return false;
    };
    if (is_dataset(dir)) {
      for (const auto& sample : list_samples({entry}, "train"))
        out.push_back(sample / "point_cloud.npy");
    } else {
      std::vector<fs::path> found;
      for (auto it = fs::recursive_directory_iterator(dir);
           it != fs::recursive_directory_iterator(); ++it) {
        const fs::path& p = it->path();
        if (it->is_directory()) {
          if (fs::exists(p / "point_cloud.npy")) {
            found.push_back(p / "point_cloud.npy");
            it.disable_recursion_pending();
          } else if (is_dataset(p)) {
            for (const auto& sample : list_samples({p.string()}, "train"))
              found.push_back(sample / "point_cloud.npy");
            it.disable_recursion_pending();
          }
          continue;
        }
        const std::string ext = p.extension().string();
        if (ext == ".obj" || ext == ".off" || ext == ".txt") found.push_back(p);
      }
      std::sort(found.begin(), found.end());
      out.insert(out.end(), found.begin(), found.end());
    }
    if (out.size() == before)
      gmap::detail::raise<gmap::runtime_error>("list_shape_files", dir.string(),
                                               " holds no .obj, .off, .txt or point_cloud.npy "
                                               "shapes");
  }
  return out;
}

/// Draws `points` points of a shape: uniformly by area on a mesh (p = (1 − √r₁)a + √r₁(1 − r₂)b
/// + √r₁r₂c, Osada et al. 2002), without replacement from a point set (with replacement past
/// its size); with `augment`, a random rotation about y and a per-axis scale in [2/3, 3/2]
/// (Point-MAE's ScaleAndTranslate); then centred and scaled to the unit sphere (gmap::normalize).
/// @return points × 3, normalized
inline Mf sample_shape(const Shape& s, Eigen::Index points, bool augment, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> P(points, 3);
  if (s.F.rows() > 0) {
    const double total = s.cumulative_area.back();
    for (Eigen::Index i = 0; i < points; ++i) {
      const double r = u(rng) * total;
      auto t = std::size_t(std::upper_bound(s.cumulative_area.begin(), s.cumulative_area.end(), r) -
                           s.cumulative_area.begin());
      t = std::min(t, s.cumulative_area.size() - 1);
      const double r1 = std::sqrt(u(rng)), r2 = u(rng);
      const auto f = s.F.row(Eigen::Index(t));
      P.row(i) = (1 - r1) * s.V.row(f(0)) + r1 * (1 - r2) * s.V.row(f(1)) + r1 * r2 * s.V.row(f(2));
    }
  } else {
    const Eigen::Index n = s.V.rows();
    std::vector<Eigen::Index> idx(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) idx[std::size_t(i)] = i;
    for (Eigen::Index i = 0; i < points; ++i) {
      Eigen::Index pick;
      if (i < n) {  // partial Fisher–Yates
        const auto j = i + Eigen::Index(u(rng) * double(n - i)) % (n - i);
        std::swap(idx[std::size_t(i)], idx[std::size_t(j)]);
        pick = idx[std::size_t(i)];
      } else {
        pick = Eigen::Index(u(rng) * double(n)) % n;
      }
      P.row(i) = s.V.row(pick);
    }
  }
  if (augment) {
    const double a = (2 * u(rng) - 1) * 3.14159265358979323846;
    Eigen::Vector3d sc;
    for (int k = 0; k < 3; ++k) sc[k] = 2.0 / 3.0 + u(rng) * (1.5 - 2.0 / 3.0);
    const Eigen::Matrix3d A =
        sc.asDiagonal() * Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
    P = P * A.transpose();
  }
  return gmap::normalize(P.cast<float>().eval()).points;
}

/// A 64-bit seed mixed from (seed, a, b) (splitmix64's finaliser), for per-step RNGs.
inline std::uint64_t shape_seed(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  std::uint64_t x = seed * 0x9E3779B97F4A7C15ull ^
                    (a + 0x632BE59BD9B4E019ull) * 0xBF58476D1CE4E5B9ull ^
                    (b * 0xD6E8FEB86659FD93ull);
  x ^= x >> 31;
  x *= 0x94D049BB133111EBull;
  return x ^ (x >> 29);
}

/// Every shape read once, then batches for steps [start, ∞): step t, slot b takes the shape at
/// position t·B + b of an endless sequence of epochs (each a shuffle seeded by (seed, epoch)),
/// and shape i's points at step t come from an RNG seeded by (seed, t, i).
class ShapeSet {
 public:
  /// @throws gmap::runtime_error from list_shape_files and read_shape (naming the file)
  ShapeSet(const std::vector<std::string>& dirs, Eigen::Index batch, Eigen::Index points,
           bool augment, std::uint64_t seed)
      : batch_(batch), points_(points), augment_(augment), seed_(seed) {
    for (const auto& f : list_shape_files(dirs)) shapes_.push_back(read_shape(f));
  }
  std::size_t size() const { return shapes_.size(); }
  const Shape& shape(std::size_t i) const { return shapes_.at(i); }
  /// The shape index of stream position i.
  std::size_t shape_at(std::int64_t i) const {
    const auto n = std::int64_t(shapes_.size());
    std::vector<std::size_t> order(shapes_.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::mt19937_64 rng(shape_seed(seed_, std::uint64_t(i / n), 3));
    std::shuffle(order.begin(), order.end(), rng);
    return order[std::size_t(i % n)];
  }
  /// The points of shape `i` at step `t` (a function of seed, t and i).
  Mf cloud(std::int64_t t, std::size_t i) const {
    std::mt19937_64 rng(shape_seed(seed_, std::uint64_t(t), 4 + i));
    return sample_shape(shapes_.at(i), points_, augment_, rng);
  }
  /// Step t's B clouds (shape indices in `which` if given).
  std::vector<Mf> batch(std::int64_t t, std::vector<std::size_t>* which = nullptr) const {
    std::vector<Mf> out;
    if (which) which->clear();
    for (Eigen::Index b = 0; b < batch_; ++b) {
      const std::size_t i = shape_at(t * batch_ + b);
      if (which) which->push_back(i);
      out.push_back(cloud(t, i));
    }
    return out;
  }

 private:
  std::vector<Shape> shapes_;
  Eigen::Index batch_, points_;
  bool augment_;
  std::uint64_t seed_;
};

}  // namespace gmap_train
