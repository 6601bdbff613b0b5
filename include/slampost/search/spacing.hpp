#pragma once
/// @file spacing.hpp
/// Point spacing: the distance from each point to its nearest OTHER point (exact duplicates
/// count, at distance 0). Plain (not squared) distances, in the cloud's units.
#include <cstddef>
#include <string>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::search {

struct SpacingStats {
  std::size_t points = 0;  ///< points that have another point (size() - 1 ... or 0)
  double mean = 0.0;
  double median = 0.0;  ///< the lower median for an even count
  double min = 0.0;
  double max = 0.0;
  std::size_t zero_distance = 0;  ///< points with an exact duplicate
};

/// Statistics of nearest-neighbour distances over all points (0 for clouds of < 2 points).
SpacingStats compute_spacing(const PointCloud& cloud, const Parallel& parallel = {});

/// Parses a length parameter: "0.05" (absolute, cloud units) or "3x" (3 times the median
/// spacing, computed on demand). Throws ParameterError for a non-number, NaN, or a negative
/// value. `what` names the parameter in messages.
struct Length {
  double value = 0.0;
  bool relative = false;  ///< value is a multiple of the median spacing
  double resolve(double median_spacing) const { return relative ? value * median_spacing : value; }
  bool operator==(const Length&) const = default;
};
Length parse_length(const std::string& text, const char* what);

}  // namespace slampost::search
