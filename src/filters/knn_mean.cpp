// The statistical filter's k-NN pass: the mean distance of every point to its k nearest
// neighbours, from a grid sized by an estimated k-NN radius, with a kd-tree for the points the
// grid cannot prove.
#include "knn_mean.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>

#include "../search/float_bound.hpp"
#include "knn_kernels.hpp"
#include "slampost/core/memory.hpp"
#include "slampost/core/random.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::filters::detail {

namespace {

// Tuning of the grid k-NN kernel (measured on 1M uniform points, k = 50; docs/BENCHMARKS.md):
// cells 1.15 median k-NN radii wide make the 27-cell block exact for ~99 % of the points; the
// previous point's (k+1)-th distance, grown 10 %, is a threshold that usually keeps k+1
// candidates, and is grown by 30 % while it does not.
constexpr double kCellOverRadius = 1.15;
constexpr std::int64_t kRing = 1;
constexpr double kHintGrow = 1.1;
constexpr double kRetryGrow = 1.3;
// finish(): the survivors are split at the previous query's (k+1)-th squared distance and, when
// more than k+1 are at or under it, those again at 0.9 of it (measured on the same clouds, 1 M
// points: first split at 0.95 or 1.0 of it equally fast, 0.9 and 1.05 slower; second split at
// 0.9 faster than at 0.94 or 0.97).
constexpr double kLowSplit = 0.9;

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
  std::vector<std::uint32_t> surv;  // candidates under the float threshold
  std::vector<double> sel;          // exact squared distances under the threshold
  std::vector<double> sel_hi;       // finish(): those of them above the pivot

  /// Loads the points of the block of cells within `ring` of cell c, in run order.
  void load(const std::array<std::int64_t, 3>& c, std::int64_t ring) {
    total = 0;
    grid.for_each_run(c[0], c[1], c[2], ring,
                      [&](std::uint32_t b, std::uint32_t e) { total += e - b; });
    if (bx.size() < total) {
      for (auto* v : {&bx, &by, &bz}) v->resize(total * 2);
      surv.resize(total * 2 + 4);  // compact_within writes up to 3 slots past its count
      sel.resize(total * 2);
      sel_hi.resize(total * 2);
    }
    std::size_t o = 0;
    grid.for_each_run(c[0], c[1], c[2], ring, [&](std::uint32_t b, std::uint32_t e) {
      std::copy(grid.xs.begin() + b, grid.xs.begin() + e,
                bx.begin() + static_cast<std::ptrdiff_t>(o));
      std::copy(grid.ys.begin() + b, grid.ys.begin() + e,
                by.begin() + static_cast<std::ptrdiff_t>(o));
      std::copy(grid.zs.begin() + b, grid.zs.begin() + e,
                bz.begin() + static_cast<std::ptrdiff_t>(o));
      o += e - b;
    });
  }

  /// Ring-`ring` block around cell c. hint2: a guess of the (k+1)-th squared distance, updated
  /// on return with the (k+1)-th squared distance among the block's points (an upper bound of
  /// the true one) whenever the block holds k+1 points, even when the result is not exact.
  bool operator()(const Eigen::Vector3f& q, const std::array<std::int64_t, 3>& c, std::int64_t ring,
                  double& hint2, double& mean) {
    load(c, ring);
    return solve(q, grid.block_clearance(q, c[0], c[1], c[2], ring), hint2, mean);
  }

  /// The query against the loaded block, whose clearance around q is `clear`.
  bool solve(const Eigen::Vector3f& q, double clear, double& hint2, double& mean) {
    if (total < k + 1) return false;
    const float* X = bx.data();
    const float* Y = by.data();
    const float* Z = bz.data();
    // 1. The candidates whose float distance is under a float threshold that most likely
    //    keeps k+1 of them (the previous query's (k+1)-th distance, widened; widened further
    //    until it does), compacted without a branch. The float threshold is padded so rounding
    //    cannot drop a point whose exact distance is under t2. 2. Exact double distances of
    //    the survivors, split at the pivot (finish()).
    const double pivot = hint2 > 0 ? hint2 : 0.0;
    double t2 = hint2 > 0 ? hint2 * kHintGrow : std::numeric_limits<double>::infinity();
    const double qx = q.x(), qy = q.y(), qz = q.z();
    std::size_t n_lo = 0, n_hi = 0;
    for (int attempt = 0;; ++attempt) {
      const float ft = t2 == std::numeric_limits<double>::infinity()
                           ? std::numeric_limits<float>::infinity()
                           : static_cast<float>(t2 * (1.0 + 1e-5)) + 1e-37f;
      const std::uint32_t* S = surv.data();
      const std::size_t ns = compact_within(X, Y, Z, total, q, ft, surv.data());
      double* lo = sel.data();
      double* hi = sel_hi.data();
      n_lo = 0;
      n_hi = 0;
      for (std::size_t j = 0; j < ns; ++j) {
        const std::uint32_t i = S[j];
        const double dx = qx - static_cast<double>(X[i]), dy = qy - static_cast<double>(Y[i]),
                     dz = qz - static_cast<double>(Z[i]);
        const double d = dx * dx + dy * dy + dz * dz;
        lo[n_lo] = d;
        hi[n_hi] = d;
        n_lo += d <= pivot;
        n_hi += (d > pivot) & (d <= t2);
      }
      if (n_lo + n_hi >= k + 1) break;
      t2 = attempt < 3 ? t2 * kRetryGrow : std::numeric_limits<double>::infinity();
    }
    return finish(clear, pivot, n_lo, n_hi, hint2, mean);
  }

  /// The k+1 smallest of the survivors (at least k+1), their square roots summed. solve() has
  /// split them at a pivot, the previous query's (k+1)-th squared distance (neighbouring
  /// queries have nearly the same): sel[0, cl) at or under it, sel_hi[0, ch) above. So the
  /// selection usually runs on the dozen values next to the pivot (take_smallest), not on all
  /// of them. The order of the sums depends only on the data (the pivot is the previous query's
  /// result in the same cell), never on the thread count.
  bool finish(double clear, double pivot, std::size_t cl, std::size_t ch, double& hint2,
              double& mean) {
    double* lo = sel.data();
    double* hi = sel_hi.data();
    const std::size_t k1 = k + 1;
    std::size_t n_lo = cl, n_hi = 0;
    double kth2;
    if (cl > k1) {
      // Usually a few too many: split again just under the pivot and select among the few
      // between (in hi, unused here).
      const double pa = pivot * kLowSplit;
      std::size_t w = 0, nb = 0;
      for (std::size_t j = 0; j < cl; ++j) {
        const double v = lo[j];
        lo[w] = v;  // w <= j
        hi[nb] = v;
        w += v <= pa;
        nb += v > pa;
      }
      if (w > k1) {
        n_lo = k1;
        kth2 = take_smallest(lo, w, k1);
      } else {
        n_lo = w;
        n_hi = k1 - w;  // < nb
        if (n_hi > 0) {
          kth2 = take_smallest(hi, nb, n_hi);
        } else {
          kth2 = *std::max_element(lo, lo + w);
        }
      }
    } else if (cl == k1) {
      kth2 = *std::max_element(lo, lo + cl);
    } else {
      n_hi = k1 - cl;
      kth2 = take_smallest(hi, ch, n_hi);
    }
    hint2 = kth2;
    if (!(clear >= 0) || kth2 > clear * clear) return false;
    // The k+1 smallest include the query itself at distance 0: dropping one 0 leaves exactly
    // the k nearest other points (exact duplicates of the query are kept at 0).
    mean = (sqrt_sum(lo, n_lo) + sqrt_sum(hi, n_hi)) / static_cast<double>(k);
    return true;
  }
};

/// The kd-tree fallback of the statistical filter, built over the cell grid's sorted copy of
/// the points (structure of arrays, zero-copy): points close in space are close in memory, so
/// the tree's build and its searches touch few cache lines (over the input order, which is
/// often random, every visited point was a cache miss).
struct SoaDataset {
  const float* x;
  const float* y;
  const float* z;
  std::size_t n;
  std::size_t kdtree_get_point_count() const { return n; }
  float kdtree_get_pt(std::uint32_t i, std::size_t d) const {
    return d == 0 ? x[i] : d == 1 ? y[i] : z[i];
  }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
  /// Exact (double) squared distance from (qx, qy, qz) to point i.
  double sq_dist(double qx, double qy, double qz, std::uint32_t i) const {
    const double dx = qx - static_cast<double>(x[i]), dy = qy - static_cast<double>(y[i]),
                 dz = qz - static_cast<double>(z[i]);
    return dx * dx + dy * dy + dz * dz;
  }
  double sq_dist(const Eigen::Vector3f& q, std::uint32_t i) const {
    return sq_dist(q.x(), q.y(), q.z(), i);
  }
};
using SoaTree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, SoaDataset, float>,
                                        SoaDataset, 3, std::uint32_t>;

/// The k+1 smallest exact (double) squared distances to q, ascending, with their points.
/// nanoflann prunes and pre-filters in float, against search::detail::widen_float_bound of the
/// exact worst distance, so no point at or inside it is lost; acceptance is decided on the
/// exact distance. Sorted insertion
/// (one unpredictable branch per accepted point) rather than a heap (several per point).
/// `bound2`, when finite, is an exact squared distance within which at least k+1 points are
/// known to lie: the search prunes with it from the start.
class KnnSet {
 public:
  KnnSet(std::size_t k1, double* d2, std::uint32_t* idx, const SoaDataset& d,
         const Eigen::Vector3f& q, double bound2 = std::numeric_limits<double>::infinity())
      : k1_(k1),
        d2_(d2),
        idx_(idx),
        d_(&d),
        qx_(q.x()),
        qy_(q.y()),
        qz_(q.z()),
        worst_(search::detail::widen_float_bound(bound2)) {}
  std::size_t size() const { return n_; }
  bool full() const { return n_ == k1_; }
  float worstDist() const { return worst_; }
  bool addPoint(float, std::uint32_t i) {
    const double d = d_->sq_dist(qx_, qy_, qz_, i);
    std::size_t j = n_;
    if (j == k1_) {
      if (!(d < d2_[j - 1])) return true;
      --j;
    } else {
      ++n_;
    }
    for (; j > 0 && d2_[j - 1] > d; --j) {
      d2_[j] = d2_[j - 1];
      idx_[j] = idx_[j - 1];
    }
    d2_[j] = d;
    idx_[j] = i;
    if (n_ == k1_) worst_ = std::min(worst_, search::detail::widen_float_bound(d2_[k1_ - 1]));
    return true;
  }

 private:
  std::size_t k1_;
  std::size_t n_ = 0;
  double* d2_;
  std::uint32_t* idx_;
  const SoaDataset* d_;
  double qx_, qy_, qz_;
  float worst_;
};

/// Interleaves the low 21 bits of x, y, z (Morton order).
std::uint64_t morton3(std::uint64_t x, std::uint64_t y, std::uint64_t z) {
  auto spread = [](std::uint64_t v) {
    v &= 0x1fffff;
    v = (v | v << 32) & 0x1f00000000ffffull;
    v = (v | v << 16) & 0x1f0000ff0000ffull;
    v = (v | v << 8) & 0x100f00f00f00f00full;
    v = (v | v << 4) & 0x10c30c30c30c30c3ull;
    v = (v | v << 2) & 0x1249249249249249ull;
    return v;
  };
  return spread(x) | spread(y) << 1 | spread(z) << 2;
}

/// Mean k-NN distances of every point. Uses the cell grid where it is exact and the kd-tree for
/// the rest (sparse regions, far outliers, tiny clouds). The work per point and the order of
/// every sum depend only on the data, never on the thread count.
/// Phase 1 of mean_knn_distances: the k-NN radius, estimated with a coarse grid over a
/// subsample: on a random 1/s of the points, the radius that holds k/s other points is, in
/// expectation, the one that holds k of all the points, whatever the local dimension (surface or
/// volume). The subsample is picked by a hash of the index (deterministic; no pattern of the
/// input order, such as scan lines, can bias it), and 512 of its points are queried. 0 when the
/// estimate is unusable (too few answers, a degenerate cloud).
double estimate_knn_radius(const PointCloud& cloud, std::size_t k, const Eigen::Vector3d& blo,
                           const Eigen::Vector3d& bhi, const Parallel& par) {
  const std::size_t n = cloud.size();
  const Eigen::Vector3d e = bhi - blo;
  const double diag = std::max(e.norm(), 1e-30);
  const double vol = std::max(e.x() * e.y() * e.z(), std::pow(diag * 1e-3, 3));
  const std::size_t sub =
      std::clamp<std::size_t>((k + 1) / 6, 1, std::max<std::size_t>(1, n / 4096));
  const std::size_t k_sub = std::max<std::size_t>(1, (k + sub / 2) / sub);
  std::vector<Eigen::Vector3f> sample;
  if (sub > 1) {
    sample.reserve(n / sub + n / (4 * sub) + 16);
    for (std::size_t i = 0; i < n; ++i) {
      const std::uint64_t z = mix64((static_cast<std::uint64_t>(i) + 1) * Rng::kGolden);
      if (z % sub == 0) sample.push_back(cloud.positions[i]);
    }
  }
  const std::span<const Eigen::Vector3f> est =
      sub > 1 ? std::span<const Eigen::Vector3f>(sample)
              : std::span<const Eigen::Vector3f>(cloud.positions);
  const std::size_t m = est.size();
  const double h0 = std::cbrt(vol * static_cast<double>(k_sub + 1) / static_cast<double>(m));
  std::vector<double> radii;
  if (std::isfinite(h0) && h0 > 0 && m > 4 * (k_sub + 1)) {
    const search::CellGrid g0(est, h0, 2 * m + 64, blo, bhi, par);
    GridMeanDistance f{g0, k_sub};
    const std::size_t samples = std::min<std::size_t>(m, 512);
    for (std::size_t s = 0; s < samples; ++s) {
      const std::size_t i = s * m / samples;
      double hint = 0, mean = 0;
      const auto c = g0.cell_of(est[i]);
      for (std::int64_t ring = 1; ring <= 4; ++ring)
        if (f(est[i], c, ring, hint, mean)) {
          radii.push_back(std::sqrt(hint));
          break;
        }
    }
  }
  if (radii.size() < 16) return 0.0;
  std::nth_element(radii.begin(), radii.begin() + static_cast<std::ptrdiff_t>(radii.size() / 2),
                   radii.end());
  const double r_med = radii[radii.size() / 2];
  return r_med > diag * 1e-9 && std::isfinite(r_med) ? r_med : 0.0;
}

/// Whether the grid pass would be quadratic: each point scans its cell's block, so the work
/// grows with the sum of squared cell counts, which a cluster of identical points (vSLAM maps
/// have them) makes huge. Such clouds take the plain path, whose kd-tree indexes each position
/// once (the same distances).
bool quadratic_cells(const search::CellGrid& g, std::size_t n, std::size_t k) {
  double sq = 0;
  for (std::size_t c = 0; c < g.cells(); ++c) {
    const double m = g.start(c + 1) - g.start(c);
    sq += m * m;
  }
  return sq > 16.0 * static_cast<double>(n) * static_cast<double>(k + 1);
}

/// Whether some of 512 sample points need more than the grid's two rings (sparse outliers):
/// then the kd-tree for them is worth building while the grid pass runs.
bool expect_grid_misses(const search::CellGrid& g, const PointCloud& cloud, std::size_t k,
                        double r_med) {
  const std::size_t n = cloud.size();
  GridMeanDistance f{g, k};
  std::size_t fails = 0;
  const std::size_t samples = std::min<std::size_t>(n, 512);
  for (std::size_t s = 0; s < samples; ++s) {
    const std::size_t i = s * n / samples;
    double hint = r_med * r_med, mean = 0;
    const auto c = g.cell_of(cloud.positions[i]);
    fails += !(f(cloud.positions[i], c, kRing, hint, mean) ||
               f(cloud.positions[i], c, kRing + 1, hint, mean));
  }
  return fails >= 2;
}

/// Phase 2: every point whose k nearest neighbours the cell's block (or the next ring) proves;
/// md by input index, done by sorted slot.
void grid_pass(const search::CellGrid& g, std::size_t k, double r_med, const Parallel& par,
               std::vector<double>& md, std::vector<char>& done) {
  par.for_range(g.cells(), 64, [&](std::size_t cb, std::size_t ce) {
    GridMeanDistance f{g, k};
    GridMeanDistance f2{g, k};  // the next ring, so that f keeps the cell's block
    const auto dims = g.dims();
    for (std::size_t cell = cb; cell < ce; ++cell) {
      if (g.start(cell) == g.start(cell + 1)) continue;
      const auto ci = static_cast<std::int64_t>(cell);
      const std::array<std::int64_t, 3> c{ci % dims[0], (ci / dims[0]) % dims[1],
                                          ci / (dims[0] * dims[1])};
      double hint = r_med * r_med;
      f.load(c, kRing);
      const search::CellGrid::BlockBox box = g.block_box(c[0], c[1], c[2], kRing);
      bool next_known = false, next_loaded = false;
      std::size_t next_total = 0;
      for (std::uint32_t sl = g.start(cell); sl < g.start(cell + 1); ++sl) {
        // The query from the grid's sorted copy (the input order may be random).
        const Eigen::Vector3f q(g.xs[sl], g.ys[sl], g.zs[sl]);
        double mean;
        // The cell's block (loaded once for all its points) usually suffices; the next
        // ring catches points near a cell face.
        bool ok = f.solve(q, box.clearance(q), hint, mean);
        if (!ok) {
          // The next ring's block, loaded once per cell. Sparse points (outliers) have
          // fewer than k+1 points even there: counting them is cheaper than loading
          // the block to fail in solve().
          if (!next_known) {
            next_total = 0;
            g.for_each_run(c[0], c[1], c[2], kRing + 1,
                           [&](std::uint32_t b, std::uint32_t e) { next_total += e - b; });
            next_known = true;
          }
          if (next_total >= k + 1) {
            if (!next_loaded) {
              f2.load(c, kRing + 1);
              next_loaded = true;
            }
            double h1 = hint;
            ok = f2.solve(q, g.block_clearance(q, c[0], c[1], c[2], kRing + 1), h1, mean);
          }
        }
        if (ok) {
          md[g.order[sl]] = mean;
          done[sl] = 1;
        }
      }
    }
  });
}

/// Phase 3: the points the grid could not answer, from the kd-tree over the grid's sorted copy
/// (built here when the grid pass did not build it), in Morton order of their cells:
/// consecutive queries are close, so the previous query's k+1 neighbours give the next one a
/// tight starting bound.
void tree_pass(const search::CellGrid& g, std::size_t k, const SoaDataset& soa_data,
               std::optional<SoaTree>& soa_tree, const std::function<void()>& build_tree,
               const std::vector<char>& done, const Parallel& par, std::vector<double>& md) {
  const std::size_t n = done.size();
  const SoaDataset* soa = &soa_data;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> rest;
  for (std::uint32_t sl = 0; sl < n; ++sl)
    if (!done[sl]) {
      const auto c = g.cell_of(Eigen::Vector3f(g.xs[sl], g.ys[sl], g.zs[sl]));
      rest.emplace_back(morton3(static_cast<std::uint64_t>(c[0]), static_cast<std::uint64_t>(c[1]),
                                static_cast<std::uint64_t>(c[2])),
                        sl);
    }
  if (rest.empty()) return;
  std::sort(rest.begin(), rest.end());
  if (!soa_tree) build_tree();
  par.for_range(rest.size(), 256, [&](std::size_t b, std::size_t e) {
    std::vector<double> d2(k + 1);
    std::vector<std::uint32_t> idx(k + 1), prev;
    for (std::size_t r = b; r < e; ++r) {
      const std::uint32_t sl = rest[r].second;
      const Eigen::Vector3f q(g.xs[sl], g.ys[sl], g.zs[sl]);
      // The previous query's k+1 neighbours are k+1 points within the farthest of them.
      double bound2 = std::numeric_limits<double>::infinity();
      if (!prev.empty()) {
        bound2 = 0.0;
        for (const std::uint32_t i : prev) bound2 = std::max(bound2, soa->sq_dist(q, i));
      }
      KnnSet set(k + 1, d2.data(), idx.data(), *soa, q, bound2);
      soa_tree->findNeighbors(set, q.data(), nanoflann::SearchParams());
      if (!set.full()) {
        // Defensive: k+1 points lie within a valid bound and widen_float_bound keeps float
        // rounding from hiding them, so the set is full; a wrong mean would be silent.
        set = KnnSet(k + 1, d2.data(), idx.data(), *soa, q);
        soa_tree->findNeighbors(set, q.data(), nanoflann::SearchParams());
      }
      // Ascending, as the kd-tree path below sums them; the query itself is one of
      // the zeros (n > k + 1 here, so the set is full).
      double sum = 0.0;
      for (std::size_t j = 0; j <= k; ++j) sum += std::sqrt(d2[j]);
      md[g.order[sl]] = sum / static_cast<double>(k);
      prev.swap(idx);
      if (idx.size() != k + 1) idx.resize(k + 1);
    }
  });
}

/// The plain path: tiny or degenerate clouds, huge coordinates; the points `rest` (input
/// indices) by kd-tree k-NN.
void plain_pass(const PointCloud& cloud, std::size_t k, const std::vector<std::uint32_t>& rest,
                const Parallel& par, std::vector<double>& md) {
  const search::KdTree tree(cloud);
  par.for_range(rest.size(), 256, [&](std::size_t b, std::size_t e) {
    std::vector<std::uint32_t> idx(k + 1);
    std::vector<double> d(k + 1);
    for (std::size_t r = b; r < e; ++r) {
      const std::uint32_t i = rest[r];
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
      md[i] = used ? sum / static_cast<double>(used) : 0.0;
    }
  });
}

}  // namespace

std::vector<double> mean_knn_distances(const PointCloud& cloud, std::size_t k,
                                       const Parallel& par) {
  const std::size_t n = cloud.size();
  std::vector<double> md;
  resize_huge(md, n);
  std::optional<search::CellGrid> grid;  // the real grid, when the cloud has one
  std::vector<char> done;                // per sorted slot of the grid: answered by it
  // nanoflann works in float: coordinates beyond 1e15 would overflow its squared distances.
  // search::KdTree searches such clouds exhaustively; they take the plain path below.
  bool huge = false;
  for (const auto& p : cloud.positions) huge |= p.cwiseAbs().maxCoeff() > 1e15f;
  if (n > 4 * (k + 1) && n >= 256) {
    // The grids span a robust box (0.1 % quantiles per axis) so that far outliers, clamped into
    // the border cells, do not stretch the cells; in double, so that huge coordinates cannot
    // overflow.
    const auto [blo, bhi] = search::robust_bounds(cloud.positions, 0.001, par);
    const double r_med = estimate_knn_radius(cloud, k, blo, bhi, par);
    if (r_med > 0) {
      // The real grid: cells about one k-NN radius wide, so the 27-cell block around a point
      // usually contains its k nearest neighbours.
      grid.emplace(cloud.positions, kCellOverRadius * r_med, 4 * n + 64, blo, bhi, par);
      if (quadratic_cells(*grid, n, k)) grid.reset();
    }
    if (grid) {
      const search::CellGrid& g = *grid;
      done.assign(n, 0);
      std::optional<SoaDataset> soa;  // the fallback kd-tree over the grid's sorted copy
      std::optional<SoaTree> soa_tree;
      if (!huge) soa.emplace(SoaDataset{g.xs.data(), g.ys.data(), g.zs.data(), n});
      const std::function<void()> build_tree = [&] {
        soa_tree.emplace(3, *soa,
                         nanoflann::KDTreeSingleIndexAdaptorParams(
                             16, nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex));
        soa_tree->buildIndex();
      };
      // When the sample says some points will need the tree, it is built while the grid pass
      // runs.
      const bool speculative_tree = expect_grid_misses(g, cloud, k, r_med) && soa;
      auto pass = [&] { grid_pass(g, k, r_med, par, md, done); };
      if (speculative_tree)
        par.invoke(build_tree, pass);
      else
        pass();
      if (soa) {
        tree_pass(g, k, *soa, soa_tree, build_tree, done, par, md);
        return md;
      }
    }
  }
  std::vector<std::uint32_t> rest;
  if (grid) {
    for (std::uint32_t sl = 0; sl < n; ++sl)
      if (!done[sl]) rest.push_back(grid->order[sl]);
    std::sort(rest.begin(), rest.end());
  } else {
    rest.resize(n);
    for (std::size_t i = 0; i < n; ++i) rest[i] = static_cast<std::uint32_t>(i);
  }
  if (!rest.empty()) plain_pass(cloud, k, rest, par, md);
  return md;
}

}  // namespace slampost::filters::detail
