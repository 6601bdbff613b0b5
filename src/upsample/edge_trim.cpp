// Edge trimming of upsampled clouds (edge_trim.hpp).
#include "slampost/upsample/edge_trim.hpp"

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::upsample {

EdgeTrimResult trim_edges(const PointCloud& points, const PointCloud& support,
                          const EdgeTrimParams& params) {
  if (!std::isfinite(params.radius) || params.radius <= 0)
    throw ParameterError("edge trim: radius must be finite and > 0, got " +
                         std::to_string(params.radius));
  if (!(params.max_offset >= 0 && params.max_offset <= 1))
    throw ParameterError("edge trim: max_offset must be in [0, 1], got " +
                         std::to_string(params.max_offset));
  if (params.min_neighbors < 1) throw ParameterError("edge trim: min_neighbors must be >= 1");
  const std::size_t n = points.size();
  EdgeTrimResult r;
  r.offset.assign(n, -1.0f);
  if (n == 0) return r;
  std::vector<char> keep(n, 0);
  if (!support.empty()) {
    const search::KdTree tree(support);
    const double rad = params.radius, limit = params.max_offset * rad;
    params.parallel.for_range(n, 256, [&](std::size_t b, std::size_t e) {
      std::vector<std::uint32_t> idx;
      std::vector<double> d2;
      for (std::size_t i = b; i < e; ++i) {
        const Eigen::Vector3f& q = points.positions[i];
        tree.radius(q, rad, idx, d2);
        if (idx.size() < params.min_neighbors) continue;
        // The centroid's offset from q, summed as differences (exact in double) in the search's
        // (distance, index) order.
        Eigen::Vector3d s = Eigen::Vector3d::Zero();
        for (const std::uint32_t j : idx)
          s += support.positions[j].cast<double>() - q.cast<double>();
        const double off = (s / static_cast<double>(idx.size())).norm();
        r.offset[i] = static_cast<float>(off / rad);
        keep[i] = off <= limit;
      }
    });
  }
  for (std::size_t i = 0; i < n; ++i)
    (keep[i] ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
  return r;
}

}  // namespace slampost::upsample
