// An upsampler's outputs moved onto the input's MLS surface at them, and trimmed to the input's
// reach (refine.hpp).
#include "slampost/upsample/refine.hpp"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <span>
#include <string>

#include "fit.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::upsample {

namespace {

void validate(const RefineParams& p) {
  if (!std::isfinite(p.radius) || p.radius <= 0)
    throw ParameterError("refine: radius must be finite and > 0, got " + std::to_string(p.radius));
  if (p.order < 0 || p.order > 3)
    throw ParameterError("refine: order must be in 0..3, got " + std::to_string(p.order));
  if (p.min_neighbors < 3)
    throw ParameterError("refine: min_neighbors must be >= 3, got " +
                         std::to_string(p.min_neighbors));
  if (p.iterations < 1 || p.iterations > 10)
    throw ParameterError("refine: iterations must be in 1..10, got " +
                         std::to_string(p.iterations));
}

}  // namespace

RefineResult refine_onto_surface(PointCloud& points, const PointCloud& support,
                                 const RefineParams& params) {
  validate(params);
  RefineResult r;
  const std::size_t n = points.size(), m = support.size();
  if (n == 0) return r;
  if (m == 0) {
    r.unfitted = n;
    return r;
  }
  MlsParams mp;
  mp.search_radius = params.radius;
  mp.order = params.order;
  mp.min_neighbors = params.min_neighbors;
  mp.parallel = params.parallel;
  const auto pts = std::span<const Eigen::Vector3f>(support.positions);
  const auto bounds = search::robust_bounds(pts, 0.001, params.parallel);
  const search::CellGrid grid(pts, params.radius * (1 + 1e-5),
                              std::max<std::size_t>(8 * m, std::size_t{1} << 22), bounds.first,
                              bounds.second, params.parallel);
  const int order = params.order;
  const auto nc = static_cast<std::uint32_t>(detail::coeff_count(order));
  enum : char { kMoved, kUnfitted, kTooFar };
  std::vector<char> state(n, kUnfitted);
  // In blocks, so that the fits of one block (a few MB) stay the only extra memory.
  constexpr std::size_t kBlock = 1 << 16;
  std::vector<detail::Fit> fits(std::min(n, kBlock));
  for (int it = 0; it < params.iterations; ++it) {
    for (std::size_t b0 = 0; b0 < n; b0 += kBlock) {
      const std::size_t b1 = std::min(n, b0 + kBlock);
      const auto queries = std::span<const Eigen::Vector3f>(points.positions).subspan(b0, b1 - b0);
      detail::fit_queries(grid, queries, mp, order, std::span<detail::Fit>(fits.data(), b1 - b0));
      params.parallel.for_range(b1 - b0, 1024, [&](std::size_t a, std::size_t e) {
        for (std::size_t k = a; k < e; ++k) {
          const detail::Fit& f = fits[k];
          if (!f.valid()) continue;
          Eigen::Vector3f& q = points.positions[b0 + k];
          bool limited = false;
          const detail::Projected pr = detail::project_query(
              f, order, Projection::Simple, 5 * nc, q.cast<double>(), params.radius, limited);
          if ((pr.point - q.cast<double>()).norm() > params.radius) {
            state[b0 + k] = kTooFar;
            continue;
          }
          q = pr.point.cast<float>();
          state[b0 + k] = kMoved;
        }
      });
    }
  }
  for (const char s : state) {
    r.moved += s == kMoved;
    r.unfitted += s == kUnfitted;
    r.too_far += s == kTooFar;
  }
  return r;
}

NearResult near_support(const PointCloud& points, const PointCloud& support, double max_distance,
                        const Parallel& parallel) {
  if (!std::isfinite(max_distance) || max_distance <= 0)
    throw ParameterError("near_support: max_distance must be finite and > 0, got " +
                         std::to_string(max_distance));
  const std::size_t n = points.size();
  std::vector<char> keep(n, 0);
  if (!support.empty()) {
    const search::KdTree tree(support);
    const double lim2 = max_distance * max_distance;
    parallel.for_range(n, 1024, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        std::uint32_t j = 0;
        double d2 = 0;
        keep[i] = tree.nearest(points.positions[i], &j, &d2) && d2 <= lim2;
      }
    });
  }
  NearResult r;
  for (std::size_t i = 0; i < n; ++i)
    (keep[i] ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
  return r;
}

}  // namespace slampost::upsample
