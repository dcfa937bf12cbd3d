/// @file
/// Umbrella header for gmap's pipeline (include/gmap/pipeline/): perception and scoring policies,
/// part selection and gmap::Pipeline. Needs FCL and libccd (gmap::collision).
#pragma once

#include "gmap/pipeline/contact_scoring.hpp"
#include "gmap/pipeline/ground_truth_perception.hpp"
#include "gmap/pipeline/part_selection.hpp"
#include "gmap/pipeline/perception.hpp"
#include "gmap/pipeline/pipeline.hpp"
