#pragma once
/// @file edge_trim.hpp
/// Interpolate, do not extrapolate: an upsampler's output that lies inside the map's surface
/// (in a hole between map points) has map points all around it; one that lies past the edge of
/// what the cameras mapped (beyond an object's silhouette, over an occlusion edge, off the end
/// of a wall) has them on one side only. Voxel-grid dilation grows both alike; this keeps the
/// first kind.
///
/// For each output point q: the support points within `radius` of q (plain distance, inclusive;
/// a support point at q itself counts), and their centroid c. q is kept when there are at least
/// `min_neighbors` of them and |c - q| <= max_offset * radius. On a uniformly sampled plane, a
/// point inside the sampled region has an offset near 0, a point on a straight edge of it
/// 4 / (3 pi) = 0.42 and a point past the edge more; max_offset 0.45 keeps the edge itself.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::upsample {

struct EdgeTrimParams {
  double radius = 0.0;            ///< neighbourhood radius, cloud units, finite, > 0
  double max_offset = 0.45;       ///< largest centroid offset, a share of radius, in [0, 1]
  std::size_t min_neighbors = 3;  ///< support points required within radius, >= 1
  Parallel parallel;
};

struct EdgeTrimResult {
  std::vector<std::uint32_t> kept, removed;  ///< indices into the trimmed cloud, ascending
  /// Per point: |c - q| / radius, or -1 where fewer than min_neighbors support points were
  /// within radius (such a point is removed).
  std::vector<float> offset;
};

/// Trims `points` against `support` (usually the upsampler's input). Exact: neighbours by the
/// kd-tree's inclusive radius search, sums in double in the search's (distance, index) order, so
/// the result is the same for any thread count. Throws ParameterError for bad parameters.
EdgeTrimResult trim_edges(const PointCloud& points, const PointCloud& support,
                          const EdgeTrimParams& params);

}  // namespace slampost::upsample
