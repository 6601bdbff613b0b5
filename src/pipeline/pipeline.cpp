#include "slampost/pipeline/pipeline.hpp"

#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <nlohmann/json.hpp>
#include <set>

#include "slampost/core/error.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/io/file.hpp"
#include "mls_params.hpp"
#include "yaml_util.hpp"

namespace slampost::pipeline {

Config default_config() {
  Config c;
  FilterStage sor;
  sor.kind = FilterStage::Kind::Statistical;
  sor.k = 50;
  sor.std_mul = 1.8;  // the study's best statistical filter (table 1)
  sor.where = "defaults";
  c.filters.push_back(sor);
  // Isolated false matches, which the statistical filter misses when far gross outliers
  // inflate its standard deviation (measured on the simulated presets: docs/PIPELINE.md).
  FilterStage ror;
  ror.kind = FilterStage::Kind::Radius;
  ror.radius = {6.0, true};
  ror.min_neighbors = 2;
  ror.where = "defaults";
  c.filters.push_back(ror);
  // Nothing solid can be where the camera moved: an empty tube around the keyframe path,
  // before and after upsampling. 6.5x = the default robot radius (3x) plus the diagonal of a
  // default OctoMap cell (2x * sqrt 3), so no occupied cell of the default octree comes within
  // the robot radius of the path. Skipped (and reported) without keyframes.
  FilterStage tube;
  tube.kind = FilterStage::Kind::TrajectoryClearance;
  tube.clearance = {6.5, true};
  tube.skip_without_keyframes = true;
  tube.where = "defaults";
  c.filters.push_back(tube);
  return c;
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

using namespace detail;

FilterStage parse_filter(const Ctx& c, const YAML::Node& item) {
  if (!item.IsMap() || item.size() != 1)
    c.fail(item, "filters: each entry is one 'name: {parameters}' mapping");
  const auto kv = *item.begin();
  const std::string name = kv.first.Scalar();
  const YAML::Node p = kv.second.IsNull() ? YAML::Node(YAML::NodeType::Map) : kv.second;
  FilterStage f;
  f.where = c.where(kv.first);
  const std::string key = "filters." + name;
  auto dup = [&](const YAML::Node& n) {
    return choice(c, n, key + ".duplicates", {"keep", "merge"}) == "merge"
               ? filters::Duplicates::Merge
               : filters::Duplicates::Keep;
  };
  if (name == "statistical") {
    f.kind = FilterStage::Kind::Statistical;
    keys(c, p, key, {"k", "std", "duplicates"});
    if (p["k"]) f.k = integer(c, p["k"], key + ".k", 1, 100000);
    if (p["std"]) f.std_mul = number(c, p["std"], key + ".std", -1e6, 1e6);
    if (p["duplicates"]) f.duplicates = dup(p["duplicates"]);
  } else if (name == "radius") {
    f.kind = FilterStage::Kind::Radius;
    keys(c, p, key, {"radius", "min_neighbors", "duplicates"});
    if (p["radius"]) f.radius = length(c, p["radius"], key + ".radius");
    if (p["min_neighbors"])
      f.min_neighbors = integer(c, p["min_neighbors"], key + ".min_neighbors", 0, 1000000);
    if (p["duplicates"]) f.duplicates = dup(p["duplicates"]);
    if (f.radius.value <= 0) c.fail(p["radius"], key + ".radius must be > 0");
  } else if (name == "trajectory-distance") {
    f.kind = FilterStage::Kind::TrajectoryDistance;
    keys(c, p, key, {"max_distance"});
    if (p["max_distance"]) f.max_distance = length(c, p["max_distance"], key + ".max_distance");
  } else if (name == "observations") {
    f.kind = FilterStage::Kind::Observations;
    keys(c, p, key, {"min", "attribute"});
    if (p["min"]) f.min_observations = number(c, p["min"], key + ".min", 0, 1e9);
    if (p["attribute"]) f.attribute = scalar(c, p["attribute"], key + ".attribute");
  } else if (name == "viewing-distance") {
    f.kind = FilterStage::Kind::ViewingDistance;
    keys(c, p, key, {"max_distance", "attribute"});
    if (p["max_distance"]) f.max_distance = length(c, p["max_distance"], key + ".max_distance");
    if (p["attribute"]) f.attribute = scalar(c, p["attribute"], key + ".attribute");
  } else if (name == "trajectory-clearance") {
    f.kind = FilterStage::Kind::TrajectoryClearance;
    keys(c, p, key, {"clearance", "after_upsampling", "skip_without_keyframes"});
    if (p["clearance"]) f.clearance = length(c, p["clearance"], key + ".clearance");
    if (p["skip_without_keyframes"])
      f.skip_without_keyframes =
          boolean(c, p["skip_without_keyframes"], key + ".skip_without_keyframes");
    if (p["after_upsampling"])
      f.after_upsampling = boolean(c, p["after_upsampling"], key + ".after_upsampling");
  } else {
    c.fail(kv.first, "unknown filter '" + name +
                         "' (allowed: statistical, radius, trajectory-distance, observations, "
                         "viewing-distance, trajectory-clearance)");
  }
  return f;
}

}  // namespace

Config parse_config(std::string_view yaml, std::string_view source) {
  Ctx c{std::string(source)};
  YAML::Node root;
  try {
    root = YAML::Load(std::string(yaml));
  } catch (const YAML::Exception& e) {
    throw ParameterError(c.source + ":" + std::to_string(e.mark.line + 1) + ":" +
                         std::to_string(e.mark.column + 1) + ": YAML syntax error: " + e.msg);
  }
  Config cfg = default_config();
  cfg.source = c.source;
  if (root.IsNull()) return cfg;
  keys(c, root, "pipeline", {"align", "filters", "upsample", "evaluate", "octomap", "outputs"});
  if (const YAML::Node a = root["align"]) {
    keys(c, a, "align", {"method", "t_max_diff", "t_offset"});
    if (a["method"])
      cfg.align.method = align::method_from_string(
          choice(c, a["method"], "align.method", {"sim3", "se3", "per-axis", "origin", "none"}));
    if (a["t_max_diff"])
      cfg.align.t_max_diff = number(c, a["t_max_diff"], "align.t_max_diff", 0, 1e9);
    if (a["t_offset"]) cfg.align.t_offset = number(c, a["t_offset"], "align.t_offset", -1e12, 1e12);
  }
  if (const YAML::Node f = root["filters"]) {
    cfg.filters.clear();
    if (!f.IsNull()) {
      if (!f.IsSequence()) c.fail(f, "filters: expected a list (- statistical: {k: 50, std: 1.8})");
      for (const auto& item : f) cfg.filters.push_back(parse_filter(c, item));
    }
  }
  if (const YAML::Node u = root["upsample"]) {
    auto& s = cfg.upsample;
    keys(c, u, "upsample",
         {"method", "search_radius", "order", "projection", "upsampling_radius", "step", "density",
          "voxel_size", "iterations", "seed", "max_points"});
    if (u["method"]) {
      const std::string m = choice(
          c, u["method"], "upsample.method",
          {"off", "none", "sample-local-plane", "random-uniform-density", "voxel-grid-dilation"});
      s.enabled = m != "off";
      if (s.enabled) s.method = upsample::method_from_string(m);
    }
    if (u["search_radius"])
      s.search_radius = length(c, u["search_radius"], "upsample.search_radius");
    if (u["order"]) s.order = integer(c, u["order"], "upsample.order", 0, 3);
    if (u["projection"])
      s.projection = upsample::projection_from_string(
          choice(c, u["projection"], "upsample.projection", {"none", "simple", "orthogonal"}));
    if (u["upsampling_radius"])
      s.upsampling_radius = length(c, u["upsampling_radius"], "upsample.upsampling_radius");
    if (u["step"]) s.step = length(c, u["step"], "upsample.step");
    if (u["density"]) s.density = integer(c, u["density"], "upsample.density", 1, 100000000);
    if (u["voxel_size"]) s.voxel_size = length(c, u["voxel_size"], "upsample.voxel_size");
    if (u["iterations"]) s.iterations = integer(c, u["iterations"], "upsample.iterations", 0, 1000);
    if (u["seed"])
      s.seed = static_cast<std::uint64_t>(number(c, u["seed"], "upsample.seed", 0, 9e15));
    if (u["max_points"])
      s.max_points =
          static_cast<std::size_t>(number(c, u["max_points"], "upsample.max_points", 1, 1e12));
    for (const char* k : {"search_radius", "upsampling_radius", "step", "voxel_size"})
      if (u[k] && !(length(c, u[k], k).value > 0))
        c.fail(u[k], std::string("upsample.") + k + " must be > 0");
  }
  if (const YAML::Node e = root["evaluate"]) {
    keys(c, e, "evaluate", {"tau", "crop", "crop_margin"});
    if (e["tau"]) {
      cfg.evaluate.taus.clear();
      if (e["tau"].IsSequence())
        for (const auto& t : e["tau"])
          cfg.evaluate.taus.push_back(number(c, t, "evaluate.tau", 1e-12, 1e12));
      else
        cfg.evaluate.taus.push_back(number(c, e["tau"], "evaluate.tau", 1e-12, 1e12));
    }
    if (e["crop"]) {
      const std::string m = choice(c, e["crop"], "evaluate.crop", {"none", "box"});
      cfg.evaluate.crop = m == "box" ? metrics::Crop::MapBox : metrics::Crop::None;
    }
    if (e["crop_margin"])
      cfg.evaluate.crop_margin = number(c, e["crop_margin"], "evaluate.crop_margin", 0, 1e12);
  }
  if (const YAML::Node o = root["octomap"]) {
    keys(c, o, "octomap",
         {"enabled", "resolution", "rays", "max_range", "robot_radius", "prob_hit", "prob_miss"});
    if (o["prob_hit"])
      cfg.octomap.prob_hit = number(c, o["prob_hit"], "octomap.prob_hit", 0.5000001, 0.9999999);
    if (o["prob_miss"])
      cfg.octomap.prob_miss = number(c, o["prob_miss"], "octomap.prob_miss", 0.0000001, 0.4999999);
    if (o["enabled"]) cfg.octomap.enabled = boolean(c, o["enabled"], "octomap.enabled");
    if (o["resolution"]) cfg.octomap.resolution = length(c, o["resolution"], "octomap.resolution");
    if (o["rays"]) cfg.octomap.rays = boolean(c, o["rays"], "octomap.rays");
    if (o["max_range"])
      cfg.octomap.max_range = number(c, o["max_range"], "octomap.max_range", -1, 1e12);
    if (o["robot_radius"])
      cfg.octomap.robot_radius = length(c, o["robot_radius"], "octomap.robot_radius");
    if (o["resolution"] && !(cfg.octomap.resolution.value > 0))
      c.fail(o["resolution"], "octomap.resolution must be > 0");
  }
  if (const YAML::Node o = root["outputs"]) {
    keys(c, o, "outputs", {"stages"});
    if (o["stages"]) cfg.write_stages = boolean(c, o["stages"], "outputs.stages");
  }
  return cfg;
}

Config read_config(const std::filesystem::path& path) {
  return parse_config(io::read_file(path), path.string());
}

// ---------------------------------------------------------------- running

namespace {

std::size_t count_labelled(const PointCloud& c, std::span<const std::uint32_t> idx) {
  const Attribute* a = c.find_attribute("is_outlier");
  if (!a) return 0;
  std::size_t n = 0;
  for (auto i : idx) n += a->values[i] != 0.0;
  return n;
}

/// Lengths of one stage: "Nx" resolves against the median spacing of `cloud`, computed once, on
/// first need.
struct LazySpacing {
  const PointCloud& cloud;
  const Parallel& par;
  double sp = std::numeric_limits<double>::quiet_NaN();
  double resolve(const search::Length& l) {
    if (l.relative && std::isnan(sp)) sp = search::compute_spacing(cloud, par).median;
    return l.resolve(sp);
  }
  /// The spacing when a length needed it, else 0.
  double used() const { return std::isnan(sp) ? 0.0 : sp; }
};

MapFigures figures(const PointCloud& map, const Config& cfg, const Inputs& in, const Trajectory& kf,
                   const Trajectory& path, const octo::CellKeys* reference_cells, double resolution,
                   double robot_radius, const Parallel& par,
                   std::unique_ptr<octo::OccupancyMap>* keep) {
  MapFigures f;
  f.points = map.size();
  if (in.reference && !map.empty()) {
    metrics::EvalParams ep;
    ep.taus = cfg.evaluate.taus;
    ep.crop = cfg.evaluate.crop;
    ep.crop_margin = cfg.evaluate.crop_margin;
    ep.parallel = par;
    f.eval = metrics::evaluate(map, *in.reference, ep);
  }
  if (cfg.octomap.enabled && !map.empty()) {
    octo::OccupancyParams op;
    op.resolution = resolution;
    op.rays = cfg.octomap.rays && !kf.empty();
    op.max_range = cfg.octomap.max_range;
    op.prob_hit = cfg.octomap.prob_hit;
    op.prob_miss = cfg.octomap.prob_miss;
    auto m = std::make_unique<octo::OccupancyMap>(octo::build_occupancy_map(map, kf, op));
    f.octomap = m->stats();
    f.planning = octo::planning_figures(*m, path, robot_radius,
                                        reference_cells ? *reference_cells : octo::CellKeys{});
    if (keep) *keep = std::move(m);
  }
  return f;
}

}  // namespace

namespace {
std::string filter_name(FilterStage::Kind k) {
  switch (k) {
    case FilterStage::Kind::Statistical:
      return "statistical";
    case FilterStage::Kind::Radius:
      return "radius";
    case FilterStage::Kind::TrajectoryDistance:
      return "trajectory-distance";
    case FilterStage::Kind::Observations:
      return "observations";
    case FilterStage::Kind::ViewingDistance:
      return "viewing-distance";
    case FilterStage::Kind::TrajectoryClearance:
      return "trajectory-clearance";
  }
  return "?";
}
}  // namespace

std::vector<std::string> stage_names(const Inputs& in, const Config& cfg) {
  std::vector<std::string> v;
  if (in.groundtruth) v.emplace_back("align");
  bool tube = false;
  for (const auto& f : cfg.filters) {
    v.push_back(filter_name(f.kind));
    tube |= f.kind == FilterStage::Kind::TrajectoryClearance && f.after_upsampling &&
            !(in.keyframes.empty() && f.skip_without_keyframes);
  }
  if (cfg.upsample.enabled) {
    v.push_back("upsample:" + std::string(upsample::to_string(cfg.upsample.method)));
    for (const auto& f : cfg.filters)
      if (tube && f.kind == FilterStage::Kind::TrajectoryClearance && f.after_upsampling)
        v.emplace_back("trajectory-clearance-after-upsampling");
  }
  v.emplace_back("evaluate+octomap");
  return v;
}

Result run(const Inputs& in, const Config& cfg, const Parallel& par, const Progress& progress) {
  const auto t0 = Clock::now();
  auto tick = [&](std::string_view s, double f) {
    if (progress) progress(s, f);
  };
  Result r;
  in.map.validate();
  in.keyframes.validate();
  PointCloud cur = in.map;
  Trajectory kf = in.keyframes;
  if (const Attribute* a = cur.find_attribute("is_outlier"))
    for (double v : a->values) r.labelled_outliers += v != 0.0;

  // 1. Alignment to ground truth.
  if (in.groundtruth) {
    tick("align", 0);
    const auto ta = Clock::now();
    if (kf.empty())
      throw ParameterError("aligning to ground truth needs the keyframe trajectory (--keyframes)");
    align::AlignParams ap;
    ap.method = cfg.align.method;
    ap.association.t_max_diff = cfg.align.t_max_diff;
    ap.association.t_offset = cfg.align.t_offset;
    r.alignment = align::align_trajectories(*in.groundtruth, kf, ap);
    cur = align::apply(r.alignment->alignment, cur);
    kf = align::apply(r.alignment->alignment, kf);
    StageReport s;
    s.name = "align";
    s.input_points = s.output_points = cur.size();
    s.seconds = since(ta);
    s.parameters = {{"scale", r.alignment->alignment.scale},
                    {"ape_rmse", r.alignment->ape.rmse},
                    {"pairs", static_cast<double>(r.alignment->ape.pairs)}};
    r.stages.push_back(s);
    tick("align", 1);
  }
  const Trajectory& path = in.groundtruth ? *in.groundtruth : kf;
  const PointCloud raw = cur;

  // 2. Outlier filters, in order. Removed points keep their attributes plus the stage index.
  std::vector<double> clearances;  // trajectory-clearance stages to repeat after upsampling
  for (std::size_t si = 0; si < cfg.filters.size(); ++si) {
    const FilterStage& f = cfg.filters[si];
    tick(filter_name(f.kind), 0);
    const auto ts = Clock::now();
    StageReport s;
    s.input_points = cur.size();
    filters::FilterResult fr;
    LazySpacing len{cur, par};
    auto resolve = [&](const search::Length& l) { return len.resolve(l); };
    switch (f.kind) {
      case FilterStage::Kind::Statistical: {
        s.name = filter_name(f.kind);
        filters::StatisticalParams p;
        p.k = f.k;
        p.std_mul = f.std_mul;
        p.duplicates = f.duplicates;
        p.parallel = par;
        auto res = filters::statistical_outlier_removal(cur, p);
        s.parameters = {{"k", f.k}, {"std", f.std_mul}, {"threshold", res.threshold}};
        fr = std::move(res);
        break;
      }
      case FilterStage::Kind::Radius: {
        s.name = filter_name(f.kind);
        filters::RadiusParams p;
        p.radius = resolve(f.radius);
        p.min_neighbors = f.min_neighbors;
        p.duplicates = f.duplicates;
        p.parallel = par;
        fr = filters::radius_outlier_removal(cur, p);
        s.parameters = {{"radius", p.radius}, {"min_neighbors", f.min_neighbors}};
        break;
      }
      case FilterStage::Kind::TrajectoryDistance: {
        s.name = filter_name(f.kind);
        if (kf.empty())
          throw ParameterError(f.where +
                               ": trajectory-distance needs the keyframe trajectory (--keyframes)");
        filters::TrajectoryDistanceParams p;
        p.max_distance = resolve(f.max_distance);
        p.parallel = par;
        fr = filters::trajectory_distance_filter(cur, kf, p);
        s.parameters = {{"max_distance", p.max_distance}};
        break;
      }
      case FilterStage::Kind::TrajectoryClearance: {
        s.name = filter_name(f.kind);
        if (kf.empty() && f.skip_without_keyframes) {
          fr.kept.resize(cur.size());
          std::iota(fr.kept.begin(), fr.kept.end(), 0u);
          s.parameters = {{"skipped_no_keyframes", 1}};
          break;
        }
        if (kf.empty())
          throw ParameterError(
              f.where + ": trajectory-clearance needs the keyframe trajectory (--keyframes)");
        filters::TrajectoryClearanceParams p;
        p.clearance = resolve(f.clearance);
        p.parallel = par;
        fr = filters::trajectory_clearance_filter(cur, kf, p);
        s.parameters = {{"clearance", p.clearance}};
        if (f.after_upsampling) clearances.push_back(p.clearance);
        break;
      }
      case FilterStage::Kind::Observations: {
        s.name = filter_name(f.kind);
        filters::ObservationParams p;
        if (!f.attribute.empty()) p.attribute = f.attribute;
        p.min_observations = f.min_observations;
        fr = filters::observation_filter(cur, p);
        s.parameters = {{"min", f.min_observations}};
        break;
      }
      case FilterStage::Kind::ViewingDistance: {
        s.name = filter_name(f.kind);
        if (kf.empty())
          throw ParameterError(f.where +
                               ": viewing-distance needs the keyframe trajectory (--keyframes)");
        filters::ViewingDistanceParams p;
        if (!f.attribute.empty()) p.attribute = f.attribute;
        p.max_distance = resolve(f.max_distance);
        fr = filters::viewing_distance_filter(cur, kf, p);
        s.parameters = {{"max_distance", p.max_distance}};
        break;
      }
    }
    s.median_spacing = len.used();
    s.removed = fr.removed.size();
    s.removed_labelled_outliers = count_labelled(cur, fr.removed);
    PointCloud gone = cur.select(fr.removed);
    gone.add_attribute("removed_by_stage", ScalarType::UInt8, static_cast<double>(r.stages.size()));
    if (r.removed.empty())
      r.removed = std::move(gone);
    else {
      // Append (same attribute set: every stage's input descends from the same map).
      const std::size_t base = r.removed.size();
      r.removed.positions.insert(r.removed.positions.end(), gone.positions.begin(),
                                 gone.positions.end());
      if (r.removed.has_colors())
        r.removed.colors.insert(r.removed.colors.end(), gone.colors.begin(), gone.colors.end());
      if (r.removed.has_normals())
        r.removed.normals.insert(r.removed.normals.end(), gone.normals.begin(), gone.normals.end());
      for (auto& a : r.removed.attributes)
        if (const Attribute* b = gone.find_attribute(a.name))
          a.values.insert(a.values.end(), b->values.begin(), b->values.end());
        else
          a.values.resize(base + gone.size(), 0.0);
    }
    cur = cur.select(fr.kept);
    s.output_points = cur.size();
    s.seconds = since(ts);
    r.stages.push_back(s);
    if (cfg.write_stages) r.stage_clouds.push_back(cur);
    tick(s.name, 1);
  }

  // 3. Upsampling.
  if (cfg.upsample.enabled && !cur.empty()) {
    const auto ts = Clock::now();
    const UpsampleStage& u = cfg.upsample;
    StageReport s;
    s.name = "upsample:" + std::string(upsample::to_string(u.method));
    tick(s.name, 0);
    s.input_points = cur.size();
    LazySpacing len{cur, par};
    auto resolve = [&](const search::Length& l) { return len.resolve(l); };
    upsample::MlsParams p = detail::mls_params(u, resolve);
    p.max_output_points = u.max_points;
    p.parallel = par;
    const auto res = upsample::mls(cur, p);
    s.median_spacing = len.used();
    s.parameters = {{"search_radius", p.search_radius},
                    {"order", p.order},
                    {"unfitted", static_cast<double>(res.unfitted + res.degenerate)},
                    {"dropped_outside_bounds", static_cast<double>(res.dropped_outside_bounds)},
                    {"height_limited", static_cast<double>(res.height_limited)}};
    if (u.method == upsample::Method::VoxelGridDilation)
      s.parameters.insert(s.parameters.end(),
                          {{"voxel_size", p.voxel_size}, {"iterations", p.dilation_iterations}});
    if (u.method == upsample::Method::SampleLocalPlane)
      s.parameters.insert(s.parameters.end(), {{"upsampling_radius", p.upsampling_radius},
                                               {"step", p.upsampling_step}});
    if (u.method == upsample::Method::RandomUniformDensity)
      s.parameters.push_back({"density", p.point_density});
    cur = res.cloud;
    s.output_points = cur.size();
    s.seconds = since(ts);
    r.stages.push_back(s);
    if (cfg.write_stages) r.stage_clouds.push_back(cur);
    tick(s.name, 1);
    // The clearance tube stays empty: upsampled points inside it are dropped (they are not
    // map points, so they do not go to `removed`).
    for (const double cl : clearances) {
      tick("trajectory-clearance-after-upsampling", 0);
      const auto tc = Clock::now();
      StageReport c;
      c.name = "trajectory-clearance-after-upsampling";
      c.input_points = cur.size();
      filters::TrajectoryClearanceParams cp;
      cp.clearance = cl;
      cp.parallel = par;
      const auto fr = filters::trajectory_clearance_filter(cur, kf, cp);
      c.parameters = {{"clearance", cl}};
      c.removed = fr.removed.size();
      // Upsampled points are not map points: reported apart from the labelled-outlier recall.
      c.parameters.push_back(
          {"removed_with_labelled_source", static_cast<double>(count_labelled(cur, fr.removed))});
      if (!fr.removed.empty()) cur = cur.select(fr.kept);
      c.output_points = cur.size();
      c.seconds = since(tc);
      r.stages.push_back(c);
      if (cfg.write_stages) r.stage_clouds.push_back(cur);
      tick(c.name, 1);
    }
  }
  r.map = std::move(cur);

  // 4. Evaluation and OctoMaps of the raw and final maps (the same resolution for both).
  tick("evaluate+octomap", 0);
  const auto te = Clock::now();
  // OctoMap lengths relative to the raw (aligned) map's spacing: the raw and final octrees share
  // one resolution, whatever the stages did to the density.
  double res = 0, robot = 0;
  if (cfg.octomap.enabled && !r.map.empty()) {
    LazySpacing len{raw, par};
    res = len.resolve(cfg.octomap.resolution);
    robot = len.resolve(cfg.octomap.robot_radius);
    if (!(res > 0))
      throw InputError(
          "the input map's median spacing is 0: give the octomap resolution as a length");
  }
  // The reference surface's occupied cells, once for both maps.
  std::optional<octo::CellKeys> ref_cells;
  if (in.reference && res > 0) {
    if (in.reference->triangles.empty()) {
      ref_cells = octo::occupied_cells(in.reference->vertices, res);
    } else {
      PointCloud samples;
      samples.positions = metrics::sample_mesh_surface(*in.reference, res / 2, 20'000'000);
      ref_cells = octo::occupied_cells(samples, res);
    }
  }
  const octo::CellKeys* rc = ref_cells ? &*ref_cells : nullptr;
  r.raw = figures(raw, cfg, in, kf, path, rc, res, robot, par, nullptr);
  r.final = figures(r.map, cfg, in, kf, path, rc, res, robot, par, &r.octomap);
  {
    StageReport s;
    s.name = "evaluate+octomap";
    s.input_points = s.output_points = r.map.size();
    s.seconds = since(te);
    s.parameters = {{"resolution", res}, {"robot_radius", robot}};
    r.stages.push_back(s);
  }
  tick("evaluate+octomap", 1);
  r.seconds = since(t0);
  return r;
}

std::string summary_json(const Result& r, const Config& cfg) {
  using json = nlohmann::ordered_json;
  json j;
  j["config"] = cfg.source;
  if (r.alignment) {
    const auto& a = *r.alignment;
    j["alignment"] = {{"method", std::string(align::to_string(a.alignment.method))},
                      {"scale", a.alignment.scale},
                      {"pairs", a.ape.pairs},
                      {"ape_rmse", a.ape.rmse},
                      {"ape_mean", a.ape.mean},
                      {"ape_max", a.ape.max}};
  }
  json stages = json::array();
  for (const auto& s : r.stages) {
    json p = json::object();
    for (const auto& [k, v] : s.parameters) p[k] = v;
    json js = {{"stage", s.name},
               {"input_points", s.input_points},
               {"output_points", s.output_points},
               {"removed", s.removed},
               {"seconds", s.seconds},
               {"parameters", p}};
    if (s.median_spacing > 0) js["median_spacing"] = s.median_spacing;
    if (r.labelled_outliers) js["removed_labelled_outliers"] = s.removed_labelled_outliers;
    stages.push_back(js);
  }
  j["stages"] = stages;
  auto fig = [&](const MapFigures& f) {
    json m;
    m["points"] = f.points;
    if (f.eval) {
      const auto& e = *f.eval;
      m["deviation_pct"] = e.deviation_pct;
      m["accuracy_mean"] = e.accuracy_mean;
      m["completeness_mean"] = e.completeness_mean;
      m["chamfer"] = e.chamfer;
      m["per_tau"] = e.per_tau;
      if (e.has_labels) m["labelled_outliers"] = e.labelled_outliers;
    }
    if (cfg.octomap.enabled) {
      const auto& o = f.octomap;
      m["octomap"] = {{"leaves", o.leaves},
                      {"occupied_leaves", o.occupied_leaves},
                      {"free_leaves", o.free_leaves},
                      {"occupied_volume", o.occupied_volume},
                      {"free_volume", o.free_volume},
                      {"unknown_volume", o.unknown_volume},
                      {"rays", o.rays},
                      {"scans", o.scans}};
      const auto& p = f.planning;
      json pj = {{"positions", p.positions},
                 {"robot_radius", p.robot_radius},
                 {"blocked_positions", p.blocked_positions},
                 {"blocked_share", p.blocked_share},
                 {"occupied_cells", p.occupied_cells}};
      if (p.precision >= 0) {
        pj["reference_cells"] = p.reference_cells;
        pj["precision"] = p.precision;
        pj["recall"] = p.recall;
        pj["iou"] = p.iou;
      }
      m["planning"] = pj;
    }
    return m;
  };
  j["raw"] = fig(r.raw);
  j["final"] = fig(r.final);
  if (r.labelled_outliers) {
    std::size_t removed = 0;
    for (const auto& s : r.stages) removed += s.removed_labelled_outliers;
    j["labelled_outliers"] = {
        {"input", r.labelled_outliers},
        {"removed", removed},
        {"recall", static_cast<double>(removed) / static_cast<double>(r.labelled_outliers)}};
  }
  j["seconds"] = r.seconds;
  return j.dump(2);
}

}  // namespace slampost::pipeline
