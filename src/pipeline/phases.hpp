#pragma once
// Internal to src/pipeline: phases of pipeline::run that live beside pipeline.cpp: the
// alignment (align_phase.cpp), the planner's check (PlannerStage) and the ground robot's band it
// plans in (planner_phase.cpp).
#include <functional>
#include <string_view>
#include <vector>

#include "slampost/pipeline/pipeline.hpp"

namespace slampost::pipeline {

/// The map `cur` and keyframes `kf` brought into the ground-truth frame (when in.groundtruth is
/// given): r.alignment, the "align" stage report and its warnings; `tick` reports progress.
void align_phase(const Inputs& in, const Config& cfg, PointCloud& cur, Trajectory& kf, Result& r,
                 const std::function<void(std::string_view, double)>& tick);

/// The ground robot's band, (ground + step, ground + height] (metres along robot.up), over the
/// median ground height under the path.
octo::GridParams ground_band(const RobotModel& robot, const Trajectory& path);

/// Whether run() will make the planner's check (PlannerStage): with the octree and a path.
bool plans(const Config& cfg, const Inputs& in);

/// The planner's check of the raw and final maps, against the truth (`truth_points`, null when
/// there is none): r.raw.plans, r.final.plans and the "planner" stage report.
void planner_phase(const Config& cfg, const Trajectory& path, const RobotContext& rc_robot,
                   const octo::OccupancyMap& raw_map, const octo::OccupancyMap& final_map,
                   const std::vector<Eigen::Vector3f>* truth_points, Result& r,
                   const Parallel& par);

}  // namespace slampost::pipeline
