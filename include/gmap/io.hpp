/// @file
/// Umbrella header for gmap::io: named tensors, safetensors weight files, PLY point clouds and
/// NumPy .npy arrays.
#pragma once

// tensor.hpp first: it names gmap::detail::raise as `detail::raise` from inside gmap::io, which
// only resolves while no gmap::io::detail namespace has been declared yet.
#include "gmap/io/tensor.hpp"

#include "gmap/io/camera_intrinsics.hpp"
#include "gmap/io/dataset.hpp"
#include "gmap/io/npy.hpp"
#include "gmap/io/pcd.hpp"
#include "gmap/io/ply.hpp"
#include "gmap/io/safetensors.hpp"
