#include "slampost/filters/outlier.hpp"

#include <algorithm>
#include <chrono>
#include <optional>
#include <cmath>
#include <limits>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"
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
    if (keep) r.kept[a++] = static_cast<std::uint32_t>(i);
    else r.removed[b++] = static_cast<std::uint32_t>(i);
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


// Tuning of the grid k-NN kernel (measured on 1M uniform points, k = 50; docs/BENCHMARKS.md):
// cells 1.15 median k-NN radii wide make the 27-cell block exact for ~99 % of the points; the
// previous point's (k+1)-th distance, grown 10 %, is a threshold that usually keeps k+1
// candidates, and is grown by 30 % while it does not.
constexpr double kCellOverRadius = 1.15;
constexpr std::int64_t kRing = 1;
constexpr double kHintGrow = 1.1;
constexpr double kRetryGrow = 1.3;

/// Exact mean distance to the k nearest other points, from the cell grid: candidates are the
/// points of the block of cells within `ring` of the query's cell; the result is exact when the
/// (k+1)-th smallest distance (the query itself is the first, at 0) does not exceed the block's
/// clearance. Returns false when it does not (or the block holds too few points).
struct GridMeanDistance {
  GridMeanDistance(const search::CellGrid& g, std::size_t k_) : grid(g), k(k_) {}
  const search::CellGrid& grid;
  std::size_t k;
  // The candidate block, copied contiguously (one vectorised distance loop per query).
  std::vector<float> bx, by, bz;
  std::size_t total = 0;
  std::vector<float> fdist;          // float squared distances of the candidates
  std::vector<std::uint32_t> surv;   // candidates under the float threshold
  std::vector<double> sel;           // exact squared distances under the threshold

  /// Loads the points of the block of cells within `ring` of cell c, in run order.
  void load(const std::array<std::int64_t, 3>& c, std::int64_t ring) {
    total = 0;
    grid.for_each_run(c[0], c[1], c[2], ring, [&](std::uint32_t b, std::uint32_t e) { total += e - b; });
    if (bx.size() < total) {
      for (auto* v : {&bx, &by, &bz, &fdist}) v->resize(total * 2);
      surv.resize(total * 2);
      sel.resize(total * 2);
    }
    std::size_t o = 0;
    grid.for_each_run(c[0], c[1], c[2], ring, [&](std::uint32_t b, std::uint32_t e) {
      std::copy(grid.xs.begin() + b, grid.xs.begin() + e, bx.begin() + static_cast<std::ptrdiff_t>(o));
      std::copy(grid.ys.begin() + b, grid.ys.begin() + e, by.begin() + static_cast<std::ptrdiff_t>(o));
      std::copy(grid.zs.begin() + b, grid.zs.begin() + e, bz.begin() + static_cast<std::ptrdiff_t>(o));
      o += e - b;
    });
  }

  /// Ring-`ring` block around cell c. hint2: a guess of the (k+1)-th squared distance, updated
  /// on return with the (k+1)-th squared distance among the block's points (an upper bound of
  /// the true one) whenever the block holds k+1 points, even when the result is not exact.
  bool operator()(const Eigen::Vector3f& q, const std::array<std::int64_t, 3>& c, std::int64_t ring, double& hint2, double& mean) {
    load(c, ring);
    return solve(q, grid.block_clearance(q, c[0], c[1], c[2], ring), hint2, mean);
  }

  /// The query against the loaded block, whose clearance around q is `clear`.
  bool solve(const Eigen::Vector3f& q, double clear, double& hint2, double& mean) {
    if (total < k + 1) return false;
    // 1. Float distances of every candidate (SIMD).
    const float fx = q.x(), fy = q.y(), fz = q.z();
    const float* X = bx.data();
    const float* Y = by.data();
    const float* Z = bz.data();
    float* F = fdist.data();
    for (std::size_t j = 0; j < total; ++j) {
      const float dx = fx - X[j], dy = fy - Y[j], dz = fz - Z[j];
      F[j] = dx * dx + dy * dy + dz * dz;
    }
    // 2. Branch-free compaction of the candidates under a float threshold that most likely
    //    keeps k+1 of them (the previous query's (k+1)-th distance, widened; widened further
    //    until it does). The float threshold is padded so rounding cannot drop a point whose
    //    exact distance is under t2. 3. Exact double distances of the survivors.
    double t2 = hint2 > 0 ? hint2 * kHintGrow : std::numeric_limits<double>::infinity();
    const double qx = q.x(), qy = q.y(), qz = q.z();
    std::size_t m = 0;
    for (int attempt = 0;; ++attempt) {
      const float ft = t2 == std::numeric_limits<double>::infinity() ? std::numeric_limits<float>::infinity()
                                                                    : static_cast<float>(t2 * (1.0 + 1e-5)) + 1e-37f;
      std::size_t ns = 0;
      std::uint32_t* S = surv.data();
      for (std::size_t j = 0; j < total; ++j) {
        S[ns] = static_cast<std::uint32_t>(j);
        ns += F[j] <= ft;
      }
      m = 0;
      for (std::size_t j = 0; j < ns; ++j) {
        const std::uint32_t i = S[j];
        const double dx = qx - static_cast<double>(X[i]), dy = qy - static_cast<double>(Y[i]), dz = qz - static_cast<double>(Z[i]);
        const double d = dx * dx + dy * dy + dz * dz;
        sel[m] = d;
        m += d <= t2;
      }
      if (m >= k + 1) break;
      t2 = attempt < 3 ? t2 * kRetryGrow : std::numeric_limits<double>::infinity();
    }
    return finish(q, clear, m, hint2, mean);
  }

  bool finish(const Eigen::Vector3f&, double clear, std::size_t m, double& hint2, double& mean) {
    std::nth_element(sel.begin(), sel.begin() + static_cast<std::ptrdiff_t>(k), sel.begin() + static_cast<std::ptrdiff_t>(m));
    const double kth2 = sel[k];
    hint2 = kth2;
    if (!(clear >= 0) || kth2 > clear * clear) return false;
    // The k+1 smallest include the query itself at distance 0: dropping one 0 leaves exactly
    // the k nearest other points (exact duplicates of the query are kept at 0).
    double sum = 0.0;
    for (std::size_t j = 0; j <= k; ++j) sum += std::sqrt(sel[j]);
    mean = sum / static_cast<double>(k);
    return true;
  }
};

/// Mean k-NN distances of every point. Uses the cell grid where it is exact and the kd-tree for
/// the rest (sparse regions, far outliers, tiny clouds). The work per point and the order of
/// every sum depend only on the data, never on the thread count.
std::vector<double> mean_knn_distances(const PointCloud& cloud, std::size_t k, const Parallel& par) {
  const std::size_t n = cloud.size();
  std::vector<double> md;
  resize_huge(md, n);
  std::vector<char> done(n, 0);
  std::optional<search::KdTree> tree;
  bool speculative_tree = false;
  if (n > 4 * (k + 1) && n >= 256) {
    // 1. Estimate the k-NN radius on a deterministic sample with a first, coarse grid.
    // The grids span a robust box (0.1 % quantiles per axis) so that far outliers, clamped into
    // the border cells, do not stretch the cells; in double, so that huge coordinates cannot
    // overflow.
    const auto [blo, bhi] = search::robust_bounds(cloud.positions);
    const Eigen::Vector3d e = bhi - blo;
    const double diag = std::max(e.norm(), 1e-30);
    const double vol = std::max(e.x() * e.y() * e.z(), std::pow(diag * 1e-3, 3));
    const double h0 = std::cbrt(vol * static_cast<double>(k + 1) / static_cast<double>(n));
    std::vector<double> radii;
    if (std::isfinite(h0) && h0 > 0) {
      const search::CellGrid g0(cloud.positions, h0, 2 * n + 64, blo, bhi);
      GridMeanDistance f{g0, k};
      const std::size_t samples = std::min<std::size_t>(n, 512);
      for (std::size_t s = 0; s < samples; ++s) {
        const std::size_t i = s * n / samples;
        double hint = 0, mean = 0;
        const auto c = g0.cell_of(cloud.positions[i]);
        for (std::int64_t ring = 1; ring <= 4; ++ring)
          if (f(cloud.positions[i], c, ring, hint, mean)) {
            radii.push_back(std::sqrt(hint));
            break;
          }
      }
    }
    if (radii.size() >= 16) {
      std::nth_element(radii.begin(), radii.begin() + static_cast<std::ptrdiff_t>(radii.size() / 2), radii.end());
      const double r_med = radii[radii.size() / 2];
      if (r_med > diag * 1e-9 && std::isfinite(r_med)) {
        // 2. The real grid: cells about one k-NN radius wide, so the 27-cell block around a
        //    point usually contains its k nearest neighbours.
        const search::CellGrid g(cloud.positions, kCellOverRadius * r_med, 4 * n + 64, blo, bhi);
        // Points the grid cannot answer exactly go to a kd-tree. When the sample says there
        // will be some (sparse outliers), the tree is built while the grid pass runs.
        {
          GridMeanDistance f{g, k};
          std::size_t fails = 0;
          const std::size_t samples = std::min<std::size_t>(n, 512);
          for (std::size_t s = 0; s < samples; ++s) {
            const std::size_t i = s * n / samples;
            double hint = r_med * r_med, mean = 0;
            const auto c = g.cell_of(cloud.positions[i]);
            fails += !(f(cloud.positions[i], c, kRing, hint, mean) || f(cloud.positions[i], c, kRing + 1, hint, mean));
          }
          speculative_tree = fails >= 2;
        }
        auto grid_pass = [&] {
          par.for_range(g.cells(), 64, [&](std::size_t cb, std::size_t ce) {
            GridMeanDistance f{g, k};
            const auto dims = g.dims();
            for (std::size_t cell = cb; cell < ce; ++cell) {
              if (g.start(cell) == g.start(cell + 1)) continue;
              const auto ci = static_cast<std::int64_t>(cell);
              const std::array<std::int64_t, 3> c{ci % dims[0], (ci / dims[0]) % dims[1], ci / (dims[0] * dims[1])};
              double hint = r_med * r_med;
              f.load(c, kRing);
              for (std::uint32_t sl = g.start(cell); sl < g.start(cell + 1); ++sl) {
                const std::uint32_t i = g.order[sl];
                const Eigen::Vector3f& q = cloud.positions[i];
                double mean;
                // The cell's block (loaded once for all its points) usually suffices; the next
                // ring catches points near a cell face.
                bool ok = f.solve(q, g.block_clearance(q, c[0], c[1], c[2], kRing), hint, mean);
                if (!ok) {
                  const double h1 = hint;
                  ok = f(q, c, kRing + 1, hint, mean);
                  hint = h1;
                  f.load(c, kRing);
                }
                if (ok) {
                  md[i] = mean;
                  done[i] = 1;
                }
              }
            }
          });
        };
        if (speculative_tree) par.invoke([&] { tree.emplace(cloud); }, grid_pass);
        else grid_pass();
      }
    }
  }
  std::vector<std::uint32_t> rest;
  for (std::size_t i = 0; i < n; ++i)
    if (!done[i]) rest.push_back(static_cast<std::uint32_t>(i));
  if (rest.empty()) return md;
  if (!tree) tree.emplace(cloud);
  par.for_range(rest.size(), 256, [&](std::size_t b, std::size_t e) {
    std::vector<std::uint32_t> idx(k + 1);
    std::vector<double> d(k + 1);
    for (std::size_t r = b; r < e; ++r) {
      const std::uint32_t i = rest[r];
      const std::size_t c = tree->knn(cloud.positions[i], k + 1, idx.data(), d.data());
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
      md[i] = used ? sum / static_cast<double>(used) : 0.0;
    }
  });
  return md;
}

/// min(number of points within r of each point, stop) including the point itself, from a grid
/// of cells at least r wide (so the 27-cell block always holds every neighbour).
std::vector<std::uint32_t> radius_counts(const PointCloud& cloud, double r, std::size_t stop, const Parallel& par) {
  const std::size_t n = cloud.size();
  std::vector<std::uint32_t> cnt(n, 0);
  if (n == 0) return cnt;
  const auto [blo, bhi] = search::robust_bounds(cloud.positions);
  const search::CellGrid g(cloud.positions, r * (1.0 + 1e-6), 4 * n + 64, blo, bhi);
  const double r2 = r * r;
  par.for_range(g.cells(), 64, [&](std::size_t cb, std::size_t ce) {
    for (std::size_t cell = cb; cell < ce; ++cell) {
      for (std::uint32_t sl = g.start(cell); sl < g.start(cell + 1); ++sl) {
        const std::uint32_t i = g.order[sl];
        const Eigen::Vector3f& q = cloud.positions[i];
        const double qx = q.x(), qy = q.y(), qz = q.z();
        const auto c = g.cell_of(q);
        std::size_t found = 0;
        g.for_each_run(c[0], c[1], c[2], 1, [&](std::uint32_t b, std::uint32_t e) {
          for (std::uint32_t j = b; j < e && found < stop; ++j) {
            const double dx = qx - static_cast<double>(g.xs[j]), dy = qy - static_cast<double>(g.ys[j]), dz = qz - static_cast<double>(g.zs[j]);
            found += dx * dx + dy * dy + dz * dz <= r2;
          }
        });
        cnt[i] = static_cast<std::uint32_t>(std::min(found, stop));
      }
    }
  });
  return cnt;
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
  if (p.k < 1) throw ParameterError("statistical filter: k must be >= 1, got " + std::to_string(p.k));
  if (!std::isfinite(p.std_mul)) throw ParameterError("statistical filter: std multiplier must be finite");
  const auto t0 = std::chrono::steady_clock::now();
  StatisticalResult r;
  const std::size_t n = cloud.size();
  if (n == 0) return r;
  r.mean_distances = mean_knn_distances(cloud, static_cast<std::size_t>(p.k), p.parallel);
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
  if (!(p.radius > 0.0) || !std::isfinite(p.radius)) throw ParameterError("radius filter: radius must be a finite number > 0");
  if (p.min_neighbors < 0) throw ParameterError("radius filter: min neighbours must be >= 0, got " + std::to_string(p.min_neighbors));
  const auto t0 = std::chrono::steady_clock::now();
  RadiusResult r;
  const std::size_t n = cloud.size();
  r.neighbor_counts.assign(n, 0);
  std::vector<char> inlier(n, 0);
  if (n > 0) {
    const std::size_t b = static_cast<std::size_t>(p.min_neighbors);
    // The point itself is always within the radius: count up to b+1 including it.
    const std::vector<std::uint32_t> c = radius_counts(cloud, p.radius, b + 1, p.parallel);
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint32_t others = c[i] > 0 ? c[i] - 1 : 0;
      r.neighbor_counts[i] = others;
      inlier[i] = others >= b;
    }
  }
  split_by(inlier, p.negative, r);
  r.seconds = since(t0);
  return r;
}

}  // namespace slampost::filters
