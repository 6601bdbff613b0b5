#pragma once
// Internal to src/search: what the kd-tree's queries (kdtree.cpp) and its batch queries
// (batch_queries.cpp) share.
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"

namespace slampost::search::detail {

/// Throws ParameterError unless the search radius `r` (metres) is finite and >= 0.
inline void check_radius(double r) {
  if (!(r >= 0.0) || !std::isfinite(r))
    throw ParameterError("search radius must be a finite number >= 0, got " + std::to_string(r));
}

}  // namespace slampost::search::detail
