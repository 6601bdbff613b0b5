// The trajectory-distance filter (filters/vslam.hpp): the whole definition of the stage.
#include <algorithm>

#include "slampost/filters/vslam.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  const Trajectory& kf = keyframes_of(s, ctx);
  filters::TrajectoryDistanceParams p;
  p.max_distance = resolved(s, "max_distance", base);
  p.parallel = ctx.parallel;
  auto res = filters::trajectory_distance_filter(cloud, kf, p);
  r.parameters = {{"max_distance", p.max_distance}};
  double dmax = 0;
  for (double x : res.distances) dmax = std::max(dmax, x);
  r.statistics = {{"max_point_distance", dmax}};
  r.filter = std::move(res);
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "drop points farther than max_distance from every keyframe position";

StageType trajectory_distance() {
  StageType t = stage_type_of("trajectory-distance", StageRole::Filter, kSummary,
                              {length("max_distance", {50.0, true}, false, "D")}, true);
  t.run = run;
  t.example = "MapPoints.txt near.ply --keyframes KeyFrameTrajectory.txt --max-distance 8";
  return t;
}

}  // namespace slampost::pipeline::stages
