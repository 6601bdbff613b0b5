// Running one stage of the registry (stage.cpp): the filter or upsampler call with every length
// resolved against the stage's input spacing, and the report of what it did.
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
#include "slampost/search/kdtree.hpp"
#include "slampost/upsample/edge_trim.hpp"
#include "slampost/upsample/refine.hpp"
#include "slampost/upsample/surface.hpp"

namespace slampost::pipeline {

namespace {

using Clock = std::chrono::steady_clock;

/// printf into a std::string (the warnings' wording).
template <class... A>
std::string format(const char* f, A... a) {
  char b[320];
  std::snprintf(b, sizeof b, f, a...);
  return b;
}

filters::Duplicates duplicates_of(const Stage& s) {
  return s.text("duplicates") == "merge" ? filters::Duplicates::Merge : filters::Duplicates::Keep;
}

const Trajectory& keyframes_of(const Stage& s, const StageContext& ctx) {
  static const Trajectory none;
  if (s.spec().needs_keyframes && (!ctx.keyframes || ctx.keyframes->empty()))
    throw ParameterError(s.where + ": " + s.type + " needs the keyframe trajectory (--keyframes)");
  return ctx.keyframes ? *ctx.keyframes : none;
}

/// A guard-rail length: "auto" (the search radius), "off" (disabled), a length or Nx.
double guard_length(const Stage& s, const char* name, LengthBase& base) {
  const std::string& t = s.text(name);
  if (t == "auto") return upsample::kAuto;
  if (t == "off") return std::numeric_limits<double>::infinity();
  return base.resolve(search::parse_length(t, name), s.type + "." + name);
}

void run_filter(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
                StageResult& r) {
  auto len = [&](const char* name) { return base.resolve(s.length(name), s.type + "." + name); };
  const std::string& t = s.type;
  if ((t == "trajectory-clearance" || t == "visibility") &&
      (!ctx.keyframes || ctx.keyframes->empty()) && s.flag("skip_without_keyframes")) {
    r.skipped = true;
    r.filter.kept.resize(cloud.size());
    std::iota(r.filter.kept.begin(), r.filter.kept.end(), 0u);
    r.parameters = {{"skipped_no_keyframes", 1}};
    r.warnings.push_back("stage '" + t + "' skipped: no keyframe trajectory (--keyframes), so " +
                         (t == "visibility"
                              ? "false matches in space the cameras looked through stay"
                              : "the map is not cleared along the flown path"));
    return;
  }
  if (t == "statistical") {
    filters::StatisticalParams p;
    p.k = s.integer("k");
    p.std_mul = s.number("std");
    p.duplicates = duplicates_of(s);
    p.negative = s.flag("negative");
    p.parallel = ctx.parallel;
    auto res = filters::statistical_outlier_removal(cloud, p);
    r.parameters = {{"k", p.k}, {"std", p.std_mul}, {"threshold", res.threshold}};
    r.statistics = {{"mean", res.mean}, {"std", res.stddev}, {"threshold", res.threshold}};
    r.filter = std::move(res);
    if (cloud.size() > 1 && static_cast<std::size_t>(p.k) >= cloud.size() - 1)
      r.warnings.push_back(
          format("stage 'statistical': k %d is at least the %zu other points: every point's "
                 "mean distance is taken over all of them (PCL's semantics), so the filter only "
                 "sees the cloud's spread",
                 p.k, cloud.size() - 1));
  } else if (t == "radius") {
    filters::RadiusParams p;
    p.radius = len("radius");
    p.min_neighbors = s.integer("min_neighbors");
    p.duplicates = duplicates_of(s);
    p.negative = s.flag("negative");
    p.parallel = ctx.parallel;
    r.filter = filters::radius_outlier_removal(cloud, p);
    r.parameters = {{"radius", p.radius}, {"min_neighbors", p.min_neighbors}};
  } else if (t == "trajectory-distance") {
    const Trajectory& kf = keyframes_of(s, ctx);
    filters::TrajectoryDistanceParams p;
    p.max_distance = len("max_distance");
    p.parallel = ctx.parallel;
    auto res = filters::trajectory_distance_filter(cloud, kf, p);
    r.parameters = {{"max_distance", p.max_distance}};
    double dmax = 0;
    for (double x : res.distances) dmax = std::max(dmax, x);
    r.statistics = {{"max_point_distance", dmax}};
    r.filter = std::move(res);
  } else if (t == "trajectory-clearance") {
    const Trajectory& kf = keyframes_of(s, ctx);
    if (s.flag("robot")) {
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
        r.parameters.insert(r.parameters.end(), {{"body_min", p.ground->min_height},
                                                 {"body_max", p.ground->max_height}});
      return;
    }
    filters::TrajectoryClearanceParams p;
    p.clearance = len("clearance");
    p.parallel = ctx.parallel;
    r.filter = filters::trajectory_clearance_filter(cloud, kf, p);
    r.parameters = {{"clearance", p.clearance}};
  } else if (t == "observations") {
    filters::ObservationParams p;
    if (!s.text("attribute").empty()) p.attribute = s.text("attribute");
    p.min_observations = s.number("min");
    r.filter = filters::observation_filter(cloud, p);
    r.parameters = {{"min", p.min_observations}};
  } else if (t == "viewing-distance") {
    const Trajectory& kf = keyframes_of(s, ctx);
    filters::ViewingDistanceParams p;
    if (!s.text("attribute").empty()) p.attribute = s.text("attribute");
    p.max_distance = len("max_distance");
    r.filter = filters::viewing_distance_filter(cloud, kf, p);
    r.parameters = {{"max_distance", p.max_distance}};
  } else if (t == "visibility") {
    const Trajectory& kf = keyframes_of(s, ctx);
    filters::VisibilityParams p;
    if (!s.text("attribute").empty()) p.attribute = s.text("attribute");
    p.tolerance = len("tolerance");
    p.margin = len("margin");
    p.min_rays = s.integer("min_rays");
    p.support_radius = len("support_radius");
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
  } else {
    throw ParameterError(s.where + ": " + t + " is not a filter");
  }
}

}  // namespace

upsample::MlsParams mls_params(const Stage& s, LengthBase& base, const Parallel& parallel) {
  if (s.role() != StageRole::Upsampler)
    throw ParameterError(s.where + ": " + s.type + " is not an upsampler");
  auto len = [&](const char* name) { return base.resolve(s.length(name), s.type + "." + name); };
  upsample::MlsParams p;
  p.method = upsampler_method(s.type);
  p.search_radius = len("search_radius");
  p.order = s.integer("order");
  p.min_neighbors = static_cast<std::size_t>(s.integer("min_neighbors"));
  p.projection = upsample::projection_from_string(s.text("projection"));
  if (p.method == upsample::Method::SampleLocalPlane) {
    p.upsampling_radius = len("upsampling_radius");
    p.upsampling_step = len("step");
  }
  if (p.method == upsample::Method::RandomUniformDensity) {
    p.point_density = s.integer("density");
    p.seed = static_cast<std::uint64_t>(s.number("seed"));
  }
  if (p.method == upsample::Method::VoxelGridDilation) {
    p.voxel_size = len("voxel_size");
    p.dilation_iterations = s.integer("iterations");
  }
  p.max_output_points = static_cast<std::size_t>(s.number("max_points"));
  p.output_limit = s.flag("cap") ? upsample::OutputLimit::Cap : upsample::OutputLimit::Fail;
  p.unfitted = s.text("unfitted") == "keep" ? upsample::Unfitted::Keep : upsample::Unfitted::Drop;
  p.bounds_margin = guard_length(s, "margin", base);
  p.max_height = guard_length(s, "max_height", base);
  p.compute_normals = s.flag("normals");
  p.parallel = parallel;
  return p;
}

namespace {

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

/// An MLS upsampler's refine_radius and max_distance: its outputs moved onto the input's surface
/// fitted at them (upsample::refine_onto_surface), then those farther than max_distance from
/// every input point dropped (upsample::near_support).
void refine_outputs(const Stage& s, const PointCloud& input, LengthBase& base,
                    const upsample::MlsParams& mp, StageResult& r) {
  if (s.length("refine_radius").value > 0) {
    upsample::RefineParams rp;
    rp.radius = base.resolve(s.length("refine_radius"), s.type + ".refine_radius");
    rp.order = mp.order;
    rp.min_neighbors = std::max<std::size_t>(mp.min_neighbors, 3);
    rp.iterations = s.integer("refine_iterations");
    rp.parallel = mp.parallel;
    const upsample::RefineResult f = upsample::refine_onto_surface(r.mls.cloud, input, rp);
    r.parameters.insert(r.parameters.end(),
                        {{"refine_radius", rp.radius}, {"refine_iterations", rp.iterations}});
    r.statistics.insert(r.statistics.end(), {{"refined", static_cast<double>(f.moved)},
                                             {"refine_unfitted", static_cast<double>(f.unfitted)},
                                             {"refine_too_far", static_cast<double>(f.too_far)}});
  }
  if (s.length("max_distance").value > 0) {
    const double d = base.resolve(s.length("max_distance"), s.type + ".max_distance");
    const upsample::NearResult k = upsample::near_support(r.mls.cloud, input, d, mp.parallel);
    r.parameters.push_back({"max_distance", d});
    r.statistics.push_back({"far_from_input", static_cast<double>(k.removed.size())});
    if (!k.removed.empty()) keep_outputs(r.mls, k.kept);
  }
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

/// The camera each point was seen from: its first_keyframe, else the nearest keyframe position.
std::vector<Eigen::Vector3d> viewpoints_of(const PointCloud& cloud, const Trajectory& kf,
                                           const Parallel& par) {
  std::vector<Eigen::Vector3d> v(cloud.size());
  const Attribute* a = cloud.find_attribute("first_keyframe");
  std::vector<Eigen::Vector3f> cams;
  for (const auto& c : kf.positions) cams.push_back(c.cast<float>());
  const search::KdTree tree(cams);
  par.for_range(cloud.size(), 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const double k = a ? a->values[i] : -1.0;
      if (k >= 0 && k < static_cast<double>(kf.size()) && k == std::floor(k)) {
        v[i] = kf.positions[static_cast<std::size_t>(k)];
      } else {
        std::uint32_t j = 0;
        double d2 = 0;
        tree.nearest(cloud.positions[i], &j, &d2);
        v[i] = kf.positions[j];
      }
    }
  });
  return v;
}

/// The surface upsampler (upsample/surface.hpp): normals toward the keyframes when there are.
void run_surface(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
                 StageResult& r) {
  auto len = [&](const char* name) { return base.resolve(s.length(name), s.type + "." + name); };
  upsample::SurfaceParams p;
  p.depth = s.integer("depth");
  p.scale = s.number("scale");
  p.normal_neighbors = s.integer("normal_neighbors");
  p.density_quantile = s.number("density_quantile");
  p.max_distance = len("max_distance");
  p.spacing = len("spacing");
  p.max_output_points = static_cast<std::size_t>(s.number("max_points"));
  p.parallel = ctx.parallel;
  std::vector<Eigen::Vector3d> views;
  if (ctx.keyframes && !ctx.keyframes->empty())
    views = viewpoints_of(cloud, *ctx.keyframes, ctx.parallel);
  p.viewpoints = views;
  upsample::SurfaceResult sr = upsample::surface(cloud, p);
  r.mls.cloud = std::move(sr.cloud);
  r.mls.input_points = cloud.size();
  r.parameters = {{"depth", p.depth},
                  {"max_distance", p.max_distance},
                  {"spacing", p.spacing},
                  {"density_quantile", p.density_quantile},
                  {"oriented_by_keyframes", views.empty() ? 0.0 : 1.0}};
  r.statistics = {{"mesh_vertices", static_cast<double>(sr.mesh_vertices)},
                  {"mesh_triangles", static_cast<double>(sr.mesh_triangles)},
                  {"trimmed_by_density", static_cast<double>(sr.trimmed_by_density)},
                  {"trimmed_by_distance", static_cast<double>(sr.trimmed_by_distance)},
                  {"kept_triangles", static_cast<double>(sr.kept_triangles)}};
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
  if (r.role == StageRole::Filter) {
    r.name = s.type;
    run_filter(s, cloud, ctx, base, r);
  } else if (s.type == "surface") {
    r.name = "upsample:surface";
    run_surface(s, cloud, ctx, base, r);
  } else {
    const upsample::MlsParams p = mls_params(s, base, ctx.parallel);
    r.name = "upsample:" + std::string(upsample::to_string(p.method));
    r.mls = upsample::mls(cloud, p);
    const upsample::MlsResult& m = r.mls;
    r.parameters = {{"search_radius", p.search_radius},
                    {"order", p.order},
                    {"unfitted", static_cast<double>(m.unfitted + m.degenerate)},
                    {"dropped_outside_bounds", static_cast<double>(m.dropped_outside_bounds)},
                    {"height_limited", static_cast<double>(m.height_limited)}};
    if (p.method == upsample::Method::VoxelGridDilation)
      r.parameters.insert(r.parameters.end(),
                          {{"voxel_size", p.voxel_size}, {"iterations", p.dilation_iterations}});
    if (p.method == upsample::Method::SampleLocalPlane)
      r.parameters.insert(r.parameters.end(), {{"upsampling_radius", p.upsampling_radius},
                                               {"step", p.upsampling_step}});
    if (p.method == upsample::Method::RandomUniformDensity)
      r.parameters.push_back({"density", p.point_density});
    refine_outputs(s, cloud, base, p, r);

    const std::size_t n = cloud.size(), unfitted = m.unfitted + m.degenerate;
    if (static_cast<double>(unfitted) > kWarnRemovedShare * static_cast<double>(n))
      r.warnings.push_back(
          format("stage '%s' could not fit %zu of %zu points (%.1f %%, more than half: too few "
                 "or coincident neighbours within the search radius %g): check search_radius",
                 r.name.c_str(), unfitted, n,
                 100.0 * static_cast<double>(unfitted) / static_cast<double>(n), p.search_radius));
  }
  if (smooth) {
    r.parameters.push_back({"smooth_radius", smooth_radius});
    r.statistics.push_back({"smoothed", static_cast<double>(moved)});
  }
  if (r.role == StageRole::Upsampler && s.flag("trim_edges"))
    drop_edges(s, cloud, base, ctx.parallel, r);
  if (r.role == StageRole::Upsampler && s.flag("free_space"))
    drop_free_space(s, cloud, ctx, base, r);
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
