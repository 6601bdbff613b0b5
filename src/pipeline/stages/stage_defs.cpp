// The parameter builders and runner helpers the stage files share (stage_defs.hpp).
#include "stage_defs.hpp"

#include <numeric>

#include "slampost/core/error.hpp"

namespace slampost::pipeline::stages {

ParamSpec integer(std::string name, double fallback, double lo, double hi, std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Integer;
  p.fallback = fallback;
  p.min = lo;
  p.max = hi;
  p.help = std::move(help);
  return p;
}
ParamSpec number(std::string name, double fallback, double lo, double hi, std::string help) {
  ParamSpec p = integer(std::move(name), fallback, lo, hi, std::move(help));
  p.type = ParamType::Number;
  return p;
}
ParamSpec length(std::string name, search::Length fallback, bool positive, std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Length;
  p.fallback = fallback;
  p.min = 0;
  p.above_min = positive;
  p.max = kHuge;
  p.help = std::move(help);
  return p;
}
ParamSpec flag(std::string name, bool fallback, std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Flag;
  p.fallback = fallback;
  p.help = std::move(help);
  return p;
}
ParamSpec choice(std::string name, std::string fallback, std::vector<std::string> choices,
                 std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Choice;
  p.fallback = std::move(fallback);
  p.choices = std::move(choices);
  p.help = std::move(help);
  return p;
}
ParamSpec text(std::string name, std::string fallback, std::string help) {
  ParamSpec p = choice(std::move(name), std::move(fallback), {}, std::move(help));
  p.type = ParamType::Text;
  return p;
}
StageType stage_type_of(std::string name, StageRole role, std::string summary,
                        std::vector<ParamSpec> params, bool needs_keyframes) {
  StageType t;
  t.name = std::move(name);
  t.role = role;
  t.summary = std::move(summary);
  t.params = std::move(params);
  t.needs_keyframes = needs_keyframes;
  return t;
}
ParamSpec pipeline_only(ParamSpec p) {
  p.pipeline_only = true;
  return p;
}

ParamSpec duplicates() {
  return choice("duplicates", "keep", {"keep", "merge"},
                "exact duplicate positions: keep (PCL) or merge (collapse to the first copy)");
}
filters::Duplicates duplicates_of(const Stage& s) {
  return s.text("duplicates") == "merge" ? filters::Duplicates::Merge : filters::Duplicates::Keep;
}

SharedPass pcl_shared_pass(const Stage& s, SharedPass pass) {
  return s.text("duplicates") == "keep" && !s.flag("negative") ? pass : SharedPass::None;
}

ParamSpec skip_without_keyframes(const char* help) {
  return flag("skip_without_keyframes", false, help);
}

const Trajectory& keyframes_of(const Stage& s, const StageContext& ctx) {
  static const Trajectory none;
  if (s.spec().needs_keyframes && (!ctx.keyframes || ctx.keyframes->empty()))
    throw ParameterError(s.where + ": " + s.type + " needs the keyframe trajectory (--keyframes)");
  return ctx.keyframes ? *ctx.keyframes : none;
}

bool skipped_without_keyframes(const Stage& s, const PointCloud& cloud, const StageContext& ctx,
                               const std::string& what, StageResult& r) {
  if ((ctx.keyframes && !ctx.keyframes->empty()) || !s.flag("skip_without_keyframes")) return false;
  r.skipped = true;
  r.filter.kept.resize(cloud.size());
  std::iota(r.filter.kept.begin(), r.filter.kept.end(), 0u);
  r.parameters = {{"skipped_no_keyframes", 1}};
  r.warnings.push_back("stage '" + s.type + "' skipped: no keyframe trajectory (--keyframes), so " +
                       what);
  return true;
}

double resolved(const Stage& s, const char* name, LengthBase& base) {
  return base.resolve(s.length(name), s.type + "." + name);
}

std::vector<ParamSpec> free_space_params() {
  return {length("smooth_radius", {0.0, true}, false,
                 "first move every input point onto its own MLS surface over this radius "
                 "(order 2; a point with too few neighbours stays): the upsampler, the edge trim, "
                 "free space and keep_input then use the smoothed points; 0: off"),
          flag("keep_input", false,
               "also output every input point unchanged (after the trim and free space), so "
               "that no map point the filters kept is lost"),
          flag("trim_edges", false,
               "drop outputs past the edge of the input's surface: fewer than 3 input points "
               "within edge_radius, or their centroid more than edge_offset x edge_radius away "
               "(extrapolation, not interpolation)"),
          length("edge_radius", {8.0, true}, true, "neighbourhood of the edge test"),
          number("edge_offset", 0.45, 0, 1,
                 "largest centroid offset kept, a share of edge_radius (0.42: a straight edge)"),
          flag("free_space", false,
               "drop outputs that the rays from the keyframes to the input's points pass through "
               "(space the camera looked through; needs the keyframes)"),
          length("free_space_tolerance", {0.5, true}, true,
                 "a ray passes through outputs within this of it"),
          length("free_space_margin", {4.0, true}, false,
                 "each ray stops this far before the input point it observed"),
          integer("free_space_min_rays", 1, 1, 1000000, "rays through an output that drop it"),
          flag("skip_without_keyframes", false,
               "without keyframes: no free_space (reported) instead of failing"),
          text("target_spacing", "auto",
               "density by target t (docs/UPSAMPLING.md): no candidates finer than t, no added "
               "point closer than t to a kept input point, at most 64 per t x t: auto (the "
               "default, off for mls-smoothing: the larger of 0.25x and target_angle x the "
               "median viewing distance), off, a length or Nx"),
          number("target_angle", 0.001, 0, 1,
                 "auto's share of the median distance from the input points to the nearest "
                 "keyframe (radians: about half a pixel of a 640-pixel, 70-degree camera); 0: "
                 "0.25x only")};
}

}  // namespace slampost::pipeline::stages
