// Example 05: the front end of GMAP's MSFE/PFE on one cloud, with timings: normalize (eq. 1), patch
// at the paper's three scales (eq. 2), propagate features from the centres back to every point
// (PointNet++), print a summary with timings, and write the patch centres, coloured by scale, to
// out/patch_centers.ply.
//
// Usage: 05_multi_scale_patching [--input cloud.ply] [--points N] [--out DIR] [--seed S]
//   no --input: data/sample/*.ply if shipped, else a synthetic cabinet-like cloud of N points.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "gmap/geometry.hpp"
#include "gmap/io/ply.hpp"

namespace {

using Cloud = gmap::RowMatrix<float>;

/// A cabinet: the faces of a 0.8 × 0.6 × 1.6 box, two shelves and a door ajar, as a scan sees.
Cloud cabinet(Eigen::Index n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::uniform_int_distribution<int> part(0, 8);
  const float hx = 0.4f, hy = 0.3f, hz = 0.8f;
  Cloud P(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int f = part(rng);
    float x = u(rng) * hx, y = u(rng) * hy, z = u(rng) * hz;
    switch (f) {
      case 0:
        x = -hx;
        break;
      case 1:
        x = hx;
        break;
      case 2:
        y = -hy;
        break;  // back
      case 3:
        z = -hz;
        break;
      case 4:
        z = hz;
        break;
      case 5:
        z = -0.27f;
        break;  // shelves
      case 6:
        z = 0.27f;
        break;
      default: {  // the door, hinged at x = -hx, y = +hy, opened by 30°
        const float t = (u(rng) + 1.f) * hx, a = 0.5236f;
        x = -hx + t * std::cos(a);
        y = hy + t * std::sin(a);
      }
    }
    P.row(i) << x, y, z;
  }
  return P;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  try {
    std::string input, out_dir = "out";
    Eigen::Index n_points = 8192;
    unsigned seed = 1;
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) throw std::runtime_error("missing value after " + a);
        return argv[++i];
      };
      if (a == "--input")
        input = value();
      else if (a == "--points")
        n_points = std::stol(value());
      else if (a == "--out")
        out_dir = value();
      else if (a == "--seed")
        seed = unsigned(std::stoul(value()));
      else if (a == "--help" || a == "-h") {
        std::printf("usage: gmap-demo [--input cloud.ply] [--points N] [--out DIR] [--seed S]\n");
        return 0;
      } else {
        throw std::runtime_error("unknown argument " + a + " (try --help)");
      }
    }
    if (input.empty()) {
      const std::filesystem::path sample = std::filesystem::path(GMAP_SOURCE_DIR) / "data/sample";
      if (std::filesystem::is_directory(sample))
        for (const auto& e : std::filesystem::directory_iterator(sample))
          if (e.path().extension() == ".ply" && n_points == 8192) {
            input = e.path().string();
            break;
          }
    }

    Cloud X;
    std::string source;
    auto t0 = std::chrono::steady_clock::now();
    if (!input.empty()) {
      X = gmap::io::read_ply<float>(input).points;
      source = input;
    } else {
      X = cabinet(n_points, seed);
      source = "synthetic cabinet (seed " + std::to_string(seed) + ")";
    }
    const double t_load = ms_since(t0);
    std::printf("gmap-demo: %ld points from %s\n", long(X.rows()), source.c_str());

    // The paper's scales, shrunk proportionally when the cloud is small.
    std::vector<gmap::PatchScale> scales{{512, 32}, {256, 8}, {64, 8}};
    if (X.rows() < 512) {
      scales = {{std::max<Eigen::Index>(1, X.rows() / 2), std::min<Eigen::Index>(32, X.rows())}};
      std::printf("  (small cloud: using one scale of %ld centres)\n", long(scales[0].centers));
    }

    t0 = std::chrono::steady_clock::now();
    auto norm = gmap::normalize(X);
    const double t_norm = ms_since(t0);

    gmap::MultiScalePatches<float> ms;
    gmap::PatchWorkspace<float> ws;
    // Each kernel runs twice: the first call allocates its workspace and touches fresh pages,
    // the second is the steady state (no allocation) that a streaming pipeline sees.
    t0 = std::chrono::steady_clock::now();
    gmap::multi_scale_patches(norm.points, scales, ms, ws);
    const double t_patch_first = ms_since(t0);
    t0 = std::chrono::steady_clock::now();
    gmap::multi_scale_patches(norm.points, scales, ms, ws);
    const double t_patch = ms_since(t0);

    // Random 384-channel "tokens" on the first-scale centres, propagated back to every point.
    Cloud tokens = Cloud::Random(ms.scales[0].centers.rows(), 384);
    gmap::FeaturePropagationWorkspace<float> fws;
    Cloud F;
    t0 = std::chrono::steady_clock::now();
    gmap::feature_propagation(norm.points, ms.scales[0].centers, tokens, F, 3, fws);
    const double t_prop_first = ms_since(t0);
    t0 = std::chrono::steady_clock::now();
    gmap::feature_propagation(norm.points, ms.scales[0].centers, tokens, F, 3, fws);
    const double t_prop = ms_since(t0);

    std::printf("  normalize (eq. 1): centre (%.3f, %.3f, %.3f), scale %.4f   %.3f ms\n",
                norm.center(0), norm.center(1), norm.center(2), norm.scale, t_norm);
    for (std::size_t i = 0; i < ms.scales.size(); ++i) {
      const auto& L = ms.scales[i];
      const float r = std::sqrt(L.squared_distances.col(L.squared_distances.cols() - 1).maxCoeff());
      std::printf("  scale %zu (eq. 2): %4ld centres x %2ld neighbours, max patch radius %.4f\n",
                  i + 1, long(L.centers.rows()), long(L.neighbors.cols()), r);
    }
    std::printf("  patching, all scales: %.3f ms (first call %.3f ms)\n", t_patch, t_patch_first);
    std::printf(
        "  feature propagation: %ld x %ld features from %ld centres   %.3f ms (first call %.3f "
        "ms)\n",
        long(F.rows()), long(F.cols()), long(tokens.rows()), t_prop, t_prop_first);

    // Patch centres in the input frame, coloured by scale (red, green, blue).
    Eigen::Index total = 0;
    for (const auto& L : ms.scales) total += L.centers.rows();
    Cloud C(total, 3);
    gmap::io::ColorMatrix colors(total, 3);
    const std::uint8_t palette[3][3] = {{230, 60, 50}, {60, 190, 80}, {50, 110, 230}};
    Eigen::Index row = 0;
    for (std::size_t i = 0; i < ms.scales.size(); ++i) {
      const auto& L = ms.scales[i];
      C.middleRows(row, L.centers.rows()) = norm.to_input(L.centers);
      for (Eigen::Index j = 0; j < L.centers.rows(); ++j)
        for (int c = 0; c < 3; ++c) colors(row + j, c) = palette[i % 3][c];
      row += L.centers.rows();
    }
    std::filesystem::create_directories(out_dir);
    const std::string path = (std::filesystem::path(out_dir) / "patch_centers.ply").string();
    gmap::io::write_ply(path, C, colors);
    std::printf("  wrote %ld patch centres to %s (load %.2f ms)\n", long(total), path.c_str(),
                t_load);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gmap-demo: %s\n", e.what());
    return 1;
  }
}
