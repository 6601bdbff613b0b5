// The visibility filter (filters/visibility.hpp): the whole definition of the stage.
#include "slampost/filters/visibility.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline::stages {

namespace {

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  if (skipped_without_keyframes(s, cloud, ctx,
                                "false matches in space the cameras looked through stay", r))
    return;
  const Trajectory& kf = keyframes_of(s, ctx);
  filters::VisibilityParams p;
  if (!s.text("attribute").empty()) p.attribute = s.text("attribute");
  p.tolerance = resolved(s, "tolerance", base);
  p.margin = resolved(s, "margin", base);
  p.min_rays = s.integer("min_rays");
  p.support_radius = resolved(s, "support_radius", base);
  p.support_neighbors = s.integer("support_neighbors");
  p.parallel = ctx.parallel;
  auto res = filters::visibility_filter(cloud, kf, p);
  r.parameters = {{"tolerance", p.tolerance},
                  {"margin", p.margin},
                  {"min_rays", p.min_rays},
                  {"support_radius", p.support_radius},
                  {"support_neighbors", p.support_neighbors}};
  r.statistics = {{"rays", static_cast<double>(res.rays)},
                  {"origin_from_lists", static_cast<double>(res.origin_from_lists)},
                  {"origin_from_attribute", static_cast<double>(res.origin_from_attribute)},
                  {"origin_from_nearest", static_cast<double>(res.origin_from_nearest)},
                  {"unsupported", static_cast<double>(res.unsupported)},
                  {"cell_size", res.cell_size}};
  r.filter = std::move(res);
}

}  // namespace

/// What the stage does (its help and docstring).
constexpr const char* kSummary =
    "drop points that the rays from the keyframes to other points pass through (space the "
    "camera looked through cannot be solid)";

StageType visibility() {
  StageType t = stage_type_of(
      "visibility", StageRole::Filter, kSummary,
      {length("tolerance", {0.5, true}, true, "a ray passes through points within this of it"),
       length("margin", {4.0, true}, false, "each ray stops this far before its own point"),
       integer("min_rays", 2, 1, 1000000, "rays through a point that remove it"),
       length("support_radius", {3.0, true}, true, "radius of a ray's support"),
       integer("support_neighbors", 4, 0, 1000000,
               "only points with this many others within support_radius cast carving rays"),
       text("attribute", "",
            "attribute holding the observing keyframe (\"\": first_keyframe; without it, the "
            "nearest keyframe)"),
       skip_without_keyframes("without keyframes: skip (and report) instead of failing")},
      true);
  t.run = run;
  t.example = "map.ply clean.ply --keyframes keyframes.txt";
  return t;
}

}  // namespace slampost::pipeline::stages
