/// @file
/// Umbrella header of gmap's point-cloud geometry (the MSFE/PFE kernels of the GMAP paper):
/// normalize (eq. 1), farthest_point_sampling, knn, multi_scale_patches (eq. 2),
/// feature_propagation (eq. 5's 𝒫), estimate_normals. The nanoflann policy is opt-in:
/// include gmap/geometry/knn_nanoflann.hpp and link gmap::nanoflann.
#pragma once

#include "gmap/geometry/farthest_point_sampling.hpp"
#include "gmap/geometry/feature_propagation.hpp"
#include "gmap/geometry/knn.hpp"
#include "gmap/geometry/multi_scale_patches.hpp"
#include "gmap/geometry/normal_estimation.hpp"
#include "gmap/geometry/normalize.hpp"
