/// @file
/// Umbrella header of gmap's kinematics area: SO(3)/SE(3), joints, the paper's trajectories
/// (eq. 18–19), time scaling, articulation plans, push/pull and commands.
#pragma once

#include "gmap/kinematics/command.hpp"
#include "gmap/kinematics/grasp_pose.hpp"
#include "gmap/kinematics/joint.hpp"
#include "gmap/kinematics/joint_trajectory.hpp"
#include "gmap/kinematics/plan.hpp"
#include "gmap/kinematics/push_pull.hpp"
#include "gmap/kinematics/se3.hpp"
#include "gmap/kinematics/se3_interpolate.hpp"
#include "gmap/kinematics/so3.hpp"
#include "gmap/kinematics/time_scaling.hpp"
