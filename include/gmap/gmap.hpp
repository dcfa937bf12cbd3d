/// @file
/// Umbrella header of everything in gmap that needs Eigen only: core, backends, geometry (eq.
/// 1–2, PFE), io, nn layers and optimizers, losses (eq. 8–17), metrics, kinematics (eq. 18–19)
/// and scene (objects, loaders, data generation). The FCL-based parts are separate because they
/// need linking: include gmap/collision.hpp or gmap/pipeline.hpp and link gmap::collision.
#pragma once

#include "gmap/backend/cpu.hpp"
#include "gmap/backend/reference.hpp"
#include "gmap/core/error.hpp"
#include "gmap/core/parallel.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/core/tolerance.hpp"
#include "gmap/geometry.hpp"
#include "gmap/io.hpp"
#include "gmap/kinematics.hpp"
#include "gmap/loss.hpp"
#include "gmap/metrics.hpp"
#include "gmap/nn.hpp"
#include "gmap/scene.hpp"
#include "gmap/version.hpp"
