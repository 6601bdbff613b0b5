#pragma once
// Internal to src/octomap: the liboctomap tree behind OccupancyMap, shared by occupancy.cpp (the
// map) and occupancy_io.cpp (its .bt and .ot files).
#include <octomap/OcTree.h>

#include "slampost/octomap/occupancy.hpp"

namespace slampost::octo {

struct OccupancyMap::Impl {
  explicit Impl(double res) : tree(res) {}
  octomap::OcTree tree;
};

}  // namespace slampost::octo
