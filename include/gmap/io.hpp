/// @file
/// Umbrella header for gmap::io: tensors, safetensors weight files (and, where present, the
/// point-cloud and array formats).
#pragma once

#include "gmap/io/safetensors.hpp"
#include "gmap/io/tensor.hpp"
