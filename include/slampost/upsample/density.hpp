#pragma once
/// @file density.hpp
/// Output density by target (docs/UPSAMPLING.md, "Density by target"): an upsampler adds a point
/// only where its input is sparser than a target spacing t (no input point closer than t), and
/// at most max_per_cell points per t x t of surface: the added points hold at most about
/// sqrt(3) max_per_cell / t^2 points per square metre of a flat surface (a plane crosses at most
/// sqrt(3) A / h^2 cells of edge h, plus its rim), whatever the input's density and whatever the
/// method made. The input itself (when the stage keeps it) passes unchanged.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::upsample {

struct DensityParams {
  double spacing = 0.0;  ///< t (units, finite, > 0)
  /// Points already in the output (the stage's input when it keeps it); null: none. An added
  /// point closer than t to one of them is dropped: the map is dense enough there.
  const PointCloud* existing = nullptr;
  /// Added points kept per t x t of a cell's cross-section (>= 1): a guard against pile-ups,
  /// set high enough (64) that an upsampler's near-duplicates on a sparse map stay (on the
  /// fr2-desk preset 135 of 1.16 M points went).
  std::size_t max_per_cell = 64;
  Parallel parallel;
};

struct DensityResult {
  std::vector<std::uint32_t> kept;  ///< indices into the added points, ascending
  std::size_t near_existing = 0;    ///< dropped: closer than t to an existing point
  std::size_t over_cap = 0;         ///< dropped: over max_per_cell in their cell
};

/// Thins `points` to the target: a point goes when it lies closer than t (plain Euclidean
/// distance, strictly) to an existing point, or when its cell (a uniform grid of edge h >= t
/// over the points' box; h grows past t only when the box would need more than max(2n, 2^20)
/// cells) already holds ceil(max_per_cell (h/t)^2) points before it in input order. The same
/// for any thread count and run; O(n log m) for m existing points. Throws ParameterError for a
/// spacing that is not finite and > 0.
DensityResult thin_to_spacing(const PointCloud& points, const DensityParams& params);

/// The median over `points` of the distance (units) to the nearest of `viewpoints`: the map's
/// typical viewing distance when the viewpoints are its keyframes' positions. 0 when either is
/// empty. Deterministic (exact nearest neighbours, then the median of the sorted distances).
double median_viewing_distance(std::span<const Eigen::Vector3f> points,
                               std::span<const Eigen::Vector3f> viewpoints,
                               const Parallel& parallel);

}  // namespace slampost::upsample
