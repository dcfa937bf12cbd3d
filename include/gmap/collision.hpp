/// @file
/// Umbrella header of gmap's collision checking (the only part of gmap that needs FCL/libccd;
/// link gmap::collision): gripper model, static scene, plan checking, contact selection, rigid
/// triangle-mesh bodies.
#pragma once

#include "gmap/collision/gripper.hpp"
#include "gmap/collision/plan_check.hpp"
#include "gmap/collision/rigid_meshes.hpp"
#include "gmap/collision/select_contact.hpp"
#include "gmap/collision/static_scene.hpp"
