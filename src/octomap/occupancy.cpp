#include "slampost/octomap/occupancy.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string_view>
#include <tuple>

#include "occupancy_impl.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/search/ray_origins.hpp"

namespace slampost::octo {

namespace {

void validate(const OccupancyParams& p) {
  if (!(p.resolution > 0) || !std::isfinite(p.resolution))
    throw ParameterError("octomap resolution must be a finite length > 0 (got " +
                         std::to_string(p.resolution) + ")");
  if (std::isnan(p.max_range))
    throw ParameterError("octomap max range must be a number (< 0: unlimited)");
  auto prob = [](double v, double lo, double hi, const char* name) {
    if (!(v > lo && v < hi))
      throw ParameterError(std::string(name) + " must be in (" + std::to_string(lo) + ", " +
                           std::to_string(hi) + ") (got " + std::to_string(v) + ")");
  };
  prob(p.prob_hit, 0.5, 1.0, "hit probability");
  prob(p.prob_miss, 0.0, 0.5, "miss probability");
  prob(p.clamp_min, 0.0, 1.0, "clamping minimum");
  prob(p.clamp_max, 0.0, 1.0, "clamping maximum");
  prob(p.occupancy_threshold, 0.0, 1.0, "occupancy threshold");
  if (!(p.clamp_min < p.clamp_max))
    throw ParameterError("clamping minimum must be below the maximum");
  // liboctomap keys are 16 bits: the map must fit in 2^16 cells per axis around the origin.
}

octomap::point3d pt(const Eigen::Vector3d& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}

}  // namespace

OccupancyMap::OccupancyMap(const OccupancyParams& p) {
  validate(p);
  impl_ = std::make_unique<Impl>(p.resolution);
  auto& t = impl_->tree;
  t.setProbHit(p.prob_hit);
  t.setProbMiss(p.prob_miss);
  t.setClampingThresMin(p.clamp_min);
  t.setClampingThresMax(p.clamp_max);
  t.setOccupancyThres(p.occupancy_threshold);
  max_range_ = p.max_range;
  discretize_ = p.discretize;
}
OccupancyMap::~OccupancyMap() = default;
OccupancyMap::OccupancyMap(OccupancyMap&&) noexcept = default;
OccupancyMap& OccupancyMap::operator=(OccupancyMap&&) noexcept = default;

double OccupancyMap::resolution() const {
  return impl_->tree.getResolution();
}

std::size_t OccupancyMap::insert_scan(const std::vector<Eigen::Vector3d>& scan,
                                      const Eigen::Vector3d& origin) {
  octomap::Pointcloud pc;
  pc.reserve(scan.size());
  octomap::OcTreeKey k;
  if (!impl_->tree.coordToKeyChecked(pt(origin), k))
    throw InputError("octomap: keyframe position (" + std::to_string(origin.x()) + ", " +
                     std::to_string(origin.y()) + ", " + std::to_string(origin.z()) +
                     ") is outside the octree's range at this resolution");
  if (discretize_) {
    // liboctomap's computeDiscreteUpdate, with checked keys: a point outside the range has no
    // cell (insertPointCloud without discretize skips it too).
    octomap::KeySet cells;
    for (const auto& p : scan)
      if (impl_->tree.coordToKeyChecked(pt(p), k) && cells.insert(k).second)
        pc.push_back(impl_->tree.keyToCoord(k));
  } else {
    for (const auto& p : scan) pc.push_back(pt(p));
  }
  impl_->tree.insertPointCloud(pc, pt(origin), max_range_, false, false);
  return pc.size();
}

Eigen::Vector3d OccupancyMap::ray_end(const Eigen::Vector3d& p) const {
  octomap::OcTreeKey k;
  if (!discretize_ || !impl_->tree.coordToKeyChecked(pt(p), k)) return p;
  const octomap::point3d c = impl_->tree.keyToCoord(k);
  return {c.x(), c.y(), c.z()};
}

namespace {

bool key_less(const octomap::OcTreeKey& a, const octomap::OcTreeKey& b) {
  return std::tie(a[0], a[1], a[2]) < std::tie(b[0], b[1], b[2]);
}

/// The distinct cells of `points`, in key order (KeySet is a hash set). Points outside the
/// octree's range: an InputError, or skipped with `skip_outside` (as liboctomap's insertion
/// skips them).
std::vector<octomap::OcTreeKey> point_cells(const octomap::OcTree& tree,
                                            const std::vector<Eigen::Vector3d>& points,
                                            bool skip_outside = false) {
  octomap::KeySet keys;
  octomap::OcTreeKey k;
  std::size_t outside = 0;
  for (const auto& p : points) {
    if (tree.coordToKeyChecked(pt(p), k))
      keys.insert(k);
    else
      ++outside;
  }
  if (outside && !skip_outside)
    throw InputError("octomap: " + std::to_string(outside) +
                     " points are outside the octree's range at resolution " +
                     std::to_string(tree.getResolution()) +
                     " (2^16 cells per axis): use a coarser resolution");
  std::vector<octomap::OcTreeKey> sorted(keys.begin(), keys.end());
  std::sort(sorted.begin(), sorted.end(), key_less);
  return sorted;
}

}  // namespace

void OccupancyMap::insert_occupied(const std::vector<Eigen::Vector3d>& points) {
  for (const auto& key : point_cells(impl_->tree, points)) impl_->tree.updateNode(key, true, false);
}

std::size_t OccupancyMap::keep_occupied(const std::vector<Eigen::Vector3d>& points,
                                        const std::vector<Eigen::Vector3d>* within) {
  auto& t = impl_->tree;
  const float hit = t.getProbHitLog();
  std::vector<octomap::OcTreeKey> cells = point_cells(t, points, true);
  if (within) {
    const std::vector<octomap::OcTreeKey> w = point_cells(t, *within, true);
    std::vector<octomap::OcTreeKey> both;
    std::set_intersection(cells.begin(), cells.end(), w.begin(), w.end(), std::back_inserter(both),
                          key_less);
    cells = std::move(both);
  }
  std::size_t set = 0;
  for (const auto& key : cells) {
    const octomap::OcTreeNode* n = t.search(key);
    if (n && t.isNodeOccupied(n)) continue;
    t.setNodeValue(key, hit, false);
    ++set;
  }
  return set;
}

OccupancyMap::KnownFree OccupancyMap::mark_known_free(const CellKeys& cells) {
  auto& t = impl_->tree;
  const float miss = t.getProbMissLog();
  KnownFree k;
  for (const auto& c : cells) {
    const octomap::OcTreeKey key(c[0], c[1], c[2]);
    const octomap::OcTreeNode* n = t.search(key);
    if (n && t.isNodeOccupied(n)) {
      ++k.occupied;
    } else if (n) {
      ++k.already_free;
    } else {
      t.setNodeValue(key, miss, false);
      ++k.set_free;
    }
  }
  return k;
}

CellState OccupancyMap::state(const Eigen::Vector3d& p) const {
  const octomap::OcTreeNode* n = impl_->tree.search(pt(p));
  if (!n) return CellState::Unknown;
  return impl_->tree.isNodeOccupied(n) ? CellState::Occupied : CellState::Free;
}

namespace {
/// The leaf's cube from its key, in double (liboctomap's coordinates are floats): key k holds
/// [(k - 2^15) res, (k - 2^15 + 1) res).
template <class Iterator>
Leaf leaf_of(const octomap::OcTree& t, const Iterator& it) {
  Leaf l;
  const octomap::OcTreeKey k = it.getIndexKey();
  l.key = {k[0], k[1], k[2]};
  l.span = 1u << (t.getTreeDepth() - it.getDepth());
  const double res = t.getResolution();
  l.size = res * l.span;
  for (int a = 0; a < 3; ++a)
    l.centre[a] = (static_cast<double>(k[a]) - 32768.0) * res + l.size / 2.0;
  l.occupied = t.isNodeOccupied(*it);
  return l;
}
}  // namespace

void OccupancyMap::for_each_leaf(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                                 const std::function<void(const Leaf&)>& f) const {
  const auto& t = impl_->tree;
  octomap::OcTreeKey klo, khi;
  // Clamp the box to the octree's key range.
  const double half = t.getResolution() * 32768.0 * 0.999999;
  const Eigen::Vector3d l = lo.cwiseMax(-half), h = hi.cwiseMin(half);
  if ((l.array() > h.array()).any()) return;
  if (!t.coordToKeyChecked(pt(l), klo) || !t.coordToKeyChecked(pt(h), khi)) return;
  for (auto it = t.begin_leafs_bbx(klo, khi), end = t.end_leafs_bbx(); it != end; ++it)
    f(leaf_of(t, it));
}

void OccupancyMap::for_each_leaf(const std::function<void(const Leaf&)>& f) const {
  const auto& t = impl_->tree;
  for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) f(leaf_of(t, it));
}

bool OccupancyMap::occupied_within(const Eigen::Vector3d& p, double radius) const {
  return body_collides(p, aerial_robot(radius));
}

bool OccupancyMap::body_collides(const Eigen::Vector3d& p, const RobotModel& robot) const {
  Eigen::Vector3d lo, hi;
  body_box(p, robot, lo, hi);
  const Eigen::Vector3d pad = Eigen::Vector3d::Constant(resolution());
  bool hit = false;
  for_each_leaf(lo - pad, hi + pad, [&](const Leaf& l) {
    hit = hit || (l.occupied && cube_touches_body(l.centre, l.size, p, robot));
  });
  return hit;
}

CellKeys OccupancyMap::occupied_keys() const {
  const auto& t = impl_->tree;
  CellKeys out;
  const unsigned depth = t.getTreeDepth();
  for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
    if (!t.isNodeOccupied(*it)) continue;
    const octomap::OcTreeKey k = it.getIndexKey();
    const unsigned span = 1u << (depth - it.getDepth());
    for (unsigned x = 0; x < span; ++x)
      for (unsigned y = 0; y < span; ++y)
        for (unsigned z = 0; z < span; ++z)
          out.push_back({static_cast<std::uint16_t>(k[0] + x), static_cast<std::uint16_t>(k[1] + y),
                         static_cast<std::uint16_t>(k[2] + z)});
  }
  std::sort(out.begin(), out.end());
  return out;
}

OccupancyStats OccupancyMap::stats() const {
  const auto& t = impl_->tree;
  OccupancyStats s = build_stats;
  s.leaves = s.occupied_leaves = s.free_leaves = 0;
  s.occupied_volume = s.free_volume = 0;
  for (auto it = t.begin_leafs(), end = t.end_leafs(); it != end; ++it) {
    const double v = std::pow(it.getSize(), 3);
    ++s.leaves;
    if (t.isNodeOccupied(*it)) {
      ++s.occupied_leaves;
      s.occupied_volume += v;
    } else {
      ++s.free_leaves;
      s.free_volume += v;
    }
  }
  s.tree_nodes = t.size();
  s.memory_bytes = t.memoryUsage();
  if (s.leaves) {
    double x0, y0, z0, x1, y1, z1;
    t.getMetricMin(x0, y0, z0);
    t.getMetricMax(x1, y1, z1);
    s.bbox_min[0] = x0, s.bbox_min[1] = y0, s.bbox_min[2] = z0;
    s.bbox_max[0] = x1, s.bbox_max[1] = y1, s.bbox_max[2] = z1;
    s.unknown_volume =
        std::max(0.0, (x1 - x0) * (y1 - y0) * (z1 - z0) - s.occupied_volume - s.free_volume);
  }
  return s;
}

OccupancyMap build_occupancy_map(const PointCloud& map, const Trajectory& keyframes,
                                 const OccupancyParams& params, const PointCloud* observed) {
  const auto t0 = std::chrono::steady_clock::now();
  map.validate();
  keyframes.validate();
  OccupancyMap m(params);
  OccupancyStats& s = m.build_stats;
  const std::size_t n = map.size();
  std::vector<Eigen::Vector3d> pts(n);
  for (std::size_t i = 0; i < n; ++i) pts[i] = map.positions[i].cast<double>();
  if (!params.rays) {
    m.insert_occupied(pts);
  } else {
    if (keyframes.empty())
      throw ParameterError(
          "octomap: free space from rays needs the keyframe trajectory (or use occupied-only "
          "insertion)");
    const std::size_t K = keyframes.size();
    const search::RayOrigins o = search::ray_origins(map, keyframes, params.keyframe_list,
                                                     params.keyframe_attribute, "octomap");
    s.origin_from_list = o.from_list;
    s.origin_from_attribute = o.from_attribute;
    s.origin_from_nearest = o.from_nearest;
    // One scan per keyframe, keyframes in index order, points in input order.
    const std::size_t R = o.keyframes.size();
    std::vector<std::uint32_t> start(K + 1, 0), order(R);
    for (auto k : o.keyframes) ++start[k + 1];
    for (std::size_t k = 0; k < K; ++k) start[k + 1] += start[k];
    {
      std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
      for (std::size_t i = 0; i < n; ++i)
        for (std::uint32_t j = o.offsets[i]; j < o.offsets[i + 1]; ++j)
          order[fill[o.keyframes[j]]++] = static_cast<std::uint32_t>(i);
    }
    std::vector<Eigen::Vector3d> scan;
    for (std::size_t k = 0; k < K; ++k) {
      if (start[k] == start[k + 1]) continue;
      scan.clear();
      for (std::uint32_t j = start[k]; j < start[k + 1]; ++j) scan.push_back(pts[order[j]]);
      s.rays_cast += m.insert_scan(scan, keyframes.positions[k]);
      ++s.scans;
      s.rays += scan.size();
    }
    if (params.points_occupied) {
      // Only the ends that liboctomap marked: a ray longer than max_range has none (its test,
      // in float as there).
      std::vector<Eigen::Vector3d> ends, seen;
      if (params.max_range >= 0)
        for (std::size_t i = 0; i < n; ++i)
          for (std::uint32_t j = o.offsets[i]; j < o.offsets[i + 1]; ++j)
            if ((pt(m.ray_end(pts[i])) - pt(keyframes.positions[o.keyframes[j]])).norm() <=
                params.max_range) {
              ends.push_back(pts[i]);
              break;
            }
      if (observed) {
        seen.reserve(observed->size());
        for (const auto& p : observed->positions) seen.push_back(p.cast<double>());
      }
      s.cells_kept_occupied =
          m.keep_occupied(params.max_range >= 0 ? ends : pts, observed ? &seen : nullptr);
    }
  }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

CellKeys occupied_cells(const PointCloud& points, double resolution) {
  OccupancyParams rp;
  rp.resolution = resolution;
  rp.rays = false;
  return build_occupancy_map(points, Trajectory{}, rp).occupied_keys();
}

RobotModel aerial_robot(double radius) {
  RobotModel r;
  r.radius = radius;
  return r;
}

void check_step(const RobotModel& robot, double resolution) {
  if (robot.type == RobotType::Ground && robot.step < resolution)
    throw ParameterError("a ground robot's step (" + std::to_string(robot.step) +
                         ") is below the map's resolution (" + std::to_string(resolution) +
                         "): the cell holding a floor point reaches up to one cell above the "
                         "floor, so the floor would be an obstacle: give --step " +
                         std::to_string(resolution) + " (robot.step) or --resolution " +
                         std::to_string(robot.step));
}

PlanningFigures planning_figures(const OccupancyMap& map, const Trajectory& trajectory,
                                 const RobotModel& robot, const PointCloud* reference) {
  const CellKeys cells =
      reference && !reference->empty() ? occupied_cells(*reference, map.resolution()) : CellKeys{};
  return planning_figures(map, trajectory, robot, cells);
}

PlanningFigures planning_figures(const OccupancyMap& map, const Trajectory& trajectory,
                                 const RobotModel& robot, const CellKeys& reference_cells) {
  validate(robot);
  check_step(robot, map.resolution());
  PlanningFigures f;
  f.robot = robot;
  f.robot_radius = robot.radius;
  f.positions = trajectory.size();
  for (const auto& p : trajectory.positions) f.blocked_positions += map.body_collides(p, robot);
  f.blocked_share =
      f.positions ? static_cast<double>(f.blocked_positions) / static_cast<double>(f.positions)
                  : 0.0;
  const CellKeys ours = map.occupied_keys();
  f.occupied_cells = ours.size();
  if (!reference_cells.empty()) {  // no reference: precision / recall / IoU stay -1
    const CellKeys& theirs = reference_cells;
    CellKeys common;
    std::set_intersection(ours.begin(), ours.end(), theirs.begin(), theirs.end(),
                          std::back_inserter(common));
    f.reference_cells = theirs.size();
    f.common_cells = common.size();
    f.precision =
        ours.empty() ? 0.0 : static_cast<double>(common.size()) / static_cast<double>(ours.size());
    f.recall = static_cast<double>(common.size()) / static_cast<double>(theirs.size());
    const std::size_t uni = ours.size() + theirs.size() - common.size();
    f.iou = uni ? static_cast<double>(common.size()) / static_cast<double>(uni) : 0.0;
  }
  return f;
}

}  // namespace slampost::octo
