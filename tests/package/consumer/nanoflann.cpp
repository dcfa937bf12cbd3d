// Consumer of gmap::nanoflann: nearest neighbour of one query among three points.
#include <cstdio>
#include <gmap/geometry/knn_nanoflann.hpp>

int main() {
  Eigen::Matrix<float, 3, 3, Eigen::RowMajor> P;
  P << 0, 0, 0, 1, 0, 0, 0, 2, 0;
  Eigen::Matrix<float, 1, 3, Eigen::RowMajor> Q(0.9f, 0.1f, 0.f);
  const auto r = gmap::knn_nanoflann(P, Q, 1);
  std::printf("gmap::nanoflann consumer: nearest %ld\n", long(r.indices(0, 0)));
  return r.indices(0, 0) == 1 ? 0 : 1;
}
