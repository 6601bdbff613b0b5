#include "slampost/octomap/occupancy.hpp"

#include <octomap/OcTree.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::octo {

struct OccupancyMap::Impl {
  explicit Impl(double res) : tree(res) {}
  octomap::OcTree tree;
};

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
}
OccupancyMap::~OccupancyMap() = default;
OccupancyMap::OccupancyMap(OccupancyMap&&) noexcept = default;
OccupancyMap& OccupancyMap::operator=(OccupancyMap&&) noexcept = default;

double OccupancyMap::resolution() const {
  return impl_->tree.getResolution();
}

void OccupancyMap::insert_scan(const std::vector<Eigen::Vector3d>& scan,
                               const Eigen::Vector3d& origin) {
  octomap::Pointcloud pc;
  pc.reserve(scan.size());
  octomap::OcTreeKey k;
  if (!impl_->tree.coordToKeyChecked(pt(origin), k))
    throw InputError("octomap: keyframe position (" + std::to_string(origin.x()) + ", " +
                     std::to_string(origin.y()) + ", " + std::to_string(origin.z()) +
                     ") is outside the octree's range at this resolution");
  for (const auto& p : scan) pc.push_back(pt(p));
  impl_->tree.insertPointCloud(pc, pt(origin), max_range_, false, false);
}

void OccupancyMap::insert_occupied(const std::vector<Eigen::Vector3d>& points) {
  octomap::KeySet keys;
  octomap::OcTreeKey k;
  std::size_t outside = 0;
  for (const auto& p : points) {
    if (impl_->tree.coordToKeyChecked(pt(p), k))
      keys.insert(k);
    else
      ++outside;
  }
  if (outside)
    throw InputError("octomap: " + std::to_string(outside) +
                     " points are outside the octree's range at resolution " +
                     std::to_string(resolution()) +
                     " (2^16 cells per axis): use a coarser resolution");
  // A deterministic order (KeySet is a hash set).
  std::vector<octomap::OcTreeKey> sorted(keys.begin(), keys.end());
  std::sort(sorted.begin(), sorted.end(),
            [](const octomap::OcTreeKey& a, const octomap::OcTreeKey& b) {
              return std::tie(a[0], a[1], a[2]) < std::tie(b[0], b[1], b[2]);
            });
  for (const auto& key : sorted) impl_->tree.updateNode(key, true, false);
}

CellState OccupancyMap::state(const Eigen::Vector3d& p) const {
  const octomap::OcTreeNode* n = impl_->tree.search(pt(p));
  if (!n) return CellState::Unknown;
  return impl_->tree.isNodeOccupied(n) ? CellState::Occupied : CellState::Free;
}

bool OccupancyMap::occupied_within(const Eigen::Vector3d& p, double radius) const {
  const auto& t = impl_->tree;
  const double pad = radius + t.getResolution();
  const octomap::point3d lo = pt(p - Eigen::Vector3d::Constant(pad)),
                         hi = pt(p + Eigen::Vector3d::Constant(pad));
  for (auto it = t.begin_leafs_bbx(lo, hi), end = t.end_leafs_bbx(); it != end; ++it) {
    if (!t.isNodeOccupied(*it)) continue;
    const double h = it.getSize() / 2.0;
    const octomap::point3d c = it.getCoordinate();
    double d2 = 0;
    for (int a = 0; a < 3; ++a) {
      const double e = std::max(0.0, std::abs(p[a] - static_cast<double>(c(a))) - h);
      d2 += e * e;
    }
    if (d2 <= radius * radius) return true;
  }
  return false;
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

std::string OccupancyMap::serialize_bt() const {
  std::ostringstream os(std::ios::binary);
  if (!impl_->tree.writeBinaryConst(os)) throw Error("octomap: writing the .bt stream failed");
  return os.str();
}

std::string OccupancyMap::serialize_ot() const {
  std::ostringstream os(std::ios::binary);
  if (!impl_->tree.write(os)) throw Error("octomap: writing the .ot stream failed");
  return os.str();
}

void OccupancyMap::write_bt(const std::filesystem::path& path,
                            const std::vector<std::filesystem::path>& inputs) const {
  io::ensure_not_input(path, inputs);
  io::write_file_atomic(path, serialize_bt());
}

void OccupancyMap::write_ot(const std::filesystem::path& path,
                            const std::vector<std::filesystem::path>& inputs) const {
  io::ensure_not_input(path, inputs);
  io::write_file_atomic(path, serialize_ot());
}

OccupancyMap OccupancyMap::read_bt(const std::filesystem::path& path) {
  const std::string bytes = io::read_file(path);
  std::istringstream is(bytes, std::ios::binary);
  OccupancyParams p;
  p.resolution = 1.0;
  OccupancyMap m(p);
  if (!m.impl_->tree.readBinary(is))
    throw InputError(path.string() + ": not a readable OctoMap binary (.bt) file");
  return m;
}

OccupancyMap build_occupancy_map(const PointCloud& map, const Trajectory& keyframes,
                                 const OccupancyParams& params) {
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
    std::vector<std::uint32_t> origin(n, UINT32_MAX);
    if (const Attribute* a = map.find_attribute(params.keyframe_attribute)) {
      for (std::size_t i = 0; i < n; ++i) {
        const double v = a->values[i];
        if (!(v >= 0) || v != std::floor(v) || v >= static_cast<double>(K))
          throw InputError("octomap: point " + std::to_string(i) + " has " +
                           params.keyframe_attribute + " = " + std::to_string(v) +
                           ", not a keyframe index in 0.." + std::to_string(K - 1));
        origin[i] = static_cast<std::uint32_t>(v);
      }
      s.origin_from_attribute = n;
    } else {
      std::vector<Eigen::Vector3f> kf(K);
      for (std::size_t k = 0; k < K; ++k) kf[k] = keyframes.positions[k].cast<float>();
      const search::KdTree tree(kf);
      for (std::size_t i = 0; i < n; ++i) {
        double d2;
        tree.knn(map.positions[i], 1, &origin[i], &d2);
      }
      s.origin_from_nearest = n;
    }
    // One scan per keyframe, keyframes in index order, points in input order.
    std::vector<std::uint32_t> start(K + 1, 0), order(n);
    for (auto o : origin) ++start[o + 1];
    for (std::size_t k = 0; k < K; ++k) start[k + 1] += start[k];
    {
      std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
      for (std::size_t i = 0; i < n; ++i) order[fill[origin[i]]++] = static_cast<std::uint32_t>(i);
    }
    std::vector<Eigen::Vector3d> scan;
    for (std::size_t k = 0; k < K; ++k) {
      if (start[k] == start[k + 1]) continue;
      scan.clear();
      for (std::uint32_t j = start[k]; j < start[k + 1]; ++j) scan.push_back(pts[order[j]]);
      m.insert_scan(scan, keyframes.positions[k]);
      ++s.scans;
      s.rays += scan.size();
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

PlanningFigures planning_figures(const OccupancyMap& map, const Trajectory& trajectory,
                                 double robot_radius, const PointCloud* reference) {
  const CellKeys cells =
      reference && !reference->empty() ? occupied_cells(*reference, map.resolution()) : CellKeys{};
  return planning_figures(map, trajectory, robot_radius, cells);
}

PlanningFigures planning_figures(const OccupancyMap& map, const Trajectory& trajectory,
                                 double robot_radius, const CellKeys& reference_cells) {
  if (!(robot_radius >= 0) || !std::isfinite(robot_radius))
    throw ParameterError("robot radius must be a finite length >= 0");
  PlanningFigures f;
  f.robot_radius = robot_radius;
  f.positions = trajectory.size();
  for (const auto& p : trajectory.positions)
    f.blocked_positions += map.occupied_within(p, robot_radius);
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
