// Example 01: multi-scale patching of a point cloud with FPS and KNN (GMAP, eq. 1–2).
//
// Problem: the MSFE encoder of GMAP (Zeng et al., AAAI 2025) does not look at raw points but at
// patches: the cloud X is normalized (eq. 1: centre on the mean, divide by the largest radius),
// then at each scale i, farthest point sampling picks m_i centres from the previous level
// C_{i-1}, and each centre groups its k_i nearest points of C_{i-1} (eq. 2). The patch points
// relative to their centre feed the scale's mini-PointNet; the neighbour indices are what the
// token merge pools over. Features computed on the centres come back to every point through
// PointNet++ feature propagation (inverse squared-distance weights over the 3 nearest centres).
//
// This program builds a synthetic cabinet-like cloud, patches it at the paper's three scales
// {(512, 32), (256, 8), (64, 8)}, checks the defining properties and prints what it found.
#include <cstdio>
#include <random>

#include "gmap/geometry.hpp"

int main() {
  using Cloud = gmap::RowMatrix<float>;
  // A box-shaped "cabinet" (faces of a 0.8 × 0.6 × 1.6 box) with 8192 points, fixed seed.
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::uniform_int_distribution<int> face(0, 5);
  const float half[3] = {0.4f, 0.3f, 0.8f};
  Cloud X(8192, 3);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const int f = face(rng);
    for (int c = 0; c < 3; ++c) X(i, c) = u(rng) * half[c] + (c == 0 ? 2.f : 0.f);
    X(i, f / 2) = (f % 2 ? 1.f : -1.f) * half[f / 2] + (f / 2 == 0 ? 2.f : 0.f);
  }

  // Eq. 1: normalize; the result remembers how to map predictions back.
  auto n = gmap::normalize(X);
  std::printf("normalized: centre (%.3f, %.3f, %.3f), scale %.4f\n", n.center(0), n.center(1),
              n.center(2), n.scale);

  // Eq. 2 at the paper's three scales.
  auto ms = gmap::multi_scale_patches(n.points, {{512, 32}, {256, 8}, {64, 8}});
  int failures = 0;
  for (std::size_t i = 0; i < ms.scales.size(); ++i) {
    const auto& L = ms.scales[i];
    float radius = L.squared_distances.col(L.squared_distances.cols() - 1).maxCoeff();
    std::printf("scale %zu: %ld centres, %ld neighbours each, largest patch radius %.4f\n", i + 1,
                long(L.centers.rows()), long(L.neighbors.cols()), std::sqrt(radius));
    // Each centre is its own nearest neighbour, and relative points are centred on it.
    for (Eigen::Index j = 0; j < L.centers.rows(); ++j)
      if (L.neighbors(j, 0) != L.center_indices(j)) ++failures;
    if (L.relative.topRows(1).norm() != 0.f) ++failures;
  }

  // Propagate random 16-channel features of the 512 first-scale centres to all 8192 points.
  Cloud F_centres = Cloud::Random(512, 16);
  auto F = gmap::feature_propagation(n.points, ms.scales[0].centers, F_centres);
  // A point that is a centre gets exactly its centre's feature.
  const Eigen::Index c0 = ms.scales[0].center_indices(5);
  if ((F.row(c0) - F_centres.row(5)).norm() != 0.f) ++failures;
  std::printf("propagated %ld x %ld features; checks %s\n", long(F.rows()), long(F.cols()),
              failures ? "FAILED" : "passed");
  return failures ? 1 : 0;
}
