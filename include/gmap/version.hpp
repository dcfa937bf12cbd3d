/// @file
/// gmap's version: the single source (CMake reads GMAP_VERSION_STRING from here).
#pragma once

#define GMAP_VERSION_MAJOR 0
#define GMAP_VERSION_MINOR 1
#define GMAP_VERSION_PATCH 0
#define GMAP_VERSION_STRING "0.1.0"
