/// @file
/// Umbrella header for GMAP's training losses (include/gmap/loss/): classification (eq. 8, 13,
/// 17), joint axis (eq. 11–13), Min-of-N (eq. 15) and Chamfer (pre-training).
#pragma once

#include "gmap/loss/chamfer.hpp"
#include "gmap/loss/classification.hpp"
#include "gmap/loss/joint_axis.hpp"
#include "gmap/loss/min_of_n.hpp"
