/// @file
/// Umbrella header for gmap's neural-network layers (include/gmap/nn/).
#pragma once

#include "gmap/nn/batch_norm.hpp"
#include "gmap/nn/concat.hpp"
#include "gmap/nn/dropout.hpp"
#include "gmap/nn/gather.hpp"
#include "gmap/nn/gelu.hpp"
#include "gmap/nn/layer_norm.hpp"
#include "gmap/nn/linear.hpp"
#include "gmap/nn/max_pool.hpp"
#include "gmap/nn/mean_pool.hpp"
#include "gmap/nn/mini_pointnet.hpp"
#include "gmap/nn/mlp.hpp"
#include "gmap/nn/multi_head_attention.hpp"
#include "gmap/nn/parameter.hpp"
#include "gmap/nn/relu.hpp"
#include "gmap/nn/softmax.hpp"
#include "gmap/nn/transformer_block.hpp"
#include "gmap/nn/transformer_encoder.hpp"
