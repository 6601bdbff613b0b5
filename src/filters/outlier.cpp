#include "slampost/filters/outlier.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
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

/// The radius filter's grid: cells at least r wide, so the 27-cell block around a point's cell
/// always holds every point within r of it.
search::CellGrid radius_grid(const PointCloud& cloud, double r, const Parallel& par) {
  const auto [blo, bhi] = search::robust_bounds(cloud.positions, 0.001, par);
  return search::CellGrid(cloud.positions, r * (1.0 + 1e-6), 4 * cloud.size() + 64, blo, bhi, par);
}

/// min(number of points within r of each point, stop) including the point itself, from
/// radius_grid. Writes cnt[i] for every point (cnt.size() == cloud.size()).
void radius_counts(const PointCloud& cloud, double r, std::size_t stop, const Parallel& par,
                   std::vector<std::uint32_t>& cnt) {
  const std::size_t n = cloud.size();
  if (n == 0) return;
  const search::CellGrid g = radius_grid(cloud, r, par);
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

/// The statistical scores of a valid cloud for k >= 1.
StatisticalScores scores_of(const PointCloud& cloud, int k, const Parallel& par) {
  StatisticalScores s;
  const std::size_t n = cloud.size();
  if (n == 0) return s;
  s.mean_distances = detail::mean_knn_distances(cloud, static_cast<std::size_t>(k), par);
  // Sequential sums: the same result for any thread count.
  double sum = 0.0, sq = 0.0;
  for (double d : s.mean_distances) {
    sum += d;
    sq += d * d;
  }
  const double N = static_cast<double>(n);
  s.mean = sum / N;
  const double var = n > 1 ? (sq - sum * sum / N) / (N - 1.0) : 0.0;
  s.stddev = std::sqrt(std::max(var, 0.0));
  return s;
}

void check_k(int k) {
  if (k < 1) throw ParameterError("statistical filter: k must be >= 1, got " + std::to_string(k));
}

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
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
  check_k(p.k);
  if (!std::isfinite(p.std_mul))
    throw ParameterError("statistical filter: std multiplier must be finite");
  const auto t0 = std::chrono::steady_clock::now();
  StatisticalResult r;
  const std::size_t n = cloud.size();
  if (n == 0) return r;
  StatisticalScores s = scores_of(cloud, p.k, p.parallel);
  r.mean_distances = std::move(s.mean_distances);
  r.mean = s.mean;
  r.stddev = s.stddev;
  r.threshold = s.threshold(p.std_mul);
  std::vector<char> inlier(n);
  for (std::size_t i = 0; i < n; ++i) inlier[i] = r.mean_distances[i] <= r.threshold;
  split_by(inlier, p.negative, r);
  r.seconds = since(t0);
  return r;
}

std::vector<std::uint32_t> StatisticalScores::inliers(double std_mul) const {
  // The same expression and comparison as statistical_outlier_removal.
  const double t = threshold(std_mul);
  std::vector<std::uint32_t> k;
  k.reserve(mean_distances.size());
  for (std::size_t i = 0; i < mean_distances.size(); ++i)
    if (mean_distances[i] <= t) k.push_back(static_cast<std::uint32_t>(i));
  return k;
}

StatisticalScores statistical_scores(const PointCloud& cloud, const StatisticalScoreParams& p) {
  cloud.validate();
  check_k(p.k);
  return scores_of(cloud, p.k, p.parallel);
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

std::size_t RadiusNeighbors::count(std::size_t i, double r) const {
  const double r2 = r * r;  // as radius_outlier_removal
  const auto b = sq_dists.begin() + static_cast<std::ptrdiff_t>(offsets[i]);
  const auto e = sq_dists.begin() + static_cast<std::ptrdiff_t>(offsets[i + 1]);
  const auto within = static_cast<std::size_t>(std::upper_bound(b, e, r2) - b);
  return within > 0 ? within - 1 : 0;  // the point itself is the first entry, at 0
}

std::vector<std::uint32_t> RadiusNeighbors::inliers(double r, int b) const {
  if (!(r > 0) || r > max_radius)
    throw ParameterError("radius neighbours: radius " + num(r) + " outside (0, " + num(max_radius) +
                         "]");
  if (b < 0 || b > max_neighbors)
    throw ParameterError("radius neighbours: min neighbours " + std::to_string(b) +
                         " outside [0, " + std::to_string(max_neighbors) + "]");
  std::vector<std::uint32_t> k;
  const std::size_t n = offsets.empty() ? 0 : offsets.size() - 1;
  k.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    if (count(i, r) >= static_cast<std::size_t>(b)) k.push_back(static_cast<std::uint32_t>(i));
  return k;
}

RadiusNeighbors radius_neighbors(const PointCloud& cloud, const RadiusNeighborParams& p) {
  cloud.validate();
  if (!(p.max_radius > 0.0) || !std::isfinite(p.max_radius))
    throw ParameterError("radius neighbours: max radius must be a finite number > 0");
  if (p.max_neighbors < 0) throw ParameterError("radius neighbours: max neighbours must be >= 0");
  RadiusNeighbors s;
  s.max_radius = p.max_radius;
  s.max_neighbors = p.max_neighbors;
  const std::size_t n = cloud.size();
  const std::size_t w = static_cast<std::size_t>(p.max_neighbors) + 1;
  s.offsets.assign(n + 1, 0);
  if (n == 0) return s;
  // radius_counts' grid scan, keeping the w smallest squared distances of each point, sorted.
  std::vector<double> slots(n * w);
  std::vector<std::uint32_t> lens(n, 0);
  const search::CellGrid g = radius_grid(cloud, p.max_radius, p.parallel);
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
  return s;
}

}  // namespace slampost::filters
