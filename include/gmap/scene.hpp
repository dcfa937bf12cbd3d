/// @file
/// Umbrella header of gmap's scene area: the articulated object model, forward kinematics, GMAP
/// joint ground truth, URDF / OBJ / PartNet-Mobility loading, surface sampling, the procedural
/// generator and the virtual depth camera. obj_loader uses tinyobjloader only when built with the
/// gmap::tinyobjloader target (else its own reader); the Embree ray caster is included only with
/// the gmap::embree target (GMAP_HAS_EMBREE).
#pragma once

#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/forward_kinematics.hpp"
#include "gmap/scene/joint_ground_truth.hpp"
#include "gmap/scene/mesh_sampling.hpp"
#include "gmap/scene/obj_loader.hpp"
#include "gmap/scene/partnet_mobility.hpp"
#include "gmap/scene/urdf_loader.hpp"

#include "gmap/scene/depth_camera.hpp"
#include "gmap/scene/point_cloud_sample.hpp"
#include "gmap/scene/procedural_generator.hpp"
#if defined(GMAP_HAS_EMBREE) && __has_include("gmap/scene/raycast_embree.hpp")
#include "gmap/scene/raycast_embree.hpp"
#endif
