#pragma once
/// @file refine.hpp
/// After an upsampler: its outputs moved onto the map's surface where they are, and those far
/// from every map point dropped.
///
/// An upsampler projects each output onto the fit of one input point (voxel-grid dilation: the
/// nearest), a surface centred elsewhere and extrapolated to the output. refine_onto_surface
/// fits the surface again centred at the output itself (the input points within `radius` of it,
/// the plane through their centroid, the height polynomial weighted exp(-d^2 / radius^2) around
/// the output's foot on that plane, as upsample::mls fits an input point) and moves the output to
/// the polynomial's height above its foot (MLS projection, Simple): a hole between map points
/// is interpolated from all its sides, not extrapolated from one.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::upsample {

struct RefineParams {
  double radius = 0.0;            ///< neighbourhood and weight scale (units), finite, > 0
  int order = 2;                  ///< polynomial order, 0..3 (0 and 1: the plane)
  std::size_t min_neighbors = 6;  ///< input points within radius a fit needs (>= 3)
  int iterations = 1;             ///< projections in a row (each from the last position), 1..10
  Parallel parallel;
};

struct RefineResult {
  std::size_t moved = 0;     ///< outputs moved onto a fit (each iteration's last success counts)
  std::size_t unfitted = 0;  ///< outputs left where they were: too few input points in reach
  /// Outputs left where they were because the projection would move them more than `radius`
  /// (a fit across two surfaces).
  std::size_t too_far = 0;
};

/// Moves points.positions onto the MLS surface of `support` (usually the upsampler's input), in
/// place; colours, normals and attributes are left as they are. Deterministic for any thread
/// count (each point's fit sums its neighbours in the grid's order). Throws ParameterError for
/// bad parameters.
RefineResult refine_onto_surface(PointCloud& points, const PointCloud& support,
                                 const RefineParams& params);

struct NearResult {
  std::vector<std::uint32_t> kept, removed;  ///< indices into points, ascending
};

/// Splits `points` into those within max_distance (units, inclusive, > 0) of some point of
/// `support` and the rest. An empty support removes everything.
NearResult near_support(const PointCloud& points, const PointCloud& support, double max_distance,
                        const Parallel& parallel);

}  // namespace slampost::upsample
