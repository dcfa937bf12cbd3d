/// @file
/// Umbrella header of gmap's networks (MSFE, PFE, Seg-Net, Para-Net, Afford-Net, GMAP).
#pragma once

#include "gmap/model/afford_net.hpp"
#include "gmap/model/config.hpp"
#include "gmap/model/gmap.hpp"
#include "gmap/model/instance_grouping.hpp"
#include "gmap/model/msfe.hpp"
#include "gmap/model/para_net.hpp"
#include "gmap/model/pfe.hpp"
#include "gmap/model/pretrain.hpp"
#include "gmap/model/seg_net.hpp"
