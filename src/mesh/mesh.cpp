// The ray-cut mesh (include/slampost/mesh/mesh.hpp): checks, merging, rays, cut, extraction.
#include "slampost/mesh/mesh.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <string>
#include <unordered_map>

#include "detail.hpp"
#include "slampost/core/error.hpp"
#include "slampost/search/ray_origins.hpp"

namespace slampost::mesh {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void check(const RayMeshParams& p) {
  auto length = [](const search::Length& l, const char* name, bool zero_ok) {
    if (!(std::isfinite(l.value) && (l.value > 0 || (zero_ok && l.value == 0))))
      throw ParameterError(std::string("mesh: ") + name + " must be a finite number " +
                           (zero_ok ? ">= 0" : "> 0"));
  };
  length(p.merge_radius, "merge_radius", false);
  length(p.behind, "behind", false);
  length(p.max_edge, "max_edge", true);
  if (!(std::isfinite(p.quality_weight) && p.quality_weight >= 0))
    throw ParameterError("mesh: quality_weight must be a finite number >= 0");
  if (!(std::isfinite(p.unseen_weight) && p.unseen_weight >= 0))
    throw ParameterError("mesh: unseen_weight must be a finite number >= 0");
}

/// Per input point its distinct point (exact duplicates share one: the first), and the
/// distinct points' input indices, in input order.
std::vector<std::uint32_t> distinct(const std::vector<Eigen::Vector3f>& pos,
                                    std::vector<std::uint32_t>& first) {
  const std::size_t n = pos.size();
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  auto key = [&](std::uint32_t i) {
    return std::array<float, 3>{pos[i].x(), pos[i].y(), pos[i].z()};
  };
  std::stable_sort(order.begin(), order.end(),
                   [&](std::uint32_t a, std::uint32_t b) { return key(a) < key(b); });
  std::vector<std::uint32_t> rep(n);
  for (std::size_t k = 0; k < n; ++k)
    rep[order[k]] = (k > 0 && key(order[k]) == key(order[k - 1])) ? rep[order[k - 1]] : order[k];
  for (std::size_t i = 0; i < n; ++i)
    if (rep[i] == i) first.push_back(static_cast<std::uint32_t>(i));
  return rep;
}

struct CellKey {
  std::int64_t x, y, z;
  bool operator==(const CellKey&) const = default;
};
struct CellHash {
  std::size_t operator()(const CellKey& k) const {
    return static_cast<std::size_t>((k.x * 73856093) ^ (k.y * 19349663) ^ (k.z * 83492791));
  }
};

/// Greedy merge in input order: a point within r of an earlier kept point joins the nearest
/// such (ties: the earlier). Returns per input point its kept point's index into `kept`.
std::vector<std::uint32_t> merge(const std::vector<Eigen::Vector3f>& pos,
                                 const std::vector<std::uint32_t>& candidates, double r,
                                 std::vector<std::uint32_t>& kept) {
  std::unordered_map<CellKey, std::uint32_t, CellHash> head;
  std::vector<std::uint32_t> next;
  auto cell = [&](const Eigen::Vector3f& q) {
    return CellKey{static_cast<std::int64_t>(std::floor(q.x() / r)),
                   static_cast<std::int64_t>(std::floor(q.y() / r)),
                   static_cast<std::int64_t>(std::floor(q.z() / r))};
  };
  std::vector<std::uint32_t> to(pos.size(), UINT32_MAX);
  const double r2 = r * r;
  for (const std::uint32_t i : candidates) {
    const CellKey c = cell(pos[i]);
    std::uint32_t best = UINT32_MAX;
    double best_d2 = r2;
    for (std::int64_t dx = -1; dx <= 1; ++dx)
      for (std::int64_t dy = -1; dy <= 1; ++dy)
        for (std::int64_t dz = -1; dz <= 1; ++dz) {
          const auto it = head.find({c.x + dx, c.y + dy, c.z + dz});
          for (std::uint32_t k = it == head.end() ? UINT32_MAX : it->second; k != UINT32_MAX;
               k = next[k]) {
            const double d2 = (pos[kept[k]] - pos[i]).cast<double>().squaredNorm();
            if (d2 < best_d2 || (d2 == best_d2 && k < best)) {
              best_d2 = d2;
              best = k;
            }
          }
        }
    if (best == UINT32_MAX) {
      best = static_cast<std::uint32_t>(kept.size());
      kept.push_back(i);
      auto [it, fresh] = head.try_emplace(c, best);
      next.push_back(fresh ? UINT32_MAX : it->second);
      it->second = best;
    }
    to[i] = best;
  }
  return to;
}

void check_spread(const std::vector<Eigen::Vector3d>& pts) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& q : pts) mean += q;
  mean /= static_cast<double>(pts.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& q : pts) cov += (q - mean) * (q - mean).transpose();
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues();
  if (!(ev[0] > 1e-12 * ev[2]))
    throw InputError("mesh: the " + std::to_string(pts.size()) +
                     " distinct points are coplanar (or collinear): a tetrahedralisation needs "
                     "points that span three dimensions");
}

/// The rays of the merged points: per merged point the union of its members' keyframes.
void merged_rays(const std::vector<std::uint32_t>& to_merged, const std::vector<std::uint32_t>& off,
                 const std::vector<std::uint32_t>& kf, std::size_t m,
                 std::vector<std::uint32_t>& roff, std::vector<std::uint32_t>& rkf) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
  pairs.reserve(kf.size());
  for (std::size_t i = 0; i < to_merged.size(); ++i)
    for (std::uint32_t j = off[i]; j < off[i + 1]; ++j) pairs.emplace_back(to_merged[i], kf[j]);
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  roff.assign(m + 1, 0);
  rkf.resize(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    ++roff[pairs[k].first + 1];
    rkf[k] = pairs[k].second;
  }
  for (std::size_t i = 0; i < m; ++i) roff[i + 1] += roff[i];
}

search::RayOrigins origins(const PointCloud& pts, const Observations& obs, const Trajectory& kf,
                           const Parallel& par) {
  if (obs.offsets.empty() && obs.keyframes.empty())
    return search::ray_origins(pts, kf, "keyframes", "first_keyframe", "mesh", par);
  const std::size_t n = pts.size();
  if (obs.offsets.size() != n + 1 || obs.offsets.front() != 0 ||
      obs.offsets.back() != obs.keyframes.size())
    throw ParameterError("mesh: observer lists of " + std::to_string(obs.offsets.size()) +
                         " offsets and " + std::to_string(obs.keyframes.size()) +
                         " entries do not fit " + std::to_string(n) + " points");
  for (std::size_t i = 0; i < n; ++i)
    if (obs.offsets[i] > obs.offsets[i + 1])
      throw ParameterError("mesh: observer offsets decrease at point " + std::to_string(i));
  for (const std::uint32_t k : obs.keyframes)
    if (k >= kf.size())
      throw InputError("mesh: an observer index " + std::to_string(k) +
                       " is not a keyframe index in 0.." + std::to_string(kf.size() - 1));
  search::RayOrigins o;
  o.offsets.assign(obs.offsets.begin(), obs.offsets.end());
  o.keyframes.assign(obs.keyframes.begin(), obs.keyframes.end());
  o.from_list = n;
  return o;
}

}  // namespace

RayMeshResult ray_cut_mesh(const PointCloud& points, const Observations& observations,
                           const Trajectory& keyframes, const RayMeshParams& p) {
  const auto t0 = Clock::now();
  check(p);
  points.validate();
  RayMeshResult r;
  const std::size_t n = points.size();
  r.counts.input_points = n;
  if (n > UINT32_MAX - 2) throw ParameterError("mesh: more than 2^32-2 points");
  for (std::size_t i = 0; i < n; ++i)
    if (!points.positions[i].allFinite())
      throw InputError("mesh: point " + std::to_string(i) + " has a non-finite position");
  if (keyframes.empty())
    throw InputError(
        "mesh: no rays: the keyframe trajectory is empty (the mesh needs the "
        "cameras that saw the points)");
  const search::RayOrigins o = origins(points, observations, keyframes, p.parallel);
  r.counts.rays_from_lists = o.from_list;
  r.counts.rays_from_attribute = o.from_attribute;
  r.counts.rays_from_nearest = o.from_nearest;

  // Merging: exact duplicates, the spacing of the distinct points, then merge_radius.
  std::vector<std::uint32_t> unique;
  const std::vector<std::uint32_t> dup = distinct(points.positions, unique);
  {
    PointCloud u;
    u.positions.reserve(unique.size());
    for (const std::uint32_t i : unique) u.positions.push_back(points.positions[i]);
    r.median_spacing = search::compute_spacing(u, p.parallel).median;
  }
  r.merge_radius = p.merge_radius.resolve(r.median_spacing);
  r.behind = p.behind.resolve(r.median_spacing);
  r.max_edge = p.max_edge.resolve(r.median_spacing);
  std::vector<std::uint32_t> kept;
  std::vector<std::uint32_t> to = unique.size() >= 2 && r.merge_radius > 0
                                      ? merge(points.positions, unique, r.merge_radius, kept)
                                      : std::vector<std::uint32_t>(n, UINT32_MAX);
  if (kept.empty()) {
    kept = unique;
    for (std::size_t k = 0; k < unique.size(); ++k) to[unique[k]] = static_cast<std::uint32_t>(k);
  }
  for (std::size_t i = 0; i < n; ++i) to[i] = to[dup[i]];
  const std::size_t m = kept.size();
  r.counts.merged_points = m;
  if (m < 4)
    throw InputError("mesh: " + std::to_string(m) + " distinct point(s) after merging " +
                     std::to_string(n) +
                     " (duplicates and points closer than the merge radius): a "
                     "tetrahedralisation needs at least 4");
  if (m > p.max_memory_bytes / kBytesPerPoint)
    throw ParameterError("mesh: " + std::to_string(m) + " points would need about " +
                         std::to_string(m * kBytesPerPoint / (1u << 20)) + " MiB (~" +
                         std::to_string(m * 13 / 2) + " tetrahedra), over the limit of " +
                         std::to_string(p.max_memory_bytes >> 20) +
                         " MiB (max_memory_bytes): thin the map or raise the limit");
  std::vector<Eigen::Vector3d> pts(m);
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < m; ++k) centre += points.positions[kept[k]].cast<double>();
  centre /= static_cast<double>(m);
  for (std::size_t k = 0; k < m; ++k) pts[k] = points.positions[kept[k]].cast<double>() - centre;
  check_spread(pts);
  std::vector<std::uint32_t> roff, rkf;
  merged_rays(to, o.offsets, o.keyframes, m, roff, rkf);
  r.counts.rays = rkf.size();
  if (rkf.empty()) throw InputError("mesh: no rays: no point has an observing keyframe");
  r.seconds.merge = since(t0);

  auto t1 = Clock::now();
  const detail::Tetrahedra d = detail::delaunay(std::move(pts));
  r.counts.tetrahedra = d.tets();
  r.counts.hull_facets = d.outside.size();
  for (std::size_t k = 0; k < m; ++k)
    r.counts.not_vertices += d.incident_offsets[k] == d.incident_offsets[k + 1];
  r.seconds.delaunay = since(t1);

  t1 = Clock::now();
  detail::Votes v(d);
  p.parallel.for_range(m, 64, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      if (d.incident_offsets[k] == d.incident_offsets[k + 1]) continue;
      for (std::uint32_t j = roff[k]; j < roff[k + 1]; ++j)
        detail::cast_ray(d, static_cast<std::uint32_t>(k), keyframes.positions[rkf[j]] - centre,
                         r.behind, v);
    }
  });
  r.counts.rays_lost = v.lost.load();
  r.seconds.rays = since(t1);

  t1 = Clock::now();
  const std::vector<std::uint8_t> free = detail::cut(d, v, p.quality_weight, p.unseen_weight);
  r.counts.free_cells = static_cast<std::size_t>(std::count(free.begin(), free.end(), 1));
  r.counts.solid_cells = free.size() - r.counts.free_cells;
  r.seconds.cut = since(t1);

  t1 = Clock::now();
  std::vector<Eigen::Vector3f> kept_pos(m);
  for (std::size_t k = 0; k < m; ++k) kept_pos[k] = points.positions[kept[k]];
  detail::extract_surface(d, free, kept_pos, p.min_component_faces, r);
  r.seconds.extract = since(t1);
  r.seconds.total = since(t0);
  return r;
}

}  // namespace slampost::mesh
