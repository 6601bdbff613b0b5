// The trajectory-clearance filter (filters/vslam.hpp): an empty tube about the keyframe path,
// or the robot's body along the flown path; the whole definition of the stage.
#include <cmath>

#include "slampost/core/error.hpp"
#include "slampost/filters/vslam.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run_robot(const Stage& s, const PointCloud& cloud, const StageContext& ctx, StageResult& r) {
  if (!ctx.robot || !ctx.robot->path)
    throw ParameterError(s.where +
                         ": trajectory-clearance with robot needs the pipeline's "
                         "robot and OctoMap resolution (slampost process): give a clearance");
  filters::TrajectoryClearanceParams p =
      robot_clearance(ctx.robot->robot, ctx.robot->resolution, ctx.robot->padding);
  p.max_gap = record_gap(*ctx.robot->path);
  p.parallel = ctx.parallel;
  r.filter = filters::trajectory_clearance_filter(cloud, *ctx.robot->path, p);
  r.parameters = {{"clearance", p.clearance}, {"cell_size", p.cell_size}};
  if (std::isfinite(p.max_gap)) r.parameters.push_back({"max_gap", p.max_gap});
  if (p.ground)
    r.parameters.insert(r.parameters.end(),
                        {{"body_min", p.ground->min_height}, {"body_max", p.ground->max_height}});
}

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  if (skipped_without_keyframes(s, cloud, ctx, "the map is not cleared along the flown path", r))
    return;
  const Trajectory& kf = keyframes_of(s, ctx);
  if (s.flag("robot")) return run_robot(s, cloud, ctx, r);
  filters::TrajectoryClearanceParams p;
  p.clearance = resolved(s, "clearance", base);
  p.parallel = ctx.parallel;
  r.filter = filters::trajectory_clearance_filter(cloud, kf, p);
  r.parameters = {{"clearance", p.clearance}};
}

/// after_upsampling: the clearance it resolved applies again after every later upsampler
/// (unless it was skipped for want of keyframes).
bool repeats(const Stage& s, const Trajectory& keyframes) {
  return s.flag("after_upsampling") && !(keyframes.empty() && s.flag("skip_without_keyframes"));
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "drop points closer than clearance to the keyframe path (an empty tube), or, "
    "with robot, inside the robot's body along the path it flew";

StageType trajectory_clearance() {
  StageType t = stage_type_of(
      "trajectory-clearance", StageRole::Filter, kSummary,
      {length("clearance", {3.0, true}, false, "C"),
       pipeline_only(flag("robot", false,
                          "clear the robot's body (the robot section, measured on the OctoMap's "
                          "cells, with the planner's padding) "
                          "along the flown path (the ground truth when given): clearance unused")),
       pipeline_only(flag("after_upsampling", true,
                          "apply the same resolved clearance again after every later upsampler")),
       skip_without_keyframes("without keyframes: skip (and report) instead of failing")},
      true);
  t.run = run;
  t.repeats_after_upsampling = repeats;
  t.example = "map.ply clear.ply --keyframes keyframes.txt --clearance 0.5";
  return t;
}

}  // namespace slampost::pipeline::stages
