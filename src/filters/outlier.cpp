#include "slampost/filters/outlier.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <string>

#include "../search/float_bound.hpp"
#include "../search/lane_table.hpp"
#include "knn_mean.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"
#include "slampost/core/random.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::filters {
namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void split_by(const std::vector<char>& inlier, bool negative, FilterResult& r) {
  std::size_t kept = 0;
  for (char c : inlier) kept += (c != 0) != negative;
  r.kept.clear();
  r.removed.clear();
  resize_huge(r.kept, kept);
  resize_huge(r.removed, inlier.size() - kept);
  std::size_t a = 0, b = 0;
  for (std::size_t i = 0; i < inlier.size(); ++i) {
    const bool keep = (inlier[i] != 0) != negative;
    if (keep)
      r.kept[a++] = static_cast<std::uint32_t>(i);
    else
      r.removed[b++] = static_cast<std::uint32_t>(i);
  }
}

/// Runs `run` on the cloud with exact duplicates collapsed (Duplicates::Merge) and maps the
/// result back to input indices; `expand` copies per-point values from representatives.
template <class R, class Run, class Expand>
R with_duplicates(const PointCloud& cloud, Duplicates mode, Run&& run, Expand&& expand) {
  if (mode == Duplicates::Keep) return run(cloud);
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<std::uint32_t> rep = duplicate_representatives(cloud);
  const std::size_t n = cloud.size();
  std::vector<std::uint32_t> uniq, slot(n, UINT32_MAX);
  for (std::size_t i = 0; i < n; ++i)
    if (rep[i] == i) {
      slot[i] = static_cast<std::uint32_t>(uniq.size());
      uniq.push_back(static_cast<std::uint32_t>(i));
    }
  PointCloud u;
  u.positions.reserve(uniq.size());
  for (auto i : uniq) u.positions.push_back(cloud.positions[i]);
  R ru = run(u);
  R r = ru;
  r.kept.clear();
  r.removed.clear();
  std::vector<char> keep(n, 0);
  for (auto k : ru.kept) keep[uniq[k]] = 1;
  for (std::size_t i = 0; i < n; ++i) {
    if (rep[i] != i) r.merged.push_back(static_cast<std::uint32_t>(i));
    (keep[i] ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
  }
  expand(
      ru, r, [&](std::size_t i) { return slot[rep[i]]; }, n);
  r.seconds = since(t0);
  return r;
}

/// min(number of points within r of each point, stop) including the point itself, from a grid
/// of cells at least r wide (so the 27-cell block always holds every neighbour).
/// Writes cnt[i] for every point (cnt.size() == cloud.size()).
void radius_counts(const PointCloud& cloud, double r, std::size_t stop, const Parallel& par,
                   std::vector<std::uint32_t>& cnt) {
  const std::size_t n = cloud.size();
  if (n == 0) return;
  const auto [blo, bhi] = search::robust_bounds(cloud.positions, 0.001, par);
  const search::CellGrid g(cloud.positions, r * (1.0 + 1e-6), 4 * n + 64, blo, bhi, par);
  const double r2 = r * r;
  const auto dims = g.dims();
  par.for_range(g.cells(), 64, [&](std::size_t cb, std::size_t ce) {
    for (std::size_t cell = cb; cell < ce; ++cell) {
      if (g.start(cell) == g.start(cell + 1)) continue;
      // The block's runs, once per cell: the cell itself, its two x-neighbours, the 4 runs
      // along x that share a face with it, then the 4 corner runs, so that most points reach
      // `stop` after few candidates.
      const auto ci = static_cast<std::int64_t>(cell);
      const std::int64_t cx = ci % dims[0], cy = (ci / dims[0]) % dims[1],
                         cz = ci / (dims[0] * dims[1]);
      const std::int64_t x0 = std::max<std::int64_t>(cx - 1, 0),
                         x1 = std::min<std::int64_t>(cx + 1, dims[0] - 1);
      std::array<std::uint32_t, 22> run{};
      const std::uint32_t c0 = g.start(cell), c1 = g.start(cell + 1);
      run[0] = c0;
      run[1] = c1;
      run[2] = g.start(g.key(x0, cy, cz));
      run[3] = c0;
      run[4] = c1;
      run[5] = g.start(g.key(x1, cy, cz) + 1);
      std::size_t nr = 3;
      static constexpr int kOrder[8][2] = {{-1, 0},  {1, 0},  {0, -1}, {0, 1},
                                           {-1, -1}, {1, -1}, {-1, 1}, {1, 1}};
      for (const auto& o : kOrder) {
        const std::int64_t y = cy + o[0], z = cz + o[1];
        if (y < 0 || y >= dims[1] || z < 0 || z >= dims[2]) continue;
        run[2 * nr] = g.start(g.key(x0, y, z));
        run[2 * nr + 1] = g.start(g.key(x1, y, z) + 1);
        ++nr;
      }
      for (std::uint32_t sl = c0; sl < c1; ++sl) {
        const std::uint32_t i = g.order[sl];
        const double qx = g.xs[sl], qy = g.ys[sl], qz = g.zs[sl];  // sorted copy: no cache miss
        std::size_t found = 0;
        for (std::size_t u = 0; u < nr && found < stop; ++u)
          for (std::uint32_t j = run[2 * u], e = run[2 * u + 1]; j < e && found < stop; ++j) {
            const double dx = qx - static_cast<double>(g.xs[j]),
                         dy = qy - static_cast<double>(g.ys[j]),
                         dz = qz - static_cast<double>(g.zs[j]);
            found += dx * dx + dy * dy + dz * dz <= r2;
          }
        cnt[i] = static_cast<std::uint32_t>(std::min(found, stop));
      }
    }
  });
}

}  // namespace

std::vector<std::uint32_t> duplicate_representatives(const PointCloud& cloud) {
  const std::size_t n = cloud.size();
  std::vector<std::uint32_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = static_cast<std::uint32_t>(i);
  const auto& P = cloud.positions;
  auto less = [&](std::uint32_t a, std::uint32_t b) {
    if (P[a].x() != P[b].x()) return P[a].x() < P[b].x();
    if (P[a].y() != P[b].y()) return P[a].y() < P[b].y();
    if (P[a].z() != P[b].z()) return P[a].z() < P[b].z();
    return a < b;
  };
  std::sort(order.begin(), order.end(), less);
  std::vector<std::uint32_t> rep(n);
  for (std::size_t j = 0; j < n; ++j) {
    const std::uint32_t i = order[j];
    rep[i] = (j > 0 && P[order[j - 1]] == P[i]) ? rep[order[j - 1]] : i;
  }
  return rep;
}

StatisticalResult statistical_outlier_removal(const PointCloud& cloud, const StatisticalParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  if (p.duplicates == Duplicates::Merge) {
    StatisticalParams q = p;
    q.duplicates = Duplicates::Keep;
    return with_duplicates<StatisticalResult>(
        cloud, p.duplicates, [&](const PointCloud& c) { return statistical_outlier_removal(c, q); },
        [](const StatisticalResult& ru, StatisticalResult& r, auto slot_of, std::size_t n) {
          r.mean_distances.assign(n, 0.0);
          for (std::size_t i = 0; i < n; ++i) r.mean_distances[i] = ru.mean_distances[slot_of(i)];
        });
  }
  if (p.k < 1)
    throw ParameterError("statistical filter: k must be >= 1, got " + std::to_string(p.k));
  if (!std::isfinite(p.std_mul))
    throw ParameterError("statistical filter: std multiplier must be finite");
  const auto t0 = std::chrono::steady_clock::now();
  StatisticalResult r;
  const std::size_t n = cloud.size();
  if (n == 0) return r;
  r.mean_distances = detail::mean_knn_distances(cloud, static_cast<std::size_t>(p.k), p.parallel);
  // Sequential sums: the same result for any thread count.
  double sum = 0.0, sq = 0.0;
  for (double d : r.mean_distances) {
    sum += d;
    sq += d * d;
  }
  const double N = static_cast<double>(n);
  r.mean = sum / N;
  const double var = n > 1 ? (sq - sum * sum / N) / (N - 1.0) : 0.0;
  r.stddev = std::sqrt(std::max(var, 0.0));
  r.threshold = r.mean + p.std_mul * r.stddev;
  std::vector<char> inlier(n);
  for (std::size_t i = 0; i < n; ++i) inlier[i] = r.mean_distances[i] <= r.threshold;
  split_by(inlier, p.negative, r);
  r.seconds = since(t0);
  return r;
}

RadiusResult radius_outlier_removal(const PointCloud& cloud, const RadiusParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  if (p.duplicates == Duplicates::Merge) {
    RadiusParams q = p;
    q.duplicates = Duplicates::Keep;
    return with_duplicates<RadiusResult>(
        cloud, p.duplicates, [&](const PointCloud& c) { return radius_outlier_removal(c, q); },
        [](const RadiusResult& ru, RadiusResult& r, auto slot_of, std::size_t n) {
          r.neighbor_counts.assign(n, 0);
          for (std::size_t i = 0; i < n; ++i) r.neighbor_counts[i] = ru.neighbor_counts[slot_of(i)];
        });
  }
  if (!(p.radius > 0.0) || !std::isfinite(p.radius))
    throw ParameterError("radius filter: radius must be a finite number > 0");
  if (p.min_neighbors < 0)
    throw ParameterError("radius filter: min neighbours must be >= 0, got " +
                         std::to_string(p.min_neighbors));
  const auto t0 = std::chrono::steady_clock::now();
  RadiusResult r;
  const std::size_t n = cloud.size();
  // Fresh buffers on huge pages: on virtual machines a 4 KiB page fault costs more than the
  // count it holds.
  resize_huge(r.neighbor_counts, n);
  std::vector<char> inlier;
  resize_huge(inlier, n);
  if (n > 0) {
    const std::size_t b = static_cast<std::size_t>(p.min_neighbors);
    // The point itself is always within the radius: count up to b+1 including it.
    radius_counts(cloud, p.radius, b + 1, p.parallel, r.neighbor_counts);
    for (std::size_t i = 0; i < n; ++i) {
      std::uint32_t& c = r.neighbor_counts[i];
      c = c > 0 ? c - 1 : 0;
      inlier[i] = c >= b;
    }
  }
  split_by(inlier, p.negative, r);
  r.seconds = since(t0);
  return r;
}

}  // namespace slampost::filters
