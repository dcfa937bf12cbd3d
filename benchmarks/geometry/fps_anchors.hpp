// FPS anchors of bench_geometry behind GMAP_BENCH_PCL / GMAP_BENCH_OPEN3D: PCL's
// FarthestPointSampling and Open3D's FarthestPointDownSample. They live in fps_anchors.cpp,
// compiled without -march=native: PCL and Open3D are built for the baseline x86-64 ABI, and
// their Eigen-aligned point types crash when mixed with AVX-512-aligned code in one unit.
#pragma once

#include <memory>

namespace anchors {

/// A cloud prepared once for one library; run() samples S points from it (the timed part).
class FpsAnchor {
 public:
  virtual ~FpsAnchor() = default;
  virtual void run(long S) = 0;
};

/// xyz: n points, 3 floats each. Null where the library was not built in.
std::unique_ptr<FpsAnchor> make_pcl_fps(const float* xyz, long n);
std::unique_ptr<FpsAnchor> make_open3d_fps(const float* xyz, long n);

}  // namespace anchors
