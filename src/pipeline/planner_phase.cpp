// The planner's check of process (PlannerStage): the ground robot's band and the plans in the
// raw and final maps, against the truth when there is one (phases.hpp).
#include "phases.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "slampost/core/error.hpp"

namespace slampost::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

octo::GridParams ground_band(const RobotModel& robot, const Trajectory& path) {
  std::vector<double> g;
  g.reserve(path.size());
  for (const auto& p : path.positions) g.push_back(height_of(p, robot.up));
  std::nth_element(g.begin(), g.begin() + static_cast<std::ptrdiff_t>(g.size() / 2), g.end());
  const double ground = g[g.size() / 2] - robot.camera_height;
  octo::GridParams gp;
  gp.up = robot.up;
  gp.band_min = ground + robot.step;
  gp.band_max = ground + robot.height;
  return gp;
}

bool plans(const Config& cfg, const Inputs& in) {
  return cfg.octomap.enabled && cfg.planner.enabled && cfg.planner.pairs > 0 && !in.map.empty() &&
         (in.groundtruth ? !in.groundtruth->empty() : !in.keyframes.empty());
}

void planner_phase(const Config& cfg, const Trajectory& path, const RobotContext& rc_robot,
                   const octo::OccupancyMap& raw_map, const octo::OccupancyMap& final_map,
                   const std::vector<Eigen::Vector3f>* truth_points, Result& r,
                   const Parallel& par) {
  const auto t0 = Clock::now();
  const RobotModel& robot = rc_robot.robot;
  const double res = rc_robot.resolution;
  const PlannerStage& pc = cfg.planner;
  const bool ground = robot.type == RobotType::Ground;
  octo::GridParams band;
  double ground_height = 0;
  if (ground) {
    band = ground_band(robot, path);
    ground_height = band.band_min - robot.step;
  }
  // The truth's radius: the robot's, or less where the flown path itself came closer to the
  // reference (the robot model is then larger than the space it flew through), less half a cell.
  const double step = (robot.radius > 0 ? std::min(res, robot.radius) : res) / 2;
  std::optional<planning::Truth> truth;
  double flown_clearance = -1, truth_radius = robot.radius;
  if (truth_points) {
    truth.emplace(*truth_points, robot, ground_height);
    flown_clearance = truth->path_clearance(path, record_gap(path), step);
    // Less half a cell: the octree places an obstacle no more precisely than within its cell.
    truth_radius = std::max(0.0, std::min(robot.radius, flown_clearance) - res / 2);
  }
  // No reference point in reach (a ground robot's empty band): nothing to record.
  if (!std::isfinite(flown_clearance)) flown_clearance = -1;
  planning::PairParams pp;
  pp.pairs = pc.pairs;
  pp.seed = pc.seed;
  pp.min_share = pc.min_separation;
  // With the truth, pairs whose straight line it blocks: they test whether the map shows what is
  // in the way (a pair in open sight tests only false obstacles).
  planning::PairPreference blocked;
  if (truth)
    blocked = [&](std::size_t a, std::size_t b) {
      return truth->clearance({path.positions[a], path.positions[b]}, step) < truth_radius;
    };
  const std::vector<planning::PlanPair> pairs = planning::choose_pairs(path, pp, blocked);
  // How many pairs the truth separates: only their plans can show a hole of the map.
  std::size_t separated = 0;
  if (truth)
    for (const planning::PlanPair& q : pairs) separated += blocked(q.start, q.goal);
  planning::PlannerParams pl;
  pl.unknown = pc.unknown;
  pl.max_iterations = pc.max_iterations;
  pl.seed = pc.seed;
  pl.parallel = par;
  // The planner's body: the robot's radius and the padding (PlannerStage::padding).
  RobotModel padded = robot;
  padded.radius += rc_robot.padding;
  planning::planning_box(path, pc.margin, padded.radius + 2 * res, pl.lo, pl.hi);
  auto plan = [&](const octo::OccupancyMap& m) {
    planning::PlanReport rep;
    if (ground) {
      const octo::OccupancyGrid g = octo::project_grid(m, band);
      rep = planning::plan_in_grid(g, path, pairs, padded, ground_height, pl);
    } else {
      rep = planning::plan_in_octree(m, path, pairs, padded, pl);
    }
    if (truth) planning::check_against_truth(rep, *truth, truth_radius, step, par);
    return rep;
  };
  try {
    r.raw.plans = plan(raw_map);
    r.final.plans = plan(final_map);
  } catch (const ParameterError& e) {
    r.raw.plans.reset();
    r.final.plans.reset();
    r.warnings.push_back(std::string("planner check skipped: ") + e.what());
  }
  StageReport s;
  s.name = "planner";
  s.input_points = s.output_points = r.map.size();
  s.seconds = since(t0);
  s.parameters = {{"pairs", static_cast<double>(pairs.size())},
                  {"max_iterations", static_cast<double>(pc.max_iterations)},
                  {"unknown_occupied", pc.unknown == planning::UnknownSpace::Occupied ? 1.0 : 0.0},
                  {"padding", rc_robot.padding}};
  if (truth && flown_clearance >= 0)
    s.parameters.insert(s.parameters.end(),
                        {{"flown_clearance", flown_clearance},
                         {"truth_radius", truth_radius},
                         {"pairs_blocked_by_truth", static_cast<double>(separated)}});
  r.stages.push_back(s);
}

}  // namespace slampost::pipeline
