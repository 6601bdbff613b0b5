#include "slampost/search/cell_grid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"

namespace slampost::search {

std::pair<Eigen::Vector3d, Eigen::Vector3d> robust_bounds(std::span<const Eigen::Vector3f> pts,
                                                          double q) {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  if (pts.empty()) return {lo, hi};
  const std::size_t n = pts.size(), m = std::min<std::size_t>(n, 200000);
  std::vector<double> v(m);
  for (int a = 0; a < 3; ++a) {
    for (std::size_t s = 0; s < m; ++s) v[s] = pts[s * n / m][a];
    const auto lo_i = static_cast<std::ptrdiff_t>(std::floor(q * static_cast<double>(m - 1)));
    const auto hi_i =
        static_cast<std::ptrdiff_t>(std::ceil((1.0 - q) * static_cast<double>(m - 1)));
    std::nth_element(v.begin(), v.begin() + lo_i, v.end());
    lo[a] = v[static_cast<std::size_t>(lo_i)];
    std::nth_element(v.begin(), v.begin() + hi_i, v.end());
    hi[a] = v[static_cast<std::size_t>(hi_i)];
  }
  return {lo, hi};
}

CellGrid::CellGrid(std::span<const Eigen::Vector3f> pts, double cell_size, std::size_t max_cells)
    : h_(cell_size) {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  if (!pts.empty()) {
    lo = hi = pts[0].cast<double>();
    for (const auto& p : pts) {
      lo = lo.cwiseMin(p.cast<double>());
      hi = hi.cwiseMax(p.cast<double>());
    }
  }
  init(pts, max_cells, lo, hi);
}

CellGrid::CellGrid(std::span<const Eigen::Vector3f> pts, double cell_size, std::size_t max_cells,
                   const Eigen::Vector3d& lo, const Eigen::Vector3d& hi)
    : h_(cell_size) {
  init(pts, max_cells, lo, hi.cwiseMax(lo));
}

void CellGrid::init(std::span<const Eigen::Vector3f> pts, std::size_t max_cells, Eigen::Vector3d lo,
                    Eigen::Vector3d hi) {
  if (!(h_ > 0) || !std::isfinite(h_))
    throw ParameterError("CellGrid: cell size must be finite and > 0");
  if (pts.size() > UINT32_MAX - 1) throw ParameterError("CellGrid: too many points");
  if (!lo.allFinite() || !hi.allFinite()) throw ParameterError("CellGrid: bounds must be finite");
  min_ = lo;
  max_cells = std::max<std::size_t>(max_cells, 1);
  for (;;) {
    const Eigen::Vector3d e = (hi - lo) / h_;
    const double cx = std::floor(e.x()) + 1, cy = std::floor(e.y()) + 1, cz = std::floor(e.z()) + 1;
    if (cx * cy * cz <= static_cast<double>(max_cells)) {
      nx_ = static_cast<std::int64_t>(cx);
      ny_ = static_cast<std::int64_t>(cy);
      nz_ = static_cast<std::int64_t>(cz);
      break;
    }
    h_ *= std::max(1.01, std::cbrt(cx * cy * cz / static_cast<double>(max_cells)));
  }
  // Counting sort of the points by cell key (large arrays advised to use huge pages: their
  // first-touch page faults otherwise cost more than the sort).
  const std::size_t nc = cells();
  const std::size_t n = pts.size();
  std::vector<std::uint32_t> keys;
  resize_huge(keys, n);
  starts_.clear();
  resize_huge(starts_, nc + 1);
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = cell_of(pts[i]);
    keys[i] = static_cast<std::uint32_t>(key(c[0], c[1], c[2]));
    ++starts_[keys[i] + 1];
  }
  for (std::size_t k = 0; k < nc; ++k) starts_[k + 1] += starts_[k];
  resize_huge(order, n);
  resize_huge(xs, n);
  resize_huge(ys, n);
  resize_huge(zs, n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t s = starts_[keys[i]]++;  // starts_[k] runs to the end of cell k
    order[s] = static_cast<std::uint32_t>(i);
    xs[s] = pts[i].x();
    ys[s] = pts[i].y();
    zs[s] = pts[i].z();
  }
  for (std::size_t k = nc; k > 0; --k) starts_[k] = starts_[k - 1];
  starts_[0] = 0;
}

double CellGrid::block_clearance(const Eigen::Vector3f& p, std::int64_t cx, std::int64_t cy,
                                 std::int64_t cz, std::int64_t ring) const {
  double g = std::numeric_limits<double>::infinity();
  const std::int64_t c[3] = {cx, cy, cz};
  const std::int64_t n[3] = {nx_, ny_, nz_};
  for (int a = 0; a < 3; ++a) {
    const double v = p[a];
    if (c[a] - ring > 0) g = std::min(g, v - (min_[a] + static_cast<double>(c[a] - ring) * h_));
    if (c[a] + ring < n[a] - 1)
      g = std::min(g, (min_[a] + static_cast<double>(c[a] + ring + 1) * h_) - v);
  }
  return g - h_ * 1e-6;
}

}  // namespace slampost::search
