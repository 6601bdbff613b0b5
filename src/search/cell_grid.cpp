#include "slampost/search/cell_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"

namespace slampost::search {

namespace {

/// The lo-th and hi-th smallest of v (0-based, lo <= hi < v.size()), exactly; v is reordered.
/// For ranks near the ends (robust bounds: the 0.1 % quantiles), a threshold from a small
/// strided subsample picks the candidates beyond it in one branch-free pass, and only those
/// are selected; when the subsample misleads (the candidates do not contain the rank), the
/// whole array is selected instead. Same values either way.
std::pair<float, float> select_two(std::vector<float>& v, std::size_t lo, std::size_t hi,
                                   std::vector<float>& buf) {
  const std::size_t m = v.size();
  auto full = [&] {
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(lo), v.end());
    const float a = v[lo];
    std::nth_element(v.begin() + static_cast<std::ptrdiff_t>(lo),
                     v.begin() + static_cast<std::ptrdiff_t>(hi), v.end());
    return std::pair<float, float>{a, v[hi]};
  };
  constexpr std::size_t kSub = 4096;
  const std::size_t below = lo + 1, above = m - hi;  // values at or below v[lo] / at or above v[hi]
  if (m < 8 * kSub || below > m / 64 || above > m / 64) return full();
  // Ranks in the subsample comfortably past the expected ones.
  auto past = [&](std::size_t count) {
    const double e =
        static_cast<double>(count) * static_cast<double>(kSub) / static_cast<double>(m);
    return std::min<std::size_t>(kSub - 1,
                                 static_cast<std::size_t>(1.5 * e + 3.0 * std::sqrt(e) + 4.0));
  };
  std::vector<float> sub(kSub);
  for (std::size_t s = 0; s < kSub; ++s) sub[s] = v[s * m / kSub];
  const std::size_t r_lo = past(below), r_hi = kSub - 1 - past(above);
  std::nth_element(sub.begin(), sub.begin() + static_cast<std::ptrdiff_t>(r_lo), sub.end());
  const float t_lo = sub[r_lo];
  std::nth_element(sub.begin(), sub.begin() + static_cast<std::ptrdiff_t>(r_hi), sub.end());
  const float t_hi = sub[r_hi];
  if (!(t_lo < t_hi)) return full();
  buf.resize(2 * m + 2);
  float* L = buf.data();
  float* H = buf.data() + m + 1;
  std::size_t nl = 0, nh = 0;
  for (std::size_t i = 0; i < m; ++i) {
    const float x = v[i];
    L[nl] = x;
    H[nh] = x;
    nl += x <= t_lo;
    nh += x >= t_hi;
  }
  // v[lo] is among L when at least lo+1 values are <= t_lo; v[hi] among H when at least m-hi
  // values are >= t_hi (then its rank within H is hi - (m - nh)).
  if (nl < below || nh < above) return full();
  std::nth_element(L, L + lo, L + nl);
  const std::size_t h = hi - (m - nh);
  std::nth_element(H, H + h, H + nh);
  return {L[lo], H[h]};
}

/// The cells per axis of a grid over [lo, hi] with cells of h (metres): h grown, by at least
/// 1 % at a time, until there are at most max_cells cells.
void fit_cells(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, std::size_t max_cells,
               double& h, std::int64_t& nx, std::int64_t& ny, std::int64_t& nz) {
  for (;;) {
    const Eigen::Vector3d e = (hi - lo) / h;
    const double cx = std::floor(e.x()) + 1, cy = std::floor(e.y()) + 1, cz = std::floor(e.z()) + 1;
    if (cx * cy * cz <= static_cast<double>(max_cells)) {
      nx = static_cast<std::int64_t>(cx);
      ny = static_cast<std::int64_t>(cy);
      nz = static_cast<std::int64_t>(cz);
      return;
    }
    h *= std::max(1.01, std::cbrt(cx * cy * cz / static_cast<double>(max_cells)));
  }
}

/// The counts per (chunk, bucket) in `offset` replaced by where each chunk's points of the
/// bucket start (buckets in order, the chunks in order within each); returns where each bucket
/// starts (buckets + 1 entries, the last the point count).
std::vector<std::uint32_t> bucket_starts(std::vector<std::uint32_t>& offset, std::size_t chunks,
                                         std::size_t buckets) {
  std::vector<std::uint32_t> bucket_start(buckets + 1, 0);
  std::uint32_t run = 0;
  for (std::size_t b = 0; b < buckets; ++b) {
    bucket_start[b] = run;
    for (std::size_t t = 0; t < chunks; ++t) {
      const std::uint32_t c = offset[t * buckets + b];
      offset[t * buckets + b] = run;
      run += c;
    }
  }
  bucket_start[buckets] = run;
  return bucket_start;
}

}  // namespace

std::pair<Eigen::Vector3d, Eigen::Vector3d> robust_bounds(std::span<const Eigen::Vector3f> pts,
                                                          double q, const Parallel& par) {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  if (pts.empty()) return {lo, hi};
  const std::size_t n = pts.size(), m = std::min<std::size_t>(n, 200000);
  const auto lo_i = static_cast<std::size_t>(std::floor(q * static_cast<double>(m - 1)));
  const auto hi_i = static_cast<std::size_t>(std::ceil((1.0 - q) * static_cast<double>(m - 1)));
  par.for_range(3, 1, [&](std::size_t a0, std::size_t a1) {
    std::vector<float> v(m), buf;  // the coordinates are floats: selecting them in float is exact
    for (std::size_t a = a0; a < a1; ++a) {
      const int ax = static_cast<int>(a);
      for (std::size_t s = 0; s < m; ++s) v[s] = pts[s * n / m][ax];
      const auto [l, h] = select_two(v, lo_i, std::max(lo_i, hi_i), buf);
      lo[ax] = l;
      hi[ax] = h;
    }
  });
  return {lo, hi};
}

CellGrid::CellGrid(std::span<const Eigen::Vector3f> pts, double cell_size, std::size_t max_cells,
                   const Parallel& par)
    : h_(cell_size) {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  if (!pts.empty()) {
    lo = hi = pts[0].cast<double>();
    for (const auto& p : pts) {
      lo = lo.cwiseMin(p.cast<double>());
      hi = hi.cwiseMax(p.cast<double>());
    }
  }
  init(pts, max_cells, lo, hi, par);
}

CellGrid::CellGrid(std::span<const Eigen::Vector3f> pts, double cell_size, std::size_t max_cells,
                   const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Parallel& par)
    : h_(cell_size) {
  init(pts, max_cells, lo, hi.cwiseMax(lo), par);
}

void CellGrid::init(std::span<const Eigen::Vector3f> pts, std::size_t max_cells, Eigen::Vector3d lo,
                    Eigen::Vector3d hi, const Parallel& par) {
  if (!(h_ > 0) || !std::isfinite(h_))
    throw ParameterError("CellGrid: cell size must be finite and > 0");
  if (pts.size() > UINT32_MAX - 1) throw ParameterError("CellGrid: too many points");
  if (!lo.allFinite() || !hi.allFinite()) throw ParameterError("CellGrid: bounds must be finite");
  min_ = lo;
  max_cells = std::max<std::size_t>(max_cells, 1);
  fit_cells(lo, hi, max_cells, h_, nx_, ny_, nz_);
  // A stable sort of the points by cell key in two cache-friendly passes (one counting sort
  // over all the cells would increment and read a cell counter at a random place per point,
  // a cache miss each on large grids):
  //  1. fixed chunks of the input (in parallel) count, then scatter, their points into
  //     buckets of consecutive cells, chunk after chunk, so each bucket keeps input order;
  //  2. each bucket (in parallel) is counting-sorted by cell, with its counters in cache.
  // The result does not depend on the thread count: chunks and buckets are fixed by the sizes.
  // The arrays are huge_vectors: whole huge pages, not zeroed (their first-touch page faults
  // would otherwise cost more than the sort).
  const std::size_t nc = cells();
  const std::size_t n = pts.size();
  // Every element of these is written below.
  starts_.resize(nc + 1);
  order.resize(n);
  xs.resize(n);
  ys.resize(n);
  zs.resize(n);
  int shift = 0;
  while ((nc >> shift) >= 256) ++shift;
  const std::size_t buckets = (nc >> shift) + 1;
  const std::size_t chunk = 1 << 16;
  const std::size_t chunks = std::max<std::size_t>(1, (n + chunk - 1) / chunk);
  auto key_of = [&](std::size_t i) {
    const auto c = cell_of(pts[i]);
    return static_cast<std::uint32_t>(key(c[0], c[1], c[2]));
  };
  std::vector<std::uint32_t> offset(chunks * buckets, 0);  // per (chunk, bucket): count, then start
  par.for_range(chunks, 1, [&](std::size_t cb, std::size_t ce) {
    for (std::size_t t = cb; t < ce; ++t)
      for (std::size_t i = t * chunk; i < std::min(n, (t + 1) * chunk); ++i)
        ++offset[t * buckets + (key_of(i) >> shift)];
  });
  const std::vector<std::uint32_t> bucket_start = bucket_starts(offset, chunks, buckets);
  // Pass 1 writes the final arrays in bucket order; pass 2 sorts each bucket's slice in place
  // through a small copy (the cell is recomputed from the same coordinates, so it is the same).
  par.for_range(chunks, 1, [&](std::size_t cb, std::size_t ce) {
    for (std::size_t t = cb; t < ce; ++t)
      for (std::size_t i = t * chunk; i < std::min(n, (t + 1) * chunk); ++i) {
        const std::uint32_t s = offset[t * buckets + (key_of(i) >> shift)]++;
        order[s] = static_cast<std::uint32_t>(i);
        xs[s] = pts[i].x();
        ys[s] = pts[i].y();
        zs[s] = pts[i].z();
      }
  });
  par.for_range(buckets, 4, [&](std::size_t bb, std::size_t be) {
    std::vector<std::uint32_t> count(std::size_t{1} << shift), key_tmp, order_tmp;
    std::vector<Eigen::Vector3f> p_tmp;
    for (std::size_t b = bb; b < be; ++b) {
      const std::size_t c0 = b << shift, c1 = std::min(nc, (b + 1) << shift);
      if (c0 >= c1) continue;
      std::fill(count.begin(), count.begin() + static_cast<std::ptrdiff_t>(c1 - c0), 0u);
      const std::uint32_t r0 = bucket_start[b], r1 = bucket_start[b + 1], m = r1 - r0;
      key_tmp.resize(m);
      order_tmp.assign(order.begin() + r0, order.begin() + r1);
      p_tmp.resize(m);
      for (std::uint32_t r = 0; r < m; ++r) {
        p_tmp[r] = Eigen::Vector3f(xs[r0 + r], ys[r0 + r], zs[r0 + r]);
        const auto c = cell_of(p_tmp[r]);
        key_tmp[r] = static_cast<std::uint32_t>(key(c[0], c[1], c[2]) - c0);
        ++count[key_tmp[r]];
      }
      std::uint32_t run = r0;
      for (std::size_t c = c0; c < c1; ++c) {
        starts_[c] = run;
        const std::uint32_t cnt = count[c - c0];
        count[c - c0] = run;
        run += cnt;
      }
      for (std::uint32_t r = 0; r < m; ++r) {
        const std::uint32_t s = count[key_tmp[r]]++;
        order[s] = order_tmp[r];
        xs[s] = p_tmp[r].x();
        ys[s] = p_tmp[r].y();
        zs[s] = p_tmp[r].z();
      }
    }
  });
  starts_[nc] = static_cast<std::uint32_t>(n);
}

CellGrid::BlockBox CellGrid::block_box(std::int64_t cx, std::int64_t cy, std::int64_t cz,
                                       std::int64_t ring) const {
  constexpr double inf = std::numeric_limits<double>::infinity();
  BlockBox b{};
  const std::int64_t c[3] = {cx, cy, cz};
  const std::int64_t n[3] = {nx_, ny_, nz_};
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = c[a] - ring > 0 ? min_[a] + static_cast<double>(c[a] - ring) * h_ : -inf;
    b.hi[a] = c[a] + ring < n[a] - 1 ? min_[a] + static_cast<double>(c[a] + ring + 1) * h_ : inf;
  }
  b.margin = h_ * 1e-6;
  return b;
}

}  // namespace slampost::search
