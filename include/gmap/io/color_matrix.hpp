/// @file
/// gmap::io::ColorMatrix, the per-point colours the cloud readers and writers (PLY, PCD) share.
#pragma once

#include <Eigen/Core>
#include <cstdint>

namespace gmap::io {

/// #P by 3 RGB colours, one byte per channel (0..255), row-major like the points.
using ColorMatrix = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>;

}  // namespace gmap::io
