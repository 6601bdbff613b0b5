// The four MLS upsamplers (upsample/mls.hpp, PCL's MovingLeastSquares with its four methods):
// mls-smoothing (NONE), sample-local-plane, random-uniform-density and voxel-grid-dilation. They
// share the fit's parameters, the guard rails and the runner; each adds its method's own.
#include <algorithm>
#include <cmath>

#include "slampost/core/error.hpp"
#include "slampost/upsample/mls.hpp"
#include "slampost/upsample/refine.hpp"
#include "stage_defs.hpp"

namespace slampost::pipeline {

namespace {

/// A guard-rail length: "auto" (the search radius), "off" (disabled), a length or Nx.
double guard_length(const Stage& s, const char* name, LengthBase& base) {
  const std::string& t = s.text(name);
  if (t == "auto") return upsample::kAuto;
  if (t == "off") return std::numeric_limits<double>::infinity();
  return base.resolve(search::parse_length(t, name), s.type + "." + name);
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

namespace stages {

namespace {

/// refine_radius and max_distance: the outputs moved onto the input's surface fitted at them
/// (upsample::refine_onto_surface), then those farther than max_distance from every input point
/// dropped (upsample::near_support), the per-output sources kept aligned.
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
    if (k.removed.empty()) return;
    upsample::MlsResult& m = r.mls;
    m.cloud = m.cloud.select(k.kept);
    if (m.source.empty()) return;
    std::vector<std::uint32_t> src(k.kept.size());
    for (std::size_t i = 0; i < k.kept.size(); ++i) src[i] = m.source[k.kept[i]];
    m.source = std::move(src);
  }
}

/// Density by target: no candidates finer than the target spacing t, which would be thinned
/// away. The dilation's voxels are at least t, with the passes cut so that they reach no farther
/// than the ones asked for (at least 1); sample-local-plane's step is at least t.
void no_finer_than(double t, upsample::MlsParams& p) {
  if (!(t > 0)) return;
  if (p.method == upsample::Method::VoxelGridDilation && p.voxel_size < t) {
    const double reach = p.voxel_size * p.dilation_iterations;
    p.voxel_size = t;
    if (p.dilation_iterations > 0)
      p.dilation_iterations = std::max(1, static_cast<int>(std::ceil(reach / t - 1e-9)));
  }
  if (p.method == upsample::Method::SampleLocalPlane)
    p.upsampling_step = std::max(p.upsampling_step, t);
}

void run(const Stage& s, const PointCloud& cloud, const StageContext& ctx, LengthBase& base,
         StageResult& r) {
  upsample::MlsParams p = mls_params(s, base, ctx.parallel);
  no_finer_than(ctx.target_spacing, p);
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
    r.parameters.insert(r.parameters.end(),
                        {{"upsampling_radius", p.upsampling_radius}, {"step", p.upsampling_step}});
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

/// An MLS upsampler: the parameters they all have, the method's own, the guard rails and the
/// common steps (free_space_params).
StageType mls_stage(std::string name, std::string summary, std::vector<ParamSpec> own) {
  const upsample::MlsParams d;
  std::vector<ParamSpec> v{
      length("search_radius", {8.0, true}, true, "R: neighbourhood and weight scale"),
      integer("order", d.order, 0, 3, "polynomial order (0, 1: plane only)"),
      integer("min_neighbors", static_cast<double>(d.min_neighbors), 3, 1000000,
              "points within R (itself included) a fit needs; fewer: no outputs from it (PCL: 3)"),
      choice("projection", "simple", {"none", "simple", "orthogonal"}, "projection onto the fit")};
  v.insert(v.end(), own.begin(), own.end());
  const std::vector<ParamSpec> guards{
      number("max_points", static_cast<double>(d.max_output_points), 1, 1e9,
             "refuse (or with cap, thin to) more outputs"),
      flag("cap", false, "thin the output evenly to max_points instead of failing"),
      choice("unfitted", "drop", {"drop", "keep"},
             "points with too few neighbours for a fit: drop (PCL) or keep unchanged"),
      text("margin", "auto",
           "drop outputs outside the input's box grown by this: auto (R), off, "
           "a length or Nx"),
      text("max_height", "auto",
           "heights above this fall back to the plane: auto (R), off, a length or Nx"),
      flag("normals", false, "output normals and a curvature attribute"),
      length("refine_radius", {0.0, true}, false,
             "then move every output onto the MLS surface of the input fitted at the output "
             "itself (order and min_neighbors as above, over this radius): a hole is "
             "interpolated from all its sides; 0: off"),
      integer("refine_iterations", 1, 1, 10, "refine projections in a row"),
      length("max_distance", {0.0, true}, false,
             "then drop outputs farther than this from every input point; 0: off")};
  v.insert(v.end(), guards.begin(), guards.end());
  const std::vector<ParamSpec> fs = free_space_params();
  v.insert(v.end(), fs.begin(), fs.end());
  StageType t =
      stage_type_of(std::move(name), StageRole::Upsampler, std::move(summary), std::move(v), false);
  t.run = run;
  t.mls = true;
  t.short_names = {{"search_radius", "R"}, {"upsampling_radius", "u_r"}, {"step", "u_sz"},
                   {"density", "d"},       {"voxel_size", "s_vs"},       {"iterations", "d_i"},
                   {"order", "o"},         {"projection", "p"}};
  return t;
}

/// The sweep plan's cost of sample-local-plane: the samples per point.
double sample_local_plane_cost(const Stage& s) {
  const auto a = s.length("upsampling_radius"), b = s.length("step");
  if (a.relative == b.relative)
    return 2.0 + static_cast<double>(upsample::sample_local_plane_count(a.value, b.value));
  return 30.0;
}

double random_uniform_density_cost(const Stage& s) {
  return 2.0 + s.number("density") / 10.0;
}

/// The voxels the dilation adds grow with the passes squared over the voxel's area.
double voxel_grid_dilation_cost(const Stage& s) {
  const auto vs = s.length("voxel_size");
  const double v = vs.relative ? std::max(vs.value, 0.2) : 1.0;
  const double i = s.number("iterations");
  return 2.0 + 8.0 * (1.0 + i) * (1.0 + i) / (v * v);
}

}  // namespace

StageType mls_smoothing() {
  StageType t = mls_stage(
      "mls-smoothing",
      "MLS smoothing: every fitted point projected onto its surface (PCL method NONE)", {});
  // It moves points and adds none: no density target by default.
  for (auto& p : t.params)
    if (p.name == "target_spacing") p.fallback = std::string("off");
  t.example = "map.ply smooth.ply --search-radius 3x --normals";
  return t;
}

StageType sample_local_plane() {
  StageType t =
      mls_stage("sample-local-plane",
                "MLS upsampling: a grid of samples on each point's local plane, projected",
                {length("upsampling_radius", {1.5, true}, true, "disc radius a"),
                 length("step", {0.5, true}, true, "grid step s")});
  t.label_params = {"search_radius", "upsampling_radius", "step"};
  t.cost = sample_local_plane_cost;
  t.example =
      "map.ply dense.ply --method sample-local-plane --search-radius 0.03 --upsampling-radius "
      "0.025 --step 0.01";
  return t;
}

StageType random_uniform_density() {
  StageType t = mls_stage("random-uniform-density",
                          "MLS upsampling: random samples in each point's disc up to a density",
                          {integer("density", 100, 1, 1e8, "desired points within R"),
                           integer("seed", 0, 0, 9e15, "seed of the samples")});
  t.label_params = {"search_radius", "density"};
  t.cost = random_uniform_density_cost;
  t.example =
      "map.ply dense.ply --method random-uniform-density --search-radius 3x --density 100 --seed "
      "7 --json";
  return t;
}

StageType voxel_grid_dilation() {
  StageType t =
      mls_stage("voxel-grid-dilation",
                "MLS upsampling: the voxels of the input dilated, each voxel's corner projected",
                {length("voxel_size", {1.0, true}, true, "voxel edge"),
                 integer("iterations", 3, 0, 1000, "dilation passes")});
  t.label_params = {"search_radius", "voxel_size", "iterations"};
  t.cost = voxel_grid_dilation_cost;
  t.example =
      "map.ply dense.ply --method voxel-grid-dilation --search-radius 3x --voxel-size 0.5x "
      "--iterations 1";
  return t;
}

}  // namespace stages
}  // namespace slampost::pipeline
