// The viewing-distance filter (filters/vslam.hpp): the whole definition of the stage.
#include "slampost/filters/vslam.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  const Trajectory& kf = keyframes_of(s, ctx);
  filters::ViewingDistanceParams p;
  if (!s.text("attribute").empty()) p.attribute = s.text("attribute");
  p.max_distance = resolved(s, "max_distance", base);
  r.filter = filters::viewing_distance_filter(cloud, kf, p);
  r.parameters = {{"max_distance", p.max_distance}};
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "drop points farther than max_distance from the keyframe that observed them";

StageType viewing_distance() {
  StageType t = stage_type_of(
      "viewing-distance", StageRole::Filter, kSummary,
      {length("max_distance", {50.0, true}, false, "D"),
       text("attribute", "", "attribute holding the keyframe index (\"\": first_keyframe)")},
      true);
  t.run = run;
  t.example = "map.ply clean.ply --keyframes keyframes.txt --max-distance 5";
  return t;
}

}  // namespace slampost::pipeline::stages
