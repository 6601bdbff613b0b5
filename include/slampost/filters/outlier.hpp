#pragma once
/// @file outlier.hpp
/// Outlier removal with PCL's semantics (docs/STUDY.md, sections 2-3; docs/DESIGN.md for how it is
/// computed).
#include <cstddef>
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

struct StatisticalScoreParams {
  int k = 50;  ///< neighbours per point, the point itself excluded; >= 1
  Parallel parallel;
};

/// The part of the statistical filter that does not depend on std_mul: its scores and their
/// statistics, from which every std_mul is one threshold (the sweep's shared pass).
struct StatisticalScores {
  /// Per input point: the mean of the plain (not squared) distances, in cloud units, to its k
  /// nearest other points (a point is not its own neighbour; an exact duplicate is one, at 0;
  /// fewer when the cloud has fewer than k+1 points: those that exist).
  std::vector<double> mean_distances;
  double mean = 0.0;    ///< mean of mean_distances (cloud units)
  double stddev = 0.0;  ///< sample standard deviation (N-1) of mean_distances; 0 for one point
  /// mean + std_mul * stddev (cloud units): a point is an inlier iff its mean distance <= it.
  double threshold(double std_mul) const { return mean + std_mul * stddev; }
  /// The inliers for std_mul, ascending: the `kept` of statistical_outlier_removal with the same
  /// k and std_mul (Duplicates::Keep, negative false).
  std::vector<std::uint32_t> inliers(double std_mul) const;
};

/// The statistical filter's k-NN pass alone (the same values as statistical_outlier_removal's).
/// Deterministic for any thread count. Throws ParameterError for k < 1.
StatisticalScores statistical_scores(const PointCloud& cloud, const StatisticalScoreParams& params);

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

struct RadiusNeighborParams {
  double max_radius = 0.0;  ///< the largest radius a query will use: cloud units; finite, > 0
  int max_neighbors = 1;    ///< the largest b a query will use; >= 0
  Parallel parallel;
};

/// Per point, the sorted squared distances (cloud units squared, in double from the float
/// coordinates, as radius_outlier_removal computes them) to its nearest points within
/// max_radius, the point itself included (its first entry, at 0), truncated to
/// max_neighbors + 1 entries: enough to answer the radius filter for every radius
/// r <= max_radius and b <= max_neighbors from one pass (the sweep's shared pass).
struct RadiusNeighbors {
  double max_radius = 0.0;
  int max_neighbors = 0;
  std::vector<std::size_t> offsets;  ///< CSR rows: point i's are sq_dists[offsets[i], offsets[i+1])
  std::vector<double> sq_dists;
  /// min(other points at distance <= r from point i, max_neighbors): the point is not its own
  /// neighbour (RadiusResult::neighbor_counts, counted up to max_neighbors). r <= max_radius.
  std::size_t count(std::size_t i, double r) const;
  /// The inliers for radius r and b, ascending: the `kept` of radius_outlier_removal with the
  /// same radius and min_neighbors (Duplicates::Keep, negative false). Throws ParameterError for
  /// r outside (0, max_radius] or b outside [0, max_neighbors].
  std::vector<std::uint32_t> inliers(double r, int b) const;
};

/// The radius filter's grid scan, keeping each point's nearest distances instead of counting
/// them. Deterministic for any thread count. Throws ParameterError for a max_radius that is not
/// finite and > 0 or max_neighbors < 0.
RadiusNeighbors radius_neighbors(const PointCloud& cloud, const RadiusNeighborParams& params);

/// Groups of exactly equal positions: representative[i] is the first index with the same
/// position as point i (i itself when it is the first).
std::vector<std::uint32_t> duplicate_representatives(const PointCloud& cloud);

}  // namespace slampost::filters
