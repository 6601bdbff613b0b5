// Running one stage of the registry (stage.cpp): its runner (src/pipeline/stages/) with every
// length resolved against the stage's input spacing, an upsampler's common steps (smoothing,
// edge trim, free space, keep_input), and the report of what it did.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>

#include "slampost/core/error.hpp"
#include "slampost/filters/visibility.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/upsample/density.hpp"
#include "slampost/upsample/edge_trim.hpp"
#include "stages/stage_defs.hpp"

namespace slampost::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
using stages::format;

/// Keeps the upsampler's outputs `kept` (ascending): the cloud and, where the method made one,
/// the per-output source index, so the two stay aligned.
void keep_outputs(upsample::MlsResult& m, const std::vector<std::uint32_t>& kept) {
  m.cloud = m.cloud.select(kept);
  if (m.source.empty()) return;
  std::vector<std::uint32_t> src(kept.size());
  for (std::size_t i = 0; i < kept.size(); ++i) src[i] = m.source[kept[i]];
  m.source = std::move(src);
}

/// An upsampler's free_space: its outputs that the rays from the keyframes to its input's points
/// pass through are dropped (filters::visibility_filter with the input as the rays' ends; only
/// input points with 4 others within 3x cast rays, as the visibility stage's defaults).
void drop_free_space(const Stage& s, const PointCloud& input, const StageContext& ctx,
                     LengthBase& base, StageResult& r) {
  if ((!ctx.keyframes || ctx.keyframes->empty()) && s.flag("skip_without_keyframes")) {
    r.statistics.push_back({"free_space_skipped_no_keyframes", 1});
    r.warnings.push_back("stage '" + s.type +
                         "': free_space skipped: no keyframe trajectory (--keyframes), so the "
                         "upsampled points may fill space the cameras looked through");
    return;
  }
  if (!ctx.keyframes || ctx.keyframes->empty())
    throw ParameterError(s.where + ": " + s.type +
                         " with free_space needs the keyframe trajectory (--keyframes)");
  auto len = [&](const char* name) { return base.resolve(s.length(name), s.type + "." + name); };
  filters::VisibilityParams vp;
  vp.ray_ends = &input;
  vp.tolerance = len("free_space_tolerance");
  vp.margin = len("free_space_margin");
  vp.min_rays = s.integer("free_space_min_rays");
  vp.support_radius = base.resolve(search::Length{3.0, true}, s.type + ".free_space support");
  vp.support_neighbors = 4;
  vp.parallel = ctx.parallel;
  const filters::VisibilityResult v = filters::visibility_filter(r.mls.cloud, *ctx.keyframes, vp);
  r.parameters.insert(r.parameters.end(), {{"free_space_tolerance", vp.tolerance},
                                           {"free_space_margin", vp.margin},
                                           {"free_space_min_rays", vp.min_rays}});
  r.statistics.push_back({"free_space_removed", static_cast<double>(v.removed.size())});
  r.statistics.push_back({"free_space_rays", static_cast<double>(v.rays)});
  if (!v.removed.empty()) keep_outputs(r.mls, v.kept);
}

/// An upsampler's trim_edges: its outputs past the edge of its input's surface are dropped
/// (upsample::trim_edges with the input as the support).
void drop_edges(const Stage& s, const PointCloud& input, LengthBase& base, const Parallel& par,
                StageResult& r) {
  upsample::EdgeTrimParams ep;
  ep.radius = base.resolve(s.length("edge_radius"), s.type + ".edge_radius");
  ep.max_offset = s.number("edge_offset");
  ep.parallel = par;
  const upsample::EdgeTrimResult t = upsample::trim_edges(r.mls.cloud, input, ep);
  r.parameters.insert(r.parameters.end(),
                      {{"edge_radius", ep.radius}, {"edge_offset", ep.max_offset}});
  r.statistics.push_back({"edge_trimmed", static_cast<double>(t.removed.size())});
  if (!t.removed.empty()) keep_outputs(r.mls, t.kept);
}

/// An upsampler's keep_input: every input point appended to its output unchanged (a zero normal
/// and 0 for every attribute where the output has them, as Unfitted::Keep does; its own index
/// lists), its source its own index.
void append_input(const PointCloud& input, StageResult& r) {
  PointCloud& out = r.mls.cloud;
  const std::size_t n = out.size(), m = input.size();
  const bool with_source = r.mls.source.size() == n;
  out.positions.insert(out.positions.end(), input.positions.begin(), input.positions.end());
  if (!out.normals.empty()) out.normals.resize(n + m, Eigen::Vector3f::Zero());
  if (!out.colors.empty()) {
    if (input.colors.size() == m)
      out.colors.insert(out.colors.end(), input.colors.begin(), input.colors.end());
    else
      out.colors.resize(n + m, out.colors.front());
  }
  for (auto& a : out.attributes) a.values.resize(n + m, 0.0);
  for (auto& l : out.lists) {
    const IndexList* own = input.find_list(l.name);
    for (std::size_t i = 0; i < m; ++i)
      l.push_back(own ? own->of(i) : std::span<const std::uint32_t>{});
  }
  if (with_source)
    for (std::size_t i = 0; i < m; ++i) r.mls.source.push_back(static_cast<std::uint32_t>(i));
  r.statistics.push_back({"input_kept", static_cast<double>(m)});
}

/// An upsampler's smooth_radius: every input point moved onto its own MLS surface (method
/// none, order 2, over `radius`; the guard rails' defaults), in place, so the cloud keeps its
/// order, attributes and lists; a point without a fit (or whose projection a guard rail dropped)
/// keeps its position. Returns how many points moved.
std::size_t smooth_input(PointCloud& cloud, double radius, const Parallel& par) {
  upsample::MlsParams p;
  p.method = upsample::Method::None;
  p.search_radius = radius;
  p.parallel = par;
  const upsample::MlsResult m = upsample::mls(cloud, p);
  for (std::size_t k = 0; k < m.source.size(); ++k)
    cloud.positions[m.source[k]] = m.cloud.positions[k];
  return m.source.size();
}

/// An upsampler's target spacing (units; 0: off): target_spacing as given, or auto: the larger
/// of 0.25x and target_angle x the median distance from the input points to the nearest
/// keyframe position (0.25x alone without keyframes; 0, so off, when both are 0, as for
/// coincident points seen by no keyframe).
double target_spacing(const Stage& s, const PointCloud& input, const StageContext& ctx,
                      LengthBase& base, double& viewing_distance) {
  const std::string& text = s.text("target_spacing");
  if (text == "off") return 0.0;
  if (text != "auto")
    return base.resolve(search::parse_length(text, "target_spacing"), s.type + ".target_spacing");
  double t = 0.25 * base.spacing();
  const double angle = s.number("target_angle");
  if (angle > 0 && ctx.keyframes && !ctx.keyframes->empty()) {
    std::vector<Eigen::Vector3f> views;
    views.reserve(ctx.keyframes->size());
    for (const auto& v : ctx.keyframes->positions) views.push_back(v.cast<float>());
    const double d = upsample::median_viewing_distance(input.positions, views, ctx.parallel);
    viewing_distance = d;
    t = std::max(t, angle * d);
  }
  return t;
}

/// An upsampler's density by target: its outputs closer than t to an input point it keeps
/// (keep_input), or over the cap of their cell, dropped (upsample::thin_to_spacing).
void thin_outputs(const Stage& s, const PointCloud& input, double t, double viewing_distance,
                  const Parallel& par, StageResult& r) {
  upsample::DensityParams dp;
  dp.spacing = t;
  dp.existing = s.flag("keep_input") ? &input : nullptr;
  dp.parallel = par;
  const upsample::DensityResult d = upsample::thin_to_spacing(r.mls.cloud, dp);
  r.parameters.push_back({"target_spacing", t});
  if (viewing_distance > 0) r.parameters.push_back({"median_viewing_distance", viewing_distance});
  r.statistics.push_back({"target_near_input", static_cast<double>(d.near_existing)});
  r.statistics.push_back({"target_over_cap", static_cast<double>(d.over_cap)});
  if (d.kept.size() != r.mls.cloud.size()) keep_outputs(r.mls, d.kept);
}

StageResult run_checked_stage(const Stage& s, const PointCloud& raw_input,
                              const StageContext& ctx) {
  const auto t0 = Clock::now();
  StageResult r;
  r.role = s.role();
  LengthBase input_base(raw_input, ctx.parallel);
  // With smooth_radius (relative to the input as given) everything below works on the smoothed
  // points, and the stage's other lengths are relative to their spacing: the stage is the
  // mls-smoothing stage followed by this one.
  PointCloud smoothed;
  const bool smooth = r.role == StageRole::Upsampler && s.length("smooth_radius").value > 0;
  std::size_t moved = 0;
  double smooth_radius = 0;
  if (smooth) {
    smooth_radius = input_base.resolve(s.length("smooth_radius"), s.type + ".smooth_radius");
    smoothed = raw_input;
    moved = smooth_input(smoothed, smooth_radius, ctx.parallel);
  }
  const PointCloud& cloud = smooth ? smoothed : raw_input;
  LengthBase base = smooth ? LengthBase(cloud, ctx.parallel) : input_base;
  // The stage's own work (its file in src/pipeline/stages/), then an upsampler's common steps.
  r.name = s.type;
  if (!s.spec().run) throw ParameterError(s.where + ": " + s.type + " has no runner");
  StageContext own = ctx;
  double viewing = 0;
  if (r.role == StageRole::Upsampler)
    own.target_spacing = target_spacing(s, cloud, ctx, base, viewing);
  s.spec().run(s, cloud, own, base, r);
  if (smooth) {
    r.parameters.push_back({"smooth_radius", smooth_radius});
    r.statistics.push_back({"smoothed", static_cast<double>(moved)});
  }
  if (r.role == StageRole::Upsampler && s.flag("trim_edges"))
    drop_edges(s, cloud, base, ctx.parallel, r);
  if (r.role == StageRole::Upsampler && s.flag("free_space"))
    drop_free_space(s, cloud, ctx, base, r);
  if (own.target_spacing > 0) thin_outputs(s, cloud, own.target_spacing, viewing, ctx.parallel, r);
  if (r.role == StageRole::Upsampler && s.flag("keep_input")) append_input(cloud, r);
  r.median_spacing = base.used();
  r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return r;
}

/// A filter that removed more than kWarnRemovedShare of its input (StageResult::warnings).
void removed_share_warning(const PointCloud& cloud, StageResult& r) {
  const std::size_t n = cloud.size(), removed = r.filter.removed.size();
  if (r.role == StageRole::Filter &&
      static_cast<double>(removed) > kWarnRemovedShare * static_cast<double>(n))
    r.warnings.push_back(format(
        "stage '%s' removed %zu of %zu points (%.1f %%, more than half): check its parameters",
        r.name.c_str(), removed, n, 100.0 * static_cast<double>(removed) / static_cast<double>(n)));
}

}  // namespace

filters::TrajectoryClearanceParams robot_clearance(const RobotModel& robot, double resolution,
                                                   double padding) {
  // The octree's cells, measured as cube_touches_body measures them: a point goes when its
  // cell would touch the padded body somewhere on the path.
  filters::TrajectoryClearanceParams p;
  p.clearance = robot.radius + padding;
  p.cell_size = resolution;
  if (robot.type == RobotType::Ground)
    p.ground = filters::GroundBody{robot.up, robot.camera_height, robot.step, robot.height};
  return p;
}

StageResult run_stage(const Stage& s, const PointCloud& cloud, const StageContext& ctx) {
  validate(s);
  // An allocation failure says which stage, on how many points, and (where known) its size.
  const auto context = [&] {
    return "running the " + s.type + " stage on " + std::to_string(cloud.size()) + " points";
  };
  try {
    StageResult r = run_checked_stage(s, cloud, ctx);
    removed_share_warning(cloud, r);
    return r;
  } catch (const OutOfMemory& e) {
    if (!e.context().empty()) throw;
    throw OutOfMemory(e.bytes(), context());
  } catch (const std::bad_alloc&) {
    throw OutOfMemory(0, context());
  }
}

void to_json(nlohmann::ordered_json& j, const StageResult& r) {
  using json = nlohmann::ordered_json;
  j = json::object();
  j["name"] = r.name;
  j["role"] = r.role == StageRole::Filter ? "filter" : "upsampler";
  j["skipped"] = r.skipped;
  if (r.role == StageRole::Filter) {
    j["kept"] = r.filter.kept.size();
    j["removed"] = r.filter.removed.size();
    j["merged"] = r.filter.merged.size();
  } else {
    j["output_points"] = r.mls.cloud.size();
    j["mls"] = r.mls;
  }
  j["median_spacing"] = r.median_spacing;
  json p = json::object(), st = json::object();
  for (const auto& [k, v] : r.parameters) p[k] = v;
  for (const auto& [k, v] : r.statistics) st[k] = v;
  j["parameters"] = p;
  j["statistics"] = st;
  j["seconds"] = r.seconds;
}

}  // namespace slampost::pipeline
