// See fps_anchors.hpp: the PCL and Open3D FPS anchors, compiled with the libraries' own flags.
#include "fps_anchors.hpp"

#ifdef GMAP_BENCH_PCL
#include <pcl/filters/farthest_point_sampling.h>
#include <pcl/point_types.h>
#endif
#ifdef GMAP_BENCH_OPEN3D
#include <open3d/geometry/PointCloud.h>
#endif

namespace anchors {

#ifdef GMAP_BENCH_PCL
namespace {
class PclFps final : public FpsAnchor {
 public:
  PclFps(const float* xyz, long n) : cloud_(new pcl::PointCloud<pcl::PointXYZ>) {
    for (long i = 0; i < n; ++i) cloud_->push_back({xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]});
    fps_.setInputCloud(cloud_);
    fps_.setSeed(0);
  }
  void run(long S) override {
    fps_.setSample(unsigned(S));
    fps_.filter(out_);
  }

 private:
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud_;
  pcl::FarthestPointSampling<pcl::PointXYZ> fps_;
  pcl::PointCloud<pcl::PointXYZ> out_;
};
}  // namespace
std::unique_ptr<FpsAnchor> make_pcl_fps(const float* xyz, long n) {
  return std::make_unique<PclFps>(xyz, n);
}
#else
std::unique_ptr<FpsAnchor> make_pcl_fps(const float*, long) { return nullptr; }
#endif

#ifdef GMAP_BENCH_OPEN3D
namespace {
class Open3dFps final : public FpsAnchor {
 public:
  Open3dFps(const float* xyz, long n) {
    for (long i = 0; i < n; ++i)
      cloud_.points_.emplace_back(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  }
  void run(long S) override { out_ = cloud_.FarthestPointDownSample(std::size_t(S)); }

 private:
  open3d::geometry::PointCloud cloud_;
  std::shared_ptr<open3d::geometry::PointCloud> out_;
};
}  // namespace
std::unique_ptr<FpsAnchor> make_open3d_fps(const float* xyz, long n) {
  return std::make_unique<Open3dFps>(xyz, n);
}
#else
std::unique_ptr<FpsAnchor> make_open3d_fps(const float*, long) { return nullptr; }
#endif

}  // namespace anchors
