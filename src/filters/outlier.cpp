#include "slampost/filters/outlier.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::filters {
namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void split_by(const std::vector<char>& inlier, bool negative, FilterResult& r) {
  for (std::size_t i = 0; i < inlier.size(); ++i) {
    const bool keep = (inlier[i] != 0) != negative;
    (keep ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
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
  expand(ru, r, [&](std::size_t i) { return slot[rep[i]]; }, n);
  r.seconds = since(t0);
  return r;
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
  if (p.k < 1) throw ParameterError("statistical filter: k must be >= 1, got " + std::to_string(p.k));
  if (!std::isfinite(p.std_mul)) throw ParameterError("statistical filter: std multiplier must be finite");
  const auto t0 = std::chrono::steady_clock::now();
  StatisticalResult r;
  const std::size_t n = cloud.size();
  r.mean_distances.assign(n, 0.0);
  if (n == 0) return r;
  const search::KdTree tree(cloud);
  const std::size_t k = static_cast<std::size_t>(p.k);
  p.parallel.for_range(n, 512, [&](std::size_t b, std::size_t e) {
    std::vector<std::uint32_t> idx(k + 1);
    std::vector<double> d(k + 1);
    for (std::size_t i = b; i < e; ++i) {
      const std::size_t c = tree.knn(cloud.positions[i], k + 1, idx.data(), d.data());
      double sum = 0.0;
      std::size_t used = 0;
      bool self_skipped = false;
      for (std::size_t j = 0; j < c && used < k; ++j) {
        if (!self_skipped && idx[j] == i) {
          self_skipped = true;
          continue;
        }
        sum += std::sqrt(d[j]);
        ++used;
      }
      r.mean_distances[i] = used ? sum / static_cast<double>(used) : 0.0;
    }
  });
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
  if (!(p.radius > 0.0) || !std::isfinite(p.radius)) throw ParameterError("radius filter: radius must be a finite number > 0");
  if (p.min_neighbors < 0) throw ParameterError("radius filter: min neighbours must be >= 0, got " + std::to_string(p.min_neighbors));
  const auto t0 = std::chrono::steady_clock::now();
  RadiusResult r;
  const std::size_t n = cloud.size();
  r.neighbor_counts.assign(n, 0);
  std::vector<char> inlier(n, 0);
  if (n > 0) {
    const search::KdTree tree(cloud);
    const std::size_t b = static_cast<std::size_t>(p.min_neighbors);
    p.parallel.for_range(n, 512, [&](std::size_t lo, std::size_t hi) {
      for (std::size_t i = lo; i < hi; ++i) {
        // The point itself is always within the radius: count b+1 including it.
        const std::size_t c = tree.radius_count(cloud.positions[i], p.radius, b + 1);
        const std::size_t others = c > 0 ? c - 1 : 0;
        r.neighbor_counts[i] = static_cast<std::uint32_t>(others);
        inlier[i] = others >= b;
      }
    });
  }
  split_by(inlier, p.negative, r);
  r.seconds = since(t0);
  return r;
}

}  // namespace slampost::filters
