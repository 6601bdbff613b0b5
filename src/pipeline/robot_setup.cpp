// The robot's setup: lengths, up axis and resolution (robot_setup.hpp).
#include "robot_setup.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "slampost/core/error.hpp"

namespace slampost::pipeline {

namespace {

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

/// The up axis: given, measured (ground robots and metric defaults), or the default.
void setup_up(const Config& cfg, const Trajectory& path, const Trajectory& cameras, RobotSetup& s,
              RobotModel& m) {
  const RobotStage& rs = cfg.robot;
  const bool ground = rs.type == RobotType::Ground;
  m.up = rs.up;
  if (rs.up_given) {
    s.up_source = "given";
    return;
  }
  if (!ground && !s.metric_defaults) return;
  s.up = estimate_up(path, cameras.size() >= 2 ? cameras : path, ground);
  if (s.up.found) {
    m.up = s.up.axis;
    s.up_source = "measured";
    s.notes.push_back("up: " + std::string(to_string(m.up)) + ", measured from " + s.up.source +
                      ", " + num(s.up.angle_deg) + " degrees from the axis (--up decides)");
    return;
  }
  const std::string hint = s.up.direction.isZero() ? "+z" : std::string(to_string(s.up.axis));
  if (ground)
    throw ParameterError("cannot tell which world axis is up: " + s.up.reason +
                         "; give --up (robot.up), e.g. --up " + hint);
  s.notes.push_back("up: cannot tell (" + s.up.reason + "); kept " + std::string(to_string(m.up)) +
                    " (--up decides)");
}

/// A ground robot's camera height, height and step.
void setup_ground(const Config& cfg, const PointCloud& raw, const Trajectory& path, double res,
                  LengthBase& base, RobotSetup& s, RobotModel& m) {
  const RobotStage& rs = cfg.robot;
  if (rs.camera_height.value > 0) {
    m.camera_height = base.resolve(rs.camera_height, "robot.camera_height");
    s.camera_height_source = "given";
  } else {
    s.ground = estimate_camera_height(raw.positions, path, m.up, std::max(m.radius, res));
    if (!s.ground.found)
      throw ParameterError(
          "a ground robot needs its camera's height above the ground, and it could not be "
          "measured: " +
          s.ground.reason +
          "; give --camera-height (robot.camera_height), e.g. --camera-height "
          "1.65 for KITTI's cameras");
    m.camera_height = s.ground.camera_height;
    s.camera_height_source = "measured";
    s.notes.push_back("camera height " + num(m.camera_height) +
                      " above the ground, measured from " + std::to_string(s.ground.inliers) +
                      " of " + std::to_string(s.ground.candidates) + " map points within " +
                      num(s.ground.radius) + " under the path (--camera-height decides)");
  }
  if (rs.step_given || !s.metric_defaults) {
    m.step = base.resolve(rs.step, "robot.step");
    s.sources.push_back({"step", rs.step_given ? "given" : "4x spacing"});
  } else {
    const double cap = s.scene == "road" ? kRoadStep : kIndoorStep;
    m.step = std::max(res, std::min(base.resolve({4.0, true}, "robot.step"), cap));
    s.sources.push_back({"step", "4x spacing, at most " + num(cap) + " m (" + s.scene +
                                     "), at least the resolution"});
  }
  if (rs.height.value > 0) {
    m.height = base.resolve(rs.height, "robot.height");
    s.sources.push_back({"height", "given"});
  } else {
    m.height = kHeightOverCamera * m.camera_height;
    s.sources.push_back({"height", num(kHeightOverCamera) + " x the camera height"});
  }
  if (m.step < res)
    throw ParameterError("a ground robot's step (" + num(m.step) +
                         ") is below the map's resolution (" + num(res) + "): give --step " +
                         num(res) + " (or --resolution " + num(m.step) + ")");
  if (!(m.height > m.step))
    throw ParameterError("a ground robot's height (" + num(m.height) +
                         ") must be above its step (" + num(m.step) + "): give --robot-height " +
                         num(std::max(2 * m.step, m.camera_height)) + " (or --step " +
                         num(std::max(res, m.height / 2)) + ")");
}

}  // namespace

RobotSetup setup_robot(const Config& cfg, const PointCloud& raw, const Trajectory& path,
                       const Trajectory& cameras, bool metric, LengthBase& base,
                       RobotContext& out) {
  const RobotStage& rs = cfg.robot;
  const bool ground = rs.type == RobotType::Ground;
  RobotSetup s;
  s.metric = metric;
  s.metric_defaults = metric && rs.type_given;
  s.speed = median_speed(path);
  if (s.metric_defaults) s.scene = !ground ? "aerial" : s.speed > kRoadSpeed ? "road" : "indoor";
  RobotModel m;
  m.type = rs.type;
  setup_up(cfg, path, cameras, s, m);
  if (rs.radius_given || !s.metric_defaults) {
    m.radius = base.resolve(rs.radius, "robot.radius");
    s.sources.push_back({"radius", rs.radius_given ? "given" : "3x spacing"});
  } else {
    m.radius = !ground ? kAerialRadius : s.scene == "road" ? kRoadRadius : kIndoorRadius;
    s.sources.push_back({"radius", "metric default (" + s.scene + ")"});
  }
  double res = base.resolve(cfg.octomap.resolution, "octomap.resolution");
  s.sources.push_back({"resolution", cfg.octomap.resolution_given ? "given" : "2x spacing"});
  if (!cfg.octomap.resolution_given && s.metric_defaults && m.radius > 0 && res > m.radius / 2) {
    res = m.radius / 2;
    s.sources.back().second = "half the robot's radius (2x spacing is coarser)";
  }
  if (s.metric_defaults)
    s.notes.push_back("metric defaults (" + s.scene +
                      (s.speed >= 0 ? ", median speed " + num(s.speed) + " m/s" : std::string()) +
                      "): radius " + num(m.radius) + " m, resolution " + num(res) + " m");
  if (ground) {
    setup_ground(cfg, raw, path, res, base, s, m);
    s.inflation_radius = rs.inflation_radius.value > 0
                             ? base.resolve(rs.inflation_radius, "robot.inflation_radius")
                             : 2 * m.radius;
    s.cost_scaling_factor = rs.cost_scaling_factor > 0 ? rs.cost_scaling_factor
                            : m.radius > 0             ? 3.0 / m.radius
                                                       : 10.0;
  }
  validate(m);
  out.robot = m;
  out.resolution = res;
  out.padding = cfg.planner.padding * res;
  return s;
}

namespace {

/// The smallest ESDF distance along each found plan, sampled every half cell.
std::vector<double> plan_distances(const planning::PlanReport& rep, const octo::Esdf& e) {
  std::vector<double> out;
  const double step = e.resolution / 2;
  for (const planning::Plan& p : rep.plans) {
    if (!p.found || p.waypoints.empty()) {
      out.push_back(-1);
      continue;
    }
    double best = e.at(p.waypoints.front());
    for (std::size_t i = 1; i < p.waypoints.size(); ++i) {
      const Eigen::Vector3d a = p.waypoints[i - 1], b = p.waypoints[i];
      const auto n = static_cast<std::size_t>(std::ceil((b - a).norm() / step));
      for (std::size_t k = 1; k <= n; ++k)
        best =
            std::min(best, e.at(a + (b - a) * (static_cast<double>(k) / static_cast<double>(n))));
    }
    out.push_back(std::isfinite(best) ? best : -1);
  }
  return out;
}

}  // namespace

void esdf_phase(const octo::OccupancyMap* raw, const octo::OccupancyMap* final_map, Result& r) {
  // 5e7 cells: 200 MB of floats, and 400 MB of doubles while it is computed.
  octo::EsdfParams ep;
  ep.max_cells = kEsdfMaxCells;
  try {
    if (final_map) {
      r.esdf = octo::compute_esdf(*final_map, ep);
      if (r.final.plans) r.final.plan_esdf_distance = plan_distances(*r.final.plans, *r.esdf);
    }
    if (raw && r.raw.plans)
      r.raw.plan_esdf_distance = plan_distances(*r.raw.plans, octo::compute_esdf(*raw, ep));
  } catch (const ParameterError& e) {
    r.esdf.reset();
    r.warnings.push_back(std::string("ESDF skipped: ") + e.what());
  }
}

}  // namespace slampost::pipeline
