// Consumer of gmap::collision (FCL + libccd): voxelises three points and checks the voxels.
#include <cstdio>
#include <gmap/collision/static_scene.hpp>

int main() {
  Eigen::Matrix<double, 3, 3, Eigen::RowMajor> P;
  P << 0, 0, 0, 0.001, 0, 0, 1, 1, 1;  // the first two share a voxel
  gmap::StaticSceneOptions<double> o;
  o.resolution = 0.05;
  gmap::StaticScene<double> scene(P, o);
  std::printf("gmap::collision consumer: %ld voxels\n", long(scene.voxels().rows()));
  return scene.voxels().rows() == 2 ? 0 : 1;
}
