// The sweep's shared-computation primitives: one k-NN pass for every h of the statistical
// filter, one radius pass for every (r, b) of the radius filter, and the hashes that group equal
// index sets and clouds.
#include <algorithm>
#include <cmath>
#include <vector>

#include "common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/pipeline/sweep.hpp"
#include "slampost/search/cell_grid.hpp"

namespace slampost::pipeline {

using detail::Clock;
using detail::fnv;
using detail::kFnvBasis;
using detail::num;
using detail::since;

std::vector<std::uint32_t> StatisticalSweep::kept(double h) const {
  // The same expression and comparison as filters::statistical_outlier_removal.
  const double t = threshold(h);
  std::vector<std::uint32_t> k;
  k.reserve(mean_distances.size());
  for (std::size_t i = 0; i < mean_distances.size(); ++i)
    if (mean_distances[i] <= t) k.push_back(static_cast<std::uint32_t>(i));
  return k;
}

StatisticalSweep statistical_sweep(const PointCloud& cloud, const StatisticalSweepParams& p) {
  const auto t0 = Clock::now();
  filters::StatisticalParams sp;
  sp.k = p.k;
  sp.std_mul = 0.0;
  sp.parallel = p.parallel;
  // One k-NN pass: the mean distances, their mean and standard deviation do not depend on h.
  filters::StatisticalResult r = filters::statistical_outlier_removal(cloud, sp);
  StatisticalSweep s;
  s.k = p.k;
  s.mean_distances = std::move(r.mean_distances);
  s.mean = r.mean;
  s.stddev = r.stddev;
  s.seconds = since(t0);
  return s;
}

std::size_t RadiusSweep::neighbors(std::size_t i, double r) const {
  const double r2 = r * r;  // as filters::radius_outlier_removal
  const auto b = sq_dists.begin() + static_cast<std::ptrdiff_t>(offsets[i]);
  const auto e = sq_dists.begin() + static_cast<std::ptrdiff_t>(offsets[i + 1]);
  const auto within = static_cast<std::size_t>(std::upper_bound(b, e, r2) - b);
  return within > 0 ? within - 1 : 0;  // the point itself is the first entry, at 0
}

std::vector<std::uint32_t> RadiusSweep::kept(double r, int b) const {
  if (!(r > 0) || r > max_radius)
    throw ParameterError("radius sweep: radius " + num(r) + " outside (0, " + num(max_radius) +
                         "]");
  if (b < 0 || b > max_neighbors)
    throw ParameterError("radius sweep: min neighbours " + std::to_string(b) + " outside [0, " +
                         std::to_string(max_neighbors) + "]");
  std::vector<std::uint32_t> k;
  const std::size_t n = offsets.empty() ? 0 : offsets.size() - 1;
  k.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    if (neighbors(i, r) >= static_cast<std::size_t>(b)) k.push_back(static_cast<std::uint32_t>(i));
  return k;
}

RadiusSweep radius_sweep(const PointCloud& cloud, const RadiusSweepParams& p) {
  cloud.validate();
  if (!(p.max_radius > 0.0) || !std::isfinite(p.max_radius))
    throw ParameterError("radius sweep: max radius must be a finite number > 0");
  if (p.max_neighbors < 0) throw ParameterError("radius sweep: max neighbours must be >= 0");
  const auto t0 = Clock::now();
  RadiusSweep s;
  s.max_radius = p.max_radius;
  s.max_neighbors = p.max_neighbors;
  const std::size_t n = cloud.size();
  const std::size_t w = static_cast<std::size_t>(p.max_neighbors) + 1;
  s.offsets.assign(n + 1, 0);
  if (n == 0) return s;
  // The radius filter's grid scan (cells at least max_radius wide, the 27-cell block holds
  // every neighbour), keeping the w smallest squared distances of each point, sorted.
  std::vector<double> slots(n * w);
  std::vector<std::uint32_t> lens(n, 0);
  const auto [blo, bhi] = search::robust_bounds(cloud.positions, 0.001, p.parallel);
  const search::CellGrid g(cloud.positions, p.max_radius * (1.0 + 1e-6), 4 * n + 64, blo, bhi,
                           p.parallel);
  const double r2 = p.max_radius * p.max_radius;
  p.parallel.for_range(g.cells(), 64, [&](std::size_t cb, std::size_t ce) {
    std::vector<double> cand;
    for (std::size_t cell = cb; cell < ce; ++cell) {
      for (std::uint32_t sl = g.start(cell); sl < g.start(cell + 1); ++sl) {
        const std::uint32_t i = g.order[sl];
        const Eigen::Vector3f& q = cloud.positions[i];
        const double qx = q.x(), qy = q.y(), qz = q.z();
        const auto c = g.cell_of(q);
        cand.clear();
        g.for_each_run(c[0], c[1], c[2], 1, [&](std::uint32_t b, std::uint32_t e) {
          for (std::uint32_t j = b; j < e; ++j) {
            const double dx = qx - static_cast<double>(g.xs[j]),
                         dy = qy - static_cast<double>(g.ys[j]),
                         dz = qz - static_cast<double>(g.zs[j]);
            const double d = dx * dx + dy * dy + dz * dz;
            if (d <= r2) cand.push_back(d);
          }
        });
        const std::size_t m = std::min(cand.size(), w);
        std::partial_sort(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(m), cand.end());
        std::copy(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(m),
                  slots.begin() + static_cast<std::ptrdiff_t>(i * w));
        lens[i] = static_cast<std::uint32_t>(m);
      }
    }
  });
  for (std::size_t i = 0; i < n; ++i) s.offsets[i + 1] = s.offsets[i] + lens[i];
  s.sq_dists.resize(s.offsets[n]);
  for (std::size_t i = 0; i < n; ++i)
    std::copy(slots.begin() + static_cast<std::ptrdiff_t>(i * w),
              slots.begin() + static_cast<std::ptrdiff_t>(i * w + lens[i]),
              s.sq_dists.begin() + static_cast<std::ptrdiff_t>(s.offsets[i]));
  s.seconds = since(t0);
  return s;
}

std::uint64_t index_set_hash(const std::vector<std::uint32_t>& kept) {
  const std::uint64_t n = kept.size();
  std::uint64_t h = fnv(kFnvBasis, &n, sizeof n);
  return fnv(h, kept.data(), kept.size() * sizeof(std::uint32_t));
}

std::uint64_t cloud_hash(const PointCloud& cloud) {
  const std::uint64_t n = cloud.size();
  std::uint64_t h = fnv(kFnvBasis, &n, sizeof n);
  return fnv(h, cloud.positions.data(), cloud.positions.size() * sizeof(Eigen::Vector3f));
}

}  // namespace slampost::pipeline
