/// @file
/// Umbrella header for gmap's pipeline (include/gmap/pipeline/): the perception and affordance
/// policies, part selection and gmap::Pipeline. Needs FCL and libccd (gmap::collision).
#pragma once

#include "gmap/pipeline/affordance.hpp"
#include "gmap/pipeline/gmap_affordance.hpp"
#include "gmap/pipeline/gmap_perception.hpp"
#include "gmap/pipeline/ground_truth_perception.hpp"
#include "gmap/pipeline/interaction_outcome.hpp"
#include "gmap/pipeline/part_selection.hpp"
#include "gmap/pipeline/perception.hpp"
#include "gmap/pipeline/pipeline.hpp"
