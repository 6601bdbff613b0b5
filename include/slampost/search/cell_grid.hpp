#pragma once
/// @file cell_grid.hpp
/// A dense uniform grid over a cloud, with the points copied in cell order (structure of
/// arrays), for the fixed-pattern neighbour scans of the outlier filters. Every point lies in
/// exactly one cell; points beyond the grid's extent are clamped into the border cells (so a
/// block of cells touching the border reaches to infinity on that side).
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <span>
#include <utility>
#include <vector>

#include "slampost/core/memory.hpp"
#include "slampost/core/parallel.hpp"

namespace slampost::search {

/// Per-axis quantiles [q, 1 - q] of the coordinates (of a deterministic sample of at most
/// 200,000 points): a box that far outliers do not stretch. The axes run in parallel; the
/// result does not depend on the thread count.
std::pair<Eigen::Vector3d, Eigen::Vector3d> robust_bounds(std::span<const Eigen::Vector3f> points,
                                                          double q = 0.001,
                                                          const Parallel& parallel = Parallel{1});

class CellGrid {
 public:
  /// cell_size > 0 (units). If the grid would need more than max_cells cells, the cell size is
  /// enlarged until it fits (cell_size() tells the size used). The grid spans [lo, hi]
  /// (default: the points' bounding box); points outside are clamped into the border cells.
  /// Within a cell, points keep their input order; the grid is the same for any `parallel`.
  CellGrid(std::span<const Eigen::Vector3f> points, double cell_size, std::size_t max_cells,
           const Parallel& parallel = Parallel{1});
  CellGrid(std::span<const Eigen::Vector3f> points, double cell_size, std::size_t max_cells,
           const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
           const Parallel& parallel = Parallel{1});

  double cell_size() const { return h_; }
  std::array<std::int64_t, 3> dims() const { return {nx_, ny_, nz_}; }
  std::size_t cells() const { return static_cast<std::size_t>(nx_ * ny_ * nz_); }

  /// Cell coordinates of a point (clamped to the grid).
  std::array<std::int64_t, 3> cell_of(const Eigen::Vector3f& p) const {
    auto c = [&](double v, double m, std::int64_t n) {
      const double f = std::floor((v - m) / h_);
      if (!(f >= 0)) return std::int64_t{0};
      return std::min<std::int64_t>(static_cast<std::int64_t>(std::min(f, 9e18)), n - 1);
    };
    return {c(p.x(), min_.x(), nx_), c(p.y(), min_.y(), ny_), c(p.z(), min_.z(), nz_)};
  }
  std::size_t key(std::int64_t x, std::int64_t y, std::int64_t z) const {
    return static_cast<std::size_t>((z * ny_ + y) * nx_ + x);
  }
  /// Points of cell `key` are sorted positions [start(key), start(key + 1)).
  std::uint32_t start(std::size_t key) const { return starts_[key]; }

  /// Calls run(begin, end) for the contiguous runs of sorted positions covering the block of
  /// cells within Chebyshev distance `ring` of cell (cx, cy, cz) (clamped to the grid).
  template <class F>
  void for_each_run(std::int64_t cx, std::int64_t cy, std::int64_t cz, std::int64_t ring,
                    F&& run) const {
    const std::int64_t x0 = std::max<std::int64_t>(cx - ring, 0),
                       x1 = std::min<std::int64_t>(cx + ring, nx_ - 1);
    const std::int64_t y0 = std::max<std::int64_t>(cy - ring, 0),
                       y1 = std::min<std::int64_t>(cy + ring, ny_ - 1);
    const std::int64_t z0 = std::max<std::int64_t>(cz - ring, 0),
                       z1 = std::min<std::int64_t>(cz + ring, nz_ - 1);
    for (std::int64_t z = z0; z <= z1; ++z)
      for (std::int64_t y = y0; y <= y1; ++y)
        run(starts_[key(x0, y, z)], starts_[key(x1, y, z) + 1]);
  }

  /// Distance from p (in cell (cx,cy,cz)) to the outside of the block of `ring`: every point
  /// outside the block is at least this far from p. Infinite on sides clamped at the border.
  /// Shrunk by a tiny relative margin so that rounding in cell assignment cannot break it.
  double block_clearance(const Eigen::Vector3f& p, std::int64_t cx, std::int64_t cy,
                         std::int64_t cz, std::int64_t ring) const {
    return block_box(cx, cy, cz, ring).clearance(p);
  }

  /// The faces of a block of cells, for many clearance queries against the same block.
  struct BlockBox {
    double lo[3], hi[3];  ///< face coordinates; -inf / +inf on sides clamped at the border
    double margin;        ///< the tiny safety margin subtracted from every clearance
    /// Same value as block_clearance(p, ...) for the block this box was made for.
    double clearance(const Eigen::Vector3f& p) const {
      double g = std::numeric_limits<double>::infinity();
      for (int a = 0; a < 3; ++a) {
        const double v = p[a];
        g = std::min(g, v - lo[a]);
        g = std::min(g, hi[a] - v);
      }
      return g - margin;
    }
  };
  BlockBox block_box(std::int64_t cx, std::int64_t cy, std::int64_t cz, std::int64_t ring) const;

  /// Sorted positions (SoA) and, for each sorted slot, the original point index.
  huge_vector<float> xs, ys, zs;
  huge_vector<std::uint32_t> order;

 private:
  void init(std::span<const Eigen::Vector3f> pts, std::size_t max_cells, Eigen::Vector3d lo,
            Eigen::Vector3d hi, const Parallel& par);
  Eigen::Vector3d min_;
  double h_;
  std::int64_t nx_ = 1, ny_ = 1, nz_ = 1;
  huge_vector<std::uint32_t> starts_;
};

}  // namespace slampost::search
