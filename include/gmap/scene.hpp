/// @file
/// Umbrella header of gmap's scene area: the articulated object model, forward kinematics, GMAP
/// joint ground truth, URDF / OBJ / PartNet-Mobility loading and surface sampling. obj_loader
/// uses tinyobjloader only when built with the gmap::tinyobjloader target (else its own reader).
#pragma once

#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"
#include "gmap/scene/mesh_sampling.hpp"
#include "gmap/scene/obj_loader.hpp"
#include "gmap/scene/partnet_mobility.hpp"
#include "gmap/scene/urdf_loader.hpp"
