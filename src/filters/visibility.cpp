// Visibility-consistent cleaning: rays from the keyframes to the points they observed carve the
// points they pass through.
#include "slampost/filters/visibility.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::filters {
namespace {

void check(const VisibilityParams& p) {
  if (!(std::isfinite(p.tolerance) && p.tolerance > 0))
    throw ParameterError("visibility filter: the tolerance must be a finite number > 0");
  if (!(std::isfinite(p.margin) && p.margin >= 0))
    throw ParameterError("visibility filter: the margin must be a finite number >= 0");
  if (p.min_rays < 1) throw ParameterError("visibility filter: min_rays must be at least 1");
  if (p.support_neighbors < 0 ||
      (p.support_neighbors > 0 && !(std::isfinite(p.support_radius) && p.support_radius > 0)))
    throw ParameterError(
        "visibility filter: support needs support_neighbors >= 0 and a finite support_radius > "
        "0");
}

/// The start of every point's ray: its keyframe (attribute), else the nearest keyframe.
std::vector<Eigen::Vector3d> ray_origins(const PointCloud& cloud, const Trajectory& kf,
                                         const VisibilityParams& p, VisibilityResult& r) {
  const std::size_t n = cloud.size();
  std::vector<Eigen::Vector3d> o(n);
  if (const Attribute* a = cloud.find_attribute(p.attribute)) {
    for (std::size_t i = 0; i < n; ++i) {
      const double k = a->values[i];
      if (!(k >= 0) || k >= static_cast<double>(kf.size()) || k != std::floor(k))
        throw InputError("visibility filter: point " + std::to_string(i) + " has " + p.attribute +
                         " = " + std::to_string(k) + ", expected a keyframe index in 0.." +
                         std::to_string(kf.size() - 1));
      o[i] = kf.positions[static_cast<std::size_t>(k)];
    }
    r.origin_from_attribute = n;
    return o;
  }
  std::vector<Eigen::Vector3f> cams;
  cams.reserve(kf.size());
  for (const auto& c : kf.positions) cams.push_back(c.cast<float>());
  const search::KdTree tree(cams);
  p.parallel.for_range(n, 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t idx = 0;
      double d2 = 0;
      tree.nearest(cloud.positions[i], &idx, &d2);
      o[i] = kf.positions[idx];
    }
  });
  r.origin_from_nearest = n;
  return o;
}

}  // namespace

VisibilityResult visibility_filter(const PointCloud& cloud, const Trajectory& kf,
                                   const VisibilityParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  check(p);
  if (kf.empty()) throw InputError("visibility filter: the keyframe trajectory is empty");
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t n = cloud.size();
  VisibilityResult r;
  r.rays_through.assign(n, 0);
  if (n == 0) return r;
  const std::vector<Eigen::Vector3d> origin = ray_origins(cloud, kf, p, r);

  // The grid spans the points and the ray origins; cells at least twice the tolerance.
  Eigen::Vector3d lo = cloud.positions[0].cast<double>(), hi = lo;
  for (std::size_t i = 0; i < n; ++i) {
    lo = lo.cwiseMin(cloud.positions[i].cast<double>()).cwiseMin(origin[i]);
    hi = hi.cwiseMax(cloud.positions[i].cast<double>()).cwiseMax(origin[i]);
  }
  const search::CellGrid grid(std::span<const Eigen::Vector3f>(cloud.positions), 2 * p.tolerance,
                              std::max<std::size_t>(8 * n, std::size_t{1} << 22), lo, hi,
                              p.parallel);
  const double h = grid.cell_size();
  r.cell_size = h;
  // Samples every h/4 along a ray: a point within the tolerance (<= h/2) of the ray is within
  // h/2 + h/8 < h of a sample, so in the 27 cells around the sample's cell.
  const double step = h / 4;
  double steps = 0;
  for (std::size_t i = 0; i < n; ++i)
    steps +=
        std::max(0.0, (cloud.positions[i].cast<double>() - origin[i]).norm() - p.margin) / step;
  if (steps > 2e9)
    throw ParameterError("visibility filter: the rays would take " + std::to_string(steps) +
                         " grid steps (more than 2e9): the tolerance " +
                         std::to_string(p.tolerance) +
                         " is too small for the cloud's extent; raise it");

  std::vector<char> casts(n, 1);
  if (p.support_neighbors > 0) {
    const search::KdTree tree(cloud);
    const auto need = static_cast<std::size_t>(p.support_neighbors) + 1;  // the point itself
    p.parallel.for_range(n, 256, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i)
        casts[i] = tree.radius_count(cloud.positions[i], p.support_radius, need) >= need;
    });
    r.unsupported = static_cast<std::size_t>(std::count(casts.begin(), casts.end(), 0));
  }
  const double tol2 = p.tolerance * p.tolerance;
  std::vector<std::atomic<std::uint32_t>> through(n);
  for (auto& a : through) a.store(0, std::memory_order_relaxed);
  p.parallel.for_range(n, 64, [&](std::size_t b, std::size_t e) {
    std::vector<std::uint32_t> hits;
    for (std::size_t i = b; i < e; ++i) {
      const Eigen::Vector3d o = origin[i];
      const Eigen::Vector3d d = cloud.positions[i].cast<double>() - o;
      const double L = d.norm(), reach = L - p.margin;
      if (!(reach > 0) || !casts[i]) continue;
      const Eigen::Vector3d dir = d / L;
      hits.clear();
      std::array<std::int64_t, 3> last{-1, -1, -1};
      const auto samples = static_cast<std::size_t>(std::ceil(reach / step));
      for (std::size_t s = 0; s <= samples; ++s) {
        const Eigen::Vector3d x = o + dir * std::min(static_cast<double>(s) * step, reach);
        const auto c = grid.cell_of(x.cast<float>());
        if (c == last) continue;
        last = c;
        grid.for_each_run(c[0], c[1], c[2], 1, [&](std::uint32_t rb, std::uint32_t re) {
          for (std::uint32_t j = rb; j < re; ++j) {
            const std::uint32_t q = grid.order[j];
            if (q == i) continue;
            const Eigen::Vector3d v(static_cast<double>(grid.xs[j]) - o.x(),
                                    static_cast<double>(grid.ys[j]) - o.y(),
                                    static_cast<double>(grid.zs[j]) - o.z());
            const double depth = v.dot(dir);
            if (!(depth > 0 && depth < reach)) continue;
            if ((v - depth * dir).squaredNorm() <= tol2) hits.push_back(q);
          }
        });
      }
      std::sort(hits.begin(), hits.end());
      hits.erase(std::unique(hits.begin(), hits.end()), hits.end());
      for (std::uint32_t q : hits) through[q].fetch_add(1, std::memory_order_relaxed);
    }
  });
  r.rays = n;
  for (std::size_t i = 0; i < n; ++i) {
    r.rays_through[i] = through[i].load(std::memory_order_relaxed);
    (r.rays_through[i] >= static_cast<std::uint32_t>(p.min_rays) ? r.removed : r.kept)
        .push_back(static_cast<std::uint32_t>(i));
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace slampost::filters
