/// @file
/// Umbrella header of gmap's metrics area (the GMAP paper's Tables 1 and 2): segmentation
/// IoU / mIoU and the movable-mask accuracy, joint axis orientation / position / state errors,
/// joint-type accuracy and their dataset accumulators.
#pragma once

#include "gmap/metrics/joint_errors.hpp"
#include "gmap/metrics/segmentation_iou.hpp"
