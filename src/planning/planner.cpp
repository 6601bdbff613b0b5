// Plans with OMPL's RRTConnect over the octree (aerial) or the occupancy grid (ground).
#include "slampost/planning/planner.hpp"

#include <ompl/base/PlannerStatus.h>
#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/datastructures/NearestNeighborsLinear.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <utility>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/random.hpp"

namespace slampost::planning {

namespace ob = ompl::base;
namespace og = ompl::geometric;

std::string_view to_string(UnknownSpace u) {
  return u == UnknownSpace::Free ? "free" : "occupied";
}

UnknownSpace unknown_space_from_string(std::string_view s) {
  if (s == "free") return UnknownSpace::Free;
  if (s == "occupied") return UnknownSpace::Occupied;
  throw ParameterError("unknown space policy must be free or occupied (got '" + std::string(s) +
                       "')");
}

namespace {

using Clock = std::chrono::steady_clock;
/// liboctomap's keys: key k holds [(k - 2^15) res, (k - 2^15 + 1) res).
constexpr double kKeyOffset = 32768.0;

/// OMPL's console silenced for the lifetime of the object (its log level is global).
class QuietOmpl {
 public:
  QuietOmpl() : level_(ompl::msg::getLogLevel()) { ompl::msg::setLogLevel(ompl::msg::LOG_NONE); }
  ~QuietOmpl() { ompl::msg::setLogLevel(level_); }
  QuietOmpl(const QuietOmpl&) = delete;
  QuietOmpl& operator=(const QuietOmpl&) = delete;

 private:
  ompl::msg::LogLevel level_;
};

/// A uniform sampler with its own seed (OMPL's samplers otherwise seed from a global generator).
class SeededSampler : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace* space, std::uint64_t seed)
      : ob::RealVectorStateSampler(space) {
    // OMPL seeds with a 32-bit value; 0 would mean "pick one".
    rng_.setLocalSeed(static_cast<std::uint32_t>(seed % 0xFFFFFFFEull) + 1u);
  }
};

void check(const PlannerParams& p, std::size_t dims) {
  if (p.max_iterations == 0) throw ParameterError("planner max_iterations must be > 0");
  for (std::size_t a = 0; a < dims; ++a)
    if (!std::isfinite(p.lo[static_cast<Eigen::Index>(a)]) ||
        !std::isfinite(p.hi[static_cast<Eigen::Index>(a)]) ||
        !(p.lo[static_cast<Eigen::Index>(a)] < p.hi[static_cast<Eigen::Index>(a)]))
      throw ParameterError("planning box must be finite with lo < hi on every axis");
}

double polyline_length(const std::vector<Eigen::Vector3d>& w) {
  double l = 0;
  for (std::size_t i = 1; i < w.size(); ++i) l += (w[i] - w[i - 1]).norm();
  return l;
}

/// One planning problem in a box of `dims` dimensions, states valid by `valid`.
struct Problem {
  int dims = 3;
  std::vector<double> lo, hi;
  std::function<bool(const double*)> valid;
  double motion_step = 0.0;  ///< map units
};

/// Plans from a to b (dims coordinates each) with RRTConnect; the result in problem coordinates.
Plan plan_one(const Problem& pr, const double* a, const double* b, std::uint64_t seed,
              std::size_t max_iterations, std::vector<std::vector<double>>& out) {
  Plan plan;
  const auto t0 = Clock::now();
  out.clear();
  // Refused before OMPL sees them: its planners wait for a valid goal until they stop.
  const auto inside = [&pr](const double* v) {
    for (int d = 0; d < pr.dims; ++d)
      if (!(v[d] >= pr.lo[static_cast<std::size_t>(d)] &&
            v[d] <= pr.hi[static_cast<std::size_t>(d)]))
        return false;
    return true;
  };
  if (!inside(a) || !pr.valid(a) || !inside(b) || !pr.valid(b)) {
    plan.status = !inside(a) || !pr.valid(a) ? "Invalid start state" : "Invalid goal state";
    plan.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return plan;
  }
  auto space = std::make_shared<ob::RealVectorStateSpace>(static_cast<unsigned>(pr.dims));
  ob::RealVectorBounds bounds(static_cast<unsigned>(pr.dims));
  for (int d = 0; d < pr.dims; ++d) {
    bounds.setLow(static_cast<unsigned>(d), pr.lo[static_cast<std::size_t>(d)]);
    bounds.setHigh(static_cast<unsigned>(d), pr.hi[static_cast<std::size_t>(d)]);
  }
  space->setBounds(bounds);
  space->setStateSamplerAllocator([seed](const ob::StateSpace* s) -> ob::StateSamplerPtr {
    return std::make_shared<SeededSampler>(s, seed);
  });
  og::SimpleSetup ss(space);
  const int dims = pr.dims;
  const ob::StateSpace* raw_space = space.get();
  ss.setStateValidityChecker([&pr, raw_space](const ob::State* st) {
    return raw_space->satisfiesBounds(st) &&
           pr.valid(st->as<ob::RealVectorStateSpace::StateType>()->values);
  });
  const auto si = ss.getSpaceInformation();
  si->setStateValidityCheckingResolution(
      std::clamp(pr.motion_step / space->getMaximumExtent(), 1e-9, 0.5));  // OMPL refuses ~1
  auto planner = std::make_shared<og::RRTConnect>(si);
  planner->setNearestNeighbors<ompl::NearestNeighborsLinear>();
  ss.setPlanner(planner);
  ob::ScopedState<> s(space), g(space);
  for (int d = 0; d < dims; ++d)
    s[static_cast<unsigned>(d)] = a[d], g[static_cast<unsigned>(d)] = b[d];
  ss.setStartAndGoalStates(s, g);
  std::size_t calls = 0;
  ob::PlannerTerminationCondition ptc([&] { return ++calls > max_iterations; });
  const ob::PlannerStatus status = ss.solve(ptc);
  plan.status = status.asString();
  plan.iterations = std::min(calls, max_iterations);
  plan.found = status == ob::PlannerStatus::EXACT_SOLUTION;
  if (plan.found) {
    const auto& states = ss.getSolutionPath().getStates();
    // Greedy shortcut: from each kept waypoint, jump to the farthest later one in free sight.
    std::size_t i = 0;
    out.emplace_back(states[0]->as<ob::RealVectorStateSpace::StateType>()->values,
                     states[0]->as<ob::RealVectorStateSpace::StateType>()->values + dims);
    while (i + 1 < states.size()) {
      std::size_t j = states.size() - 1;
      while (j > i + 1 && !si->checkMotion(states[i], states[j])) --j;
      const double* v = states[j]->as<ob::RealVectorStateSpace::StateType>()->values;
      out.emplace_back(v, v + dims);
      i = j;
    }
  }
  plan.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return plan;
}

/// Runs every pair (in parallel; each from its own seed) and fills the report.
PlanReport run_pairs(const Problem& pr, const std::vector<PlanPair>& pairs,
                     const PlannerParams& params,
                     const std::function<void(const PlanPair&, double*, double*)>& ends,
                     const std::function<Eigen::Vector3d(const std::vector<double>&)>& to_world) {
  const QuietOmpl quiet;
  const auto t0 = Clock::now();
  PlanReport r;
  r.unknown = params.unknown;
  r.plans.resize(pairs.size());
  params.parallel.for_range(pairs.size(), 1, [&](std::size_t b, std::size_t e) {
    std::vector<std::vector<double>> out;
    for (std::size_t k = b; k < e; ++k) {
      double a[3], g[3];
      ends(pairs[k], a, g);
      const std::uint64_t seed = mix64(params.seed + (k + 1) * Rng::kGolden);
      Plan p = plan_one(pr, a, g, seed, params.max_iterations, out);
      p.pair = pairs[k];
      for (const auto& w : out) p.waypoints.push_back(to_world(w));
      p.length = polyline_length(p.waypoints);
      r.plans[k] = std::move(p);
    }
  });
  double ratio = 0;
  for (const Plan& p : r.plans) {
    if (!p.found) continue;
    ++r.found;
    ratio += p.pair.flown_length > 0 ? p.length / p.pair.flown_length : 1.0;
  }
  r.mean_length_ratio = r.found ? ratio / static_cast<double>(r.found) : 0.0;
  r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return r;
}

/// The finest cells of the octree inside a box, by state (0 unknown, 1 free, 2 occupied).
struct VoxelTable {
  long k0[3] = {0, 0, 0}, n[3] = {0, 0, 0};
  double res = 0;
  std::vector<std::uint8_t> s;

  std::uint8_t at(long x, long y, long z) const {
    x -= k0[0], y -= k0[1], z -= k0[2];
    if (x < 0 || y < 0 || z < 0 || x >= n[0] || y >= n[1] || z >= n[2]) return 0;
    return s[static_cast<std::size_t>((z * n[1] + y) * n[0] + x)];
  }
  static long key(double c, double res) {
    return static_cast<long>(std::floor(c / res + kKeyOffset));
  }
};

VoxelTable voxel_table(const octo::OccupancyMap& map, const Eigen::Vector3d& lo,
                       const Eigen::Vector3d& hi, double pad, std::size_t max_cells) {
  VoxelTable t;
  t.res = map.resolution();
  double cells = 1;
  for (int a = 0; a < 3; ++a) {
    t.k0[a] = VoxelTable::key(lo[a] - pad, t.res);
    t.n[a] = VoxelTable::key(hi[a] + pad, t.res) - t.k0[a] + 1;
    cells *= static_cast<double>(t.n[a]);
  }
  if (cells > static_cast<double>(max_cells))
    throw ParameterError("the planning box holds " + std::to_string(static_cast<long long>(cells)) +
                         " cells at the octree's resolution " + std::to_string(t.res) +
                         ", more than " + std::to_string(max_cells) +
                         ": use a coarser octomap resolution");
  t.s.assign(static_cast<std::size_t>(cells), 0);
  map.for_each_leaf(lo - Eigen::Vector3d::Constant(pad), hi + Eigen::Vector3d::Constant(pad),
                    [&](const octo::Leaf& l) {
                      const std::uint8_t v = l.occupied ? 2 : 1;
                      // The leaf's cells inside the table only (a pruned leaf can be far larger).
                      long a[3], b[3];
                      for (int k = 0; k < 3; ++k) {
                        const long key = l.key[static_cast<std::size_t>(k)];
                        a[k] = std::max<long>(0, key - t.k0[k]);
                        b[k] = std::min<long>(t.n[k], key + static_cast<long>(l.span) - t.k0[k]);
                      }
                      for (long z = a[2]; z < b[2]; ++z)
                        for (long y = a[1]; y < b[1]; ++y)
                          for (long x = a[0]; x < b[0]; ++x)
                            t.s[static_cast<std::size_t>((z * t.n[1] + y) * t.n[0] + x)] = v;
                    });
  return t;
}

}  // namespace

PlanReport plan_in_octree(const octo::OccupancyMap& map, const Trajectory& path,
                          const std::vector<PlanPair>& pairs, const RobotModel& robot,
                          const PlannerParams& params) {
  validate(robot);
  path.validate();
  if (robot.type != RobotType::Aerial)
    throw ParameterError(
        "plan_in_octree plans for an aerial robot (plan a ground robot in its grid)");
  check(params, 3);
  const double res = map.resolution();
  VoxelTable t = voxel_table(map, params.lo, params.hi, robot.radius + 2 * res, params.max_cells);
  const bool need_known = params.unknown == UnknownSpace::Occupied;
  // The robot's body went through the cells of its flown path: known free where no ray carved
  // them (the cells of its centre and those whose centre the body covered).
  if (need_known) {
    const long cover = static_cast<long>(std::ceil(robot.radius / res));
    const double r2 = robot.radius * robot.radius;
    for_each_path_sample(
        path, record_gap(path), res / 2, [&t, res, cover, r2](const Eigen::Vector3d& p) {
          long k[3];
          for (int a = 0; a < 3; ++a) k[a] = VoxelTable::key(p[a], res) - t.k0[a];
          for (long z = std::max(0L, k[2] - cover); z <= std::min(t.n[2] - 1, k[2] + cover); ++z)
            for (long y = std::max(0L, k[1] - cover); y <= std::min(t.n[1] - 1, k[1] + cover); ++y)
              for (long x = std::max(0L, k[0] - cover); x <= std::min(t.n[0] - 1, k[0] + cover);
                   ++x) {
                std::uint8_t& v = t.s[static_cast<std::size_t>((z * t.n[1] + y) * t.n[0] + x)];
                if (v != 0) continue;
                const Eigen::Vector3d c(
                    (static_cast<double>(x + t.k0[0]) - kKeyOffset + 0.5) * res,
                    (static_cast<double>(y + t.k0[1]) - kKeyOffset + 0.5) * res,
                    (static_cast<double>(z + t.k0[2]) - kKeyOffset + 0.5) * res);
                if ((x == k[0] && y == k[1] && z == k[2]) || (c - p).squaredNorm() <= r2) v = 1;
              }
        });
  }
  const long reach = static_cast<long>(std::ceil(robot.radius / res)) + 1;
  Problem pr;
  pr.dims = 3;
  pr.lo = {params.lo.x(), params.lo.y(), params.lo.z()};
  pr.hi = {params.hi.x(), params.hi.y(), params.hi.z()};
  pr.motion_step = res / 2;
  pr.valid = [&t, &robot, reach, res, need_known](const double* v) {
    const Eigen::Vector3d p(v[0], v[1], v[2]);
    long k[3];
    for (int a = 0; a < 3; ++a) k[a] = VoxelTable::key(p[a], res);
    if (need_known && t.at(k[0], k[1], k[2]) != 1) return false;
    for (long z = k[2] - reach; z <= k[2] + reach; ++z)
      for (long y = k[1] - reach; y <= k[1] + reach; ++y)
        for (long x = k[0] - reach; x <= k[0] + reach; ++x) {
          if (t.at(x, y, z) != 2) continue;
          const Eigen::Vector3d c((static_cast<double>(x) - kKeyOffset + 0.5) * res,
                                  (static_cast<double>(y) - kKeyOffset + 0.5) * res,
                                  (static_cast<double>(z) - kKeyOffset + 0.5) * res);
          if (cube_touches_body(c, res, p, robot)) return false;
        }
    return true;
  };
  const auto ends = [&path](const PlanPair& pp, double* a, double* g) {
    for (int d = 0; d < 3; ++d)
      a[d] = path.positions[pp.start][d], g[d] = path.positions[pp.goal][d];
  };
  const auto world = [](const std::vector<double>& w) { return Eigen::Vector3d(w[0], w[1], w[2]); };
  return run_pairs(pr, pairs, params, ends, world);
}

PlanReport plan_in_grid(const octo::OccupancyGrid& grid, const Trajectory& path,
                        const std::vector<PlanPair>& pairs, const RobotModel& robot, double ground,
                        const PlannerParams& params) {
  validate(robot);
  path.validate();
  if (robot.type != RobotType::Ground)
    throw ParameterError(
        "plan_in_grid plans for a ground robot (plan an aerial robot in its octree)");
  if (grid.width > 0 && grid.up != robot.up)
    throw ParameterError("the grid's up axis (" + std::string(to_string(grid.up)) +
                         ") is not the robot's (" + std::string(to_string(robot.up)) + ")");
  check(params, 3);
  const std::array<int, 2> axes = plane_axes(robot.up);
  const int u = axes[0], v = axes[1];
  const int k = up_index(robot.up);
  const double res = grid.resolution > 0 ? grid.resolution : 1.0;
  const long reach = static_cast<long>(std::ceil(robot.radius / res)) + 1;
  const auto cell = [&grid](long i, long j) -> std::int8_t {
    if (i < 0 || j < 0 || i >= static_cast<long>(grid.width) || j >= static_cast<long>(grid.height))
      return octo::kGridUnknown;
    return grid.at(static_cast<std::size_t>(i), static_cast<std::size_t>(j));
  };
  Problem pr;
  pr.dims = 2;
  pr.lo = {params.lo[u], params.lo[v]};
  pr.hi = {params.hi[u], params.hi[v]};
  pr.motion_step = res / 2;
  const bool need_known = params.unknown == UnknownSpace::Occupied;
  // The robot's footprint went through the cells of its flown path: known free where no ray
  // carved them (the cells of its centre and those whose centre the footprint covered), inside
  // the grid or outside it (where every cell is unknown), over the planning box.
  const long bi = static_cast<long>(std::floor((params.lo[u] - grid.origin_u) / res));
  const long bj = static_cast<long>(std::floor((params.lo[v] - grid.origin_v) / res));
  const long ni = static_cast<long>(std::floor((params.hi[u] - grid.origin_u) / res)) - bi + 1;
  const long nj = static_cast<long>(std::floor((params.hi[v] - grid.origin_v) / res)) - bj + 1;
  std::vector<std::uint8_t> flown;
  if (need_known) {
    if (static_cast<double>(ni) * static_cast<double>(nj) > static_cast<double>(params.max_cells))
      throw ParameterError("the planning box holds " + std::to_string(ni) + " x " +
                           std::to_string(nj) + " cells at the grid's resolution " +
                           std::to_string(res) + ", more than " + std::to_string(params.max_cells) +
                           ": use a coarser resolution");
    flown.assign(static_cast<std::size_t>(ni * nj), 0);
    const long cover = static_cast<long>(std::ceil(robot.radius / res));
    const double r2 = robot.radius * robot.radius;
    for_each_path_sample(path, record_gap(path), res / 2, [&](const Eigen::Vector3d& p) {
      const double x = (p[u] - grid.origin_u) / res, y = (p[v] - grid.origin_v) / res;
      const auto i0 = static_cast<long>(std::floor(x)), j0 = static_cast<long>(std::floor(y));
      for (long j = std::max(bj, j0 - cover); j <= std::min(bj + nj - 1, j0 + cover); ++j)
        for (long i = std::max(bi, i0 - cover); i <= std::min(bi + ni - 1, i0 + cover); ++i) {
          const double du = (static_cast<double>(i) + 0.5 - x) * res;
          const double dv = (static_cast<double>(j) + 0.5 - y) * res;
          if ((i == i0 && j == j0) || du * du + dv * dv <= r2)
            flown[static_cast<std::size_t>((j - bj) * ni + (i - bi))] = 1;
        }
    });
  }
  const auto known_free = [&flown, cell, bi, bj, ni, nj](long i, long j) {
    const std::int8_t c = cell(i, j);
    if (c == octo::kGridFree) return true;
    if (c != octo::kGridUnknown || flown.empty()) return false;
    return i >= bi && j >= bj && i < bi + ni && j < bj + nj &&
           flown[static_cast<std::size_t>((j - bj) * ni + (i - bi))] != 0;
  };
  const double r2 = robot.radius * robot.radius;
  pr.valid = [cell, known_free, reach, res, need_known, r2, &grid](const double* w) {
    const double x = (w[0] - grid.origin_u) / res, y = (w[1] - grid.origin_v) / res;
    const auto i0 = static_cast<long>(std::floor(x)), j0 = static_cast<long>(std::floor(y));
    if (need_known && !known_free(i0, j0)) return false;
    for (long j = j0 - reach; j <= j0 + reach; ++j)
      for (long i = i0 - reach; i <= i0 + reach; ++i) {
        if (cell(i, j) != octo::kGridOccupied) continue;
        // Distance from the state to the cell's square, in map units.
        const double gx =
            std::max({0.0, static_cast<double>(i) - x, x - static_cast<double>(i + 1)});
        const double gy =
            std::max({0.0, static_cast<double>(j) - y, y - static_cast<double>(j + 1)});
        if ((gx * gx + gy * gy) * res * res <= r2) return false;
      }
    return true;
  };
  const auto ends = [&path, u, v](const PlanPair& pp, double* a, double* g) {
    a[0] = path.positions[pp.start][u], a[1] = path.positions[pp.start][v];
    g[0] = path.positions[pp.goal][u], g[1] = path.positions[pp.goal][v];
  };
  const double h = up_sign(robot.up) * (ground + robot.camera_height);
  const auto world = [u, v, k, h](const std::vector<double>& w) {
    Eigen::Vector3d p;
    p[u] = w[0], p[v] = w[1], p[k] = h;
    return p;
  };
  return run_pairs(pr, pairs, params, ends, world);
}

}  // namespace slampost::planning
