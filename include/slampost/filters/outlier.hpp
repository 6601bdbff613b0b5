#pragma once
/// @file outlier.hpp
/// Outlier removal with PCL's semantics (docs/STUDY.md, sections 2-3; docs/DESIGN.md for how it is
/// computed).
#include <cstdint>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::filters {

/// What to do with points at exactly the same position (vSLAM maps contain them; they pull
/// the statistical filter's mean distances to 0, and PCL and Open3D treat them differently).
enum class Duplicates {
  Keep,   ///< filter every copy as a point of its own (PCL's behaviour; the default)
  Merge,  ///< collapse each set of equal positions to its first index before filtering; the
          ///< other copies are removed and listed in FilterResult::merged
};

/// Common part of every filter result. Indices refer to the input cloud, ascending.
struct FilterResult {
  std::vector<std::uint32_t> kept;
  std::vector<std::uint32_t> removed;
  /// Duplicates::Merge only: copies collapsed into an earlier point (also in `removed`).
  std::vector<std::uint32_t> merged;
  double seconds = 0.0;  ///< wall time of the call
};

struct StatisticalParams {
  int k = 50;             ///< neighbours per point, the point itself excluded; >= 1
  double std_mul = 1.0;   ///< h: threshold = mean + h * stddev; finite
  bool negative = false;  ///< keep the outliers instead (exact complement)
  Duplicates duplicates = Duplicates::Keep;
  Parallel parallel;
};

struct StatisticalResult : FilterResult {
  /// Per input point: the mean of the plain (not squared) distances to its k nearest other
  /// points (fewer when the cloud has fewer than k+1 points: those that exist). With
  /// Duplicates::Merge, merged copies carry their representative's value.
  std::vector<double> mean_distances;
  double mean = 0.0;       ///< mean of mean_distances
  double stddev = 0.0;     ///< sample standard deviation (N-1) of mean_distances
  double threshold = 0.0;  ///< mean + std_mul * stddev; a point is an inlier iff d <= threshold
};

/// PCL StatisticalOutlierRemoval<PointXYZ>. Deterministic for any thread count.
/// Throws ParameterError for k < 1 or a non-finite std_mul.
StatisticalResult statistical_outlier_removal(const PointCloud& cloud,
                                              const StatisticalParams& params);

struct RadiusParams {
  double radius = 0.0;  ///< plain distance, cloud units; finite, > 0
  /// b: kept iff >= b OTHER points lie at distance <= radius; >= 0. The default is the radius
  /// stage's (4, the registry's since it began; PCL's 1 only drops points with no neighbour at
  /// all); PCL's semantics hold for any b.
  int min_neighbors = 4;
  bool negative = false;
  Duplicates duplicates = Duplicates::Keep;
  Parallel parallel;
};

struct RadiusResult : FilterResult {
  /// Per input point: min(other points within radius, min_neighbors) (counting stops at b).
  std::vector<std::uint32_t> neighbor_counts;
};

/// PCL RadiusOutlierRemoval<PointXYZ> on a dense cloud. Deterministic for any thread count.
RadiusResult radius_outlier_removal(const PointCloud& cloud, const RadiusParams& params);

/// Groups of exactly equal positions: representative[i] is the first index with the same
/// position as point i (i itself when it is the first).
std::vector<std::uint32_t> duplicate_representatives(const PointCloud& cloud);

}  // namespace slampost::filters
