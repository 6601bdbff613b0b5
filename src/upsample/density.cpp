// Output density by target: the added points thinned to a spacing (density.hpp).
#include "slampost/upsample/density.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::upsample {

namespace {

/// Per point: whether an existing point lies closer than t (kd-tree nearest neighbour).
std::vector<char> near_existing(const PointCloud& points, const PointCloud& existing, double t,
                                const Parallel& parallel) {
  std::vector<char> near(points.size(), 0);
  if (existing.empty()) return near;
  const search::KdTree tree(existing);
  const double t2 = t * t;
  parallel.for_range(points.size(), 4096, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t j = 0;
      double d2 = 0;
      near[i] = tree.nearest(points.positions[i], &j, &d2) && d2 < t2;
    }
  });
  return near;
}

}  // namespace

DensityResult thin_to_spacing(const PointCloud& points, const DensityParams& p) {
  if (!std::isfinite(p.spacing) || p.spacing <= 0)
    throw ParameterError("target spacing: must be finite and > 0, got " +
                         std::to_string(p.spacing));
  if (p.max_per_cell < 1) throw ParameterError("target spacing: max_per_cell must be >= 1");
  DensityResult r;
  const std::size_t n = points.size();
  if (n == 0) return r;
  const double t = p.spacing;
  std::vector<char> drop =
      p.existing ? near_existing(points, *p.existing, t, p.parallel) : std::vector<char>(n, 0);
  // Cells of edge h >= t (the grid enlarges them when they would be too many), each holding at
  // most max_per_cell added points per t x t of its cross-section: the first ones in input order
  // (the grid keeps a cell's points in input order).
  const auto pts = std::span<const Eigen::Vector3f>(points.positions);
  const search::CellGrid grid(pts, t, std::max<std::size_t>(2 * n, std::size_t{1} << 20),
                              p.parallel);
  const double h = grid.cell_size() / t;
  const auto cap = static_cast<std::size_t>(std::ceil(static_cast<double>(p.max_per_cell) * h * h));
  for (std::size_t key = 0; key < grid.cells(); ++key) {
    std::size_t k = 0;
    for (std::uint32_t s = grid.start(key); s < grid.start(key + 1); ++s) {
      const std::uint32_t i = grid.order[s];
      if (drop[i])
        ++r.near_existing;
      else if (k < cap)
        ++k;
      else
        drop[i] = 1, ++r.over_cap;
    }
  }
  r.kept.reserve(n - r.near_existing - r.over_cap);
  for (std::size_t i = 0; i < n; ++i)
    if (!drop[i]) r.kept.push_back(static_cast<std::uint32_t>(i));
  return r;
}

double median_viewing_distance(std::span<const Eigen::Vector3f> points,
                               std::span<const Eigen::Vector3f> viewpoints,
                               const Parallel& parallel) {
  if (points.empty() || viewpoints.empty()) return 0.0;
  const search::KdTree tree(viewpoints);
  std::vector<double> d(points.size(), 0.0);
  parallel.for_range(points.size(), 4096, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t j = 0;
      double d2 = 0;
      tree.nearest(points[i], &j, &d2);
      d[i] = std::sqrt(d2);
    }
  });
  const auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  return *mid;
}

}  // namespace slampost::upsample
