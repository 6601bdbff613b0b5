// PCL's MLSVoxelGrid for voxel-grid dilation: the voxel set, its dilation under the output
// limit, the nearest input point of a voxel corner (voxel_grid.hpp).
#include "voxel_grid.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>

#include "dilation_bound.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"

namespace slampost::upsample::detail {

std::size_t checked_limit(std::size_t total, const MlsParams& p, const char* what) {
  if (total <= p.max_output_points) return total;
  if (p.output_limit == OutputLimit::Fail)
    throw ParameterError(std::string(what) + " would produce " + std::to_string(total) +
                         " points, more than the limit of " + std::to_string(p.max_output_points) +
                         " (raise --max-points, or --cap to thin the output to it)");
  return p.max_output_points;
}

namespace {

/// Union of keys shifted by -step, 0, +step (sorted, unique). Returns false, leaving `out`
/// partial, as soon as the union exceeds `limit`.
bool dilate_axis(const std::vector<std::uint64_t>& in, std::uint64_t step, std::size_t limit,
                 std::vector<std::uint64_t>& out) {
  out.clear();
  const std::size_t want = std::min(3 * in.size(), limit + 1);
  if (out.capacity() < want) {
    out = {};
    resize_huge(out, want);
    out.clear();
  }
  const std::size_t n = in.size();
  std::size_t a = 0, b = 0, c = 0;  // cursors of in - step, in, in + step
  std::uint64_t last = UINT64_MAX;
  while (a < n || b < n || c < n) {
    std::uint64_t m = UINT64_MAX;
    if (a < n) m = std::min(m, in[a] - step);
    if (b < n) m = std::min(m, in[b]);
    if (c < n) m = std::min(m, in[c] + step);
    if (a < n && in[a] - step == m) ++a;
    if (b < n && in[b] == m) ++b;
    if (c < n && in[c] + step == m) ++c;
    if (m != last) {
      if (out.size() >= limit) return false;
      out.push_back(m);
      last = m;
    }
  }
  return true;
}

/// The passes of dilation to run: all of them, unless the grid's lower bound on their voxels
/// (detail::dilated_voxels_lower_bound) passes the limit before any pass runs: then an error, or
/// with --cap the most passes the bound allows (the passes themselves still check the limit).
/// The bound costs O(n log n); it is taken only when many passes could pass the limit.
int passes_within_limit(const std::vector<std::uint64_t>& keys, std::uint64_t D, int passes,
                        const MlsParams& p) {
  const double limit = static_cast<double>(p.max_output_points);
  const double w = 2.0 * passes + 1.0;
  if (passes <= 0 || w * w * w * 1e4 < limit ||
      static_cast<double>(keys.size()) * w * w * w <= limit)
    return passes;
  const double least = detail::dilated_voxels_lower_bound(keys, D, passes);
  if (least <= limit) return passes;
  if (p.output_limit == OutputLimit::Fail)
    throw ParameterError("voxel-grid dilation: " + std::to_string(passes) +
                         " iterations grow the input's " + std::to_string(keys.size()) +
                         " voxels into at least " + std::to_string(static_cast<long long>(least)) +
                         " voxels, more than the limit of " + std::to_string(p.max_output_points) +
                         " points (lower --iterations, raise --max-points, or --cap)");
  int lo = 0, hi = passes;  // the bound allows lo passes and not hi
  while (hi - lo > 1) {
    const int mid = lo + (hi - lo) / 2;
    (detail::dilated_voxels_lower_bound(keys, D, mid) <= limit ? lo : hi) = mid;
  }
  return lo;
}

}  // namespace

void dilated_voxels(const PointCloud& cloud, const MlsParams& p, VoxelGrid& vg, MlsResult& r) {
  const std::size_t n = cloud.size();
  Eigen::Vector3f bmin = cloud.positions[0], bmax = cloud.positions[0];
  for (const auto& q : cloud.positions) {
    bmin = bmin.cwiseMin(q);
    bmax = bmax.cwiseMax(q);
  }
  vg.size = static_cast<float>(p.voxel_size);
  const float pad = vg.size * static_cast<float>(p.dilation_iterations + 1);
  bmin -= Eigen::Vector3f::Constant(pad);
  bmax += Eigen::Vector3f::Constant(pad);
  const Eigen::Vector3f ext = bmax - bmin;
  const double max_size = std::max({ext.x(), ext.y(), ext.z()});
  const double dd = std::ceil(max_size / static_cast<double>(vg.size));
  if (!(dd <= 2097152.0))
    throw ParameterError("voxel size " + std::to_string(p.voxel_size) +
                         " is too small for the cloud's extent " + std::to_string(max_size) +
                         " (more than 2^21 voxels along an axis)");
  vg.D = std::max<std::uint64_t>(static_cast<std::uint64_t>(dd), 1);
  vg.min = bmin;
  int passes = p.dilation_iterations;
  const std::uint64_t D = vg.D;
  std::vector<std::uint64_t> keys;
  resize_huge(keys, n);
  for (std::size_t i = 0; i < n; ++i) {
    std::array<std::uint64_t, 3> c{};
    for (int a = 0; a < 3; ++a) {
      const float t = (cloud.positions[i][a] - bmin[a]) / vg.size;
      c[static_cast<std::size_t>(a)] =
          std::min<std::uint64_t>(static_cast<std::uint64_t>(std::max(t, 0.0f)), D - 1);
    }
    keys[i] = c[0] * D * D + c[1] * D + c[2];
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  if (keys.size() > p.max_output_points) checked_limit(keys.size(), p, "voxel-grid dilation");
  passes = passes_within_limit(keys, D, passes, p);
  std::vector<std::uint64_t> a, b;
  const std::size_t hard = p.max_output_points;
  for (int it = 0; it < passes; ++it) {
    const bool ok = dilate_axis(keys, 1, hard, a) && dilate_axis(a, D, hard, b) &&
                    dilate_axis(b, D * D, hard, a);
    if (!ok) {
      if (p.output_limit == OutputLimit::Fail)
        throw ParameterError("voxel-grid dilation: iteration " + std::to_string(it + 1) +
                             " would exceed the limit of " + std::to_string(p.max_output_points) +
                             " points (raise --max-points, or --cap)");
      break;
    }
    keys.swap(a);
    r.dilation_iterations_done = it + 1;
  }
  vg.keys = std::move(keys);
  r.voxels = vg.keys.size();
}

bool grid_nearest(const search::CellGrid& grid, const Eigen::Vector3f& q, std::uint32_t& best) {
  const auto cell = grid.cell_of(q);
  double bd = std::numeric_limits<double>::infinity();
  std::uint32_t bi = UINT32_MAX;
  grid.for_each_run(cell[0], cell[1], cell[2], 1, [&](std::uint32_t b, std::uint32_t e) {
    for (std::uint32_t j = b; j < e; ++j) {
      const double ex = static_cast<double>(grid.xs[j]) - q.x(),
                   ey = static_cast<double>(grid.ys[j]) - q.y(),
                   ez = static_cast<double>(grid.zs[j]) - q.z();
      const double d = ex * ex + ey * ey + ez * ez;
      if (d < bd || (d == bd && grid.order[j] < bi)) {
        bd = d;
        bi = grid.order[j];
      }
    }
  });
  if (bi == UINT32_MAX) return false;
  const double clear = grid.block_clearance(q, cell[0], cell[1], cell[2], 1);
  if (!(std::sqrt(bd) < clear)) return false;
  best = bi;
  return true;
}

}  // namespace slampost::upsample::detail
