// The pipeline configuration: defaults, the YAML form (docs/PIPELINE.md), validation and the
// chain edits front ends make (`process --no-filters`, `--upsample-method`).
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "stage_detail.hpp"
#include "yaml_util.hpp"

namespace slampost::pipeline {

Config default_config() {
  // Chosen by measurement on the 8 simulator presets and 7 real shapes (scripts/quality-benchmark,
  // 66 maps) against the raw map, the study's PCL chain and Open3D's Poisson as a user runs it
  // (docs/PIPELINE.md, "Choosing the default chain"): F-score at 1x and 2x the map's spacing,
  // nearest-neighbour deviation and the study's deviation.
  Config c;
  // The study's best statistical filter (table 1).
  Stage sor = make_stage("statistical");
  sor.set("std", 1.8);
  c.chain.push_back(sor);
  // False matches in space the cameras looked through: two rays from the keyframes to other
  // (supported) points passing through a point remove it (the filter's own defaults). Skipped
  // (and reported) without keyframes.
  Stage vis = make_stage("visibility");
  vis.set("skip_without_keyframes", true);
  c.chain.push_back(vis);
  // Nothing solid can be where the robot moved: its body along the flown path (the ground truth
  // when given, else the keyframes), before and after upsampling. Measured on the OctoMap's
  // cells, with the planner's padding, so that no occupied cell of the octree touches the
  // padded robot on its path (robot_clearance). Skipped (and reported) without keyframes.
  Stage tube = make_stage("trajectory-clearance");
  tube.set("robot", true);
  tube.set("skip_without_keyframes", true);
  c.chain.push_back(tube);
  // Voxel-grid dilation on the map points first smoothed onto their own MLS surfaces over 4
  // spacings (smooth_radius), from fits of at least 5 points (min_neighbors: an isolated false
  // match grows no blob), in voxels of 0.75 spacings of the smoothed map, 5 passes at R 10x; every
  // output then moved twice onto the surface fitted at it over 6 spacings (refine_radius: a hole
  // is interpolated from all its sides) and dropped beyond 3 spacings of every map point
  // (max_distance); kept only where it lies inside the mapped surface (trim_edges, a centroid
  // offset of at most 0.4 edge radii) and outside 1.5 spacings of the keyframe rays (free_space),
  // with every map point the filters kept (keep_input); outputs closer than the target spacing
  // (auto: 0.25x, or 0.001 x the viewing distance when larger) to a kept map point are not added
  // (docs/UPSAMPLING.md, density by target). Chosen by the rule of docs/PIPELINE.md
  // ("Choosing the default chain": every metric against every anchor, the fewest losses, and the
  // planner's check) on 66 maps (scripts/quality-benchmark, scripts/planning-benchmark).
  Stage vgd = make_stage("voxel-grid-dilation");
  vgd.set("smooth_radius", search::Length{4.0, true});
  vgd.set("search_radius", search::Length{10.0, true});
  vgd.set("voxel_size", search::Length{0.75, true});
  vgd.set("iterations", 5.0);
  vgd.set("min_neighbors", 5.0);
  vgd.set("trim_edges", true);
  vgd.set("edge_offset", 0.4);
  vgd.set("free_space", true);
  vgd.set("free_space_tolerance", search::Length{1.5, true});
  vgd.set("skip_without_keyframes", true);
  vgd.set("keep_input", true);
  vgd.set("refine_radius", search::Length{6.0, true});
  vgd.set("refine_iterations", 2.0);
  vgd.set("max_distance", search::Length{3.0, true});
  c.chain.push_back(vgd);
  return c;
}

namespace detail {

ParamValue parse_value(const Ctx& c, const YAML::Node& n, const ParamSpec& p,
                       const std::string& key) {
  ParamValue v;
  switch (p.type) {
    case ParamType::Integer: {
      const double x = number(c, n, key, p.min, p.max);
      if (x != std::floor(x)) c.fail(n, key + ": expected an integer, got '" + n.Scalar() + "'");
      v = x;
      break;
    }
    case ParamType::Number:
      v = number(c, n, key, p.min, p.max);
      break;
    case ParamType::Length:
      v = length(c, n, key);
      break;
    case ParamType::Flag:
      v = boolean(c, n, key);
      break;
    case ParamType::Choice:
      v = choice(c, n, key, p.choices);
      break;
    case ParamType::Text:
      v = scalar(c, n, key);
      break;
  }
  const std::string problem = check_value(p, v);
  if (!problem.empty()) {
    if (p.above_min && problem.rfind("must be", 0) == 0)
      c.fail(n, key + " must be > " + std::to_string(static_cast<long long>(p.min)));
    c.fail(n, key + ": " + problem);
  }
  return v;
}

void parse_align(const Ctx& c, const YAML::Node& a, AlignStage& out) {
  keys(c, a, "align", {"method", "t_max_diff", "t_offset"});
  if (a["method"])
    out.method = align::method_from_string(
        choice(c, a["method"], "align.method", {"sim3", "se3", "per-axis", "origin", "none"}));
  if (a["t_max_diff"]) out.t_max_diff = number(c, a["t_max_diff"], "align.t_max_diff", 0, 1e9);
  if (a["t_offset"]) out.t_offset = number(c, a["t_offset"], "align.t_offset", -1e12, 1e12);
}

std::pair<YAML::Node, YAML::Node> stage_item(const Ctx& c, const YAML::Node& item,
                                             const std::string& prefix) {
  YAML::Node name_node = item, params(YAML::NodeType::Map);
  if (item.IsMap()) {
    if (item.size() != 1) c.fail(item, prefix + ": each entry is one 'name: {parameters}' mapping");
    const auto kv = *item.begin();
    name_node = kv.first;
    if (!kv.second.IsNull()) params = kv.second;
  } else if (!item.IsScalar()) {
    c.fail(item, prefix + ": each entry is one 'name: {parameters}' mapping");
  }
  return {name_node, params};
}

Stage parse_stage(const Ctx& c, const YAML::Node& item, const std::string& prefix) {
  const auto [name_node, params] = stage_item(c, item, prefix);
  const std::string name = name_node.Scalar();
  const StageType* type = nullptr;
  for (const auto& t : stage_types())
    if (t.name == name && (prefix != "filters" || t.role == StageRole::Filter)) type = &t;
  if (!type) {
    std::string allowed;
    for (const auto& t : stage_types())
      if (prefix != "filters" || t.role == StageRole::Filter)
        allowed += (allowed.empty() ? "" : ", ") + t.name;
    c.fail(name_node, std::string(prefix == "filters" ? "unknown filter '" : "unknown stage '") +
                          name + "' (allowed: " + allowed + ")");
  }
  Stage s = make_stage(name, c.where(name_node));
  const std::string key = prefix + "." + name;
  std::vector<std::string> allowed;
  for (const auto& p : type->params) allowed.push_back(p.name);
  keys(c, params, key, allowed);
  for (const auto& kv : params) {
    const std::string k = kv.first.Scalar();
    const ParamSpec& p = type->params[param_index(*type, k)];
    s.values[param_index(*type, k)] = parse_value(c, kv.second, p, key + "." + k);
  }
  return s;
}

}  // namespace detail

namespace {

using namespace detail;

/// The older `upsample:` section: `method` names the stage (off: none); every other key is any
/// upsampler's parameter, applied where the method has it.
void parse_upsample_section(const Ctx& c, const YAML::Node& u, Config& cfg) {
  std::vector<std::string> allowed{"method"};
  for (const auto& t : stage_types())
    if (t.role == StageRole::Upsampler)
      for (const auto& p : t.params)
        if (std::find(allowed.begin(), allowed.end(), p.name) == allowed.end())
          allowed.push_back(p.name);
  keys(c, u, "upsample", allowed);
  std::string type = "voxel-grid-dilation";
  for (const auto& s : cfg.chain)
    if (s.role() == StageRole::Upsampler) type = s.type;
  if (u["method"]) {
    std::vector<std::string> methods{"off", "none"};
    for (const auto& t : stage_types())
      if (t.role == StageRole::Upsampler) methods.push_back(t.name);
    const std::string m = choice(c, u["method"], "upsample.method", methods);
    type = m == "off" ? m : upsampler_type(m);
  }
  replace_upsampler(cfg, type);
  Stage* up = nullptr;
  for (auto& s : cfg.chain)
    if (s.role() == StageRole::Upsampler) up = &s;
  for (const auto& kv : u) {
    const std::string k = kv.first.Scalar();
    if (k == "method") continue;
    // Checked against the first upsampler that has the key, applied where this one has it.
    for (const auto& t : stage_types()) {
      if (t.role != StageRole::Upsampler) continue;
      const auto it = std::find_if(t.params.begin(), t.params.end(),
                                   [&](const ParamSpec& p) { return p.name == k; });
      if (it == t.params.end()) continue;
      const ParamValue v = parse_value(c, kv.second, *it, "upsample." + k);
      if (up)
        for (std::size_t i = 0; i < up->spec().params.size(); ++i)
          if (up->spec().params[i].name == k) up->values[i] = v;
      break;
    }
  }
  if (up) up->where = c.where(u);
}

/// The pipeline's tau: one number or a list of them.
std::vector<double> pipeline_taus(const Ctx& c, const YAML::Node& t) {
  std::vector<double> taus;
  if (t.IsSequence())
    for (const auto& v : t) taus.push_back(number(c, v, "evaluate.tau", 1e-12, 1e12));
  else
    taus.push_back(number(c, t, "evaluate.tau", 1e-12, 1e12));
  return taus;
}

void parse_octomap(const Ctx& c, const YAML::Node& o, OctomapStage& om) {
  keys(c, o, "octomap",
       {"enabled", "resolution", "rays", "max_range", "robot_radius", "prob_hit", "prob_miss",
        "points_occupied", "discretize", "flown_free", "esdf"});
  if (o["prob_hit"])
    om.prob_hit = number(c, o["prob_hit"], "octomap.prob_hit", 0.5000001, 0.9999999);
  if (o["prob_miss"])
    om.prob_miss = number(c, o["prob_miss"], "octomap.prob_miss", 0.0000001, 0.4999999);
  if (o["enabled"]) om.enabled = boolean(c, o["enabled"], "octomap.enabled");
  if (o["resolution"])
    om.resolution = length(c, o["resolution"], "octomap.resolution"), om.resolution_given = true;
  if (o["flown_free"]) om.flown_free = boolean(c, o["flown_free"], "octomap.flown_free");
  if (o["esdf"]) om.esdf = boolean(c, o["esdf"], "octomap.esdf");
  if (o["rays"]) om.rays = boolean(c, o["rays"], "octomap.rays");
  if (o["points_occupied"])
    om.points_occupied = boolean(c, o["points_occupied"], "octomap.points_occupied");
  if (o["discretize"]) om.discretize = boolean(c, o["discretize"], "octomap.discretize");
  if (o["max_range"]) om.max_range = number(c, o["max_range"], "octomap.max_range", -1, 1e12);
  if (o["resolution"] && !(om.resolution.value > 0))
    c.fail(o["resolution"], "octomap.resolution must be > 0");
}

void parse_robot(const Ctx& c, const YAML::Node& r, RobotStage& rb) {
  keys(c, r, "robot",
       {"type", "radius", "height", "camera_height", "step", "up", "grid", "inflate", "costmap",
        "inflation_radius", "cost_scaling_factor"});
  if (r["type"]) {
    rb.type = robot_type_from_string(choice(c, r["type"], "robot.type", {"aerial", "ground"}));
    rb.type_given = true;
  }
  if (r["radius"]) rb.radius = length(c, r["radius"], "robot.radius"), rb.radius_given = true;
  if (r["height"]) rb.height = length(c, r["height"], "robot.height");
  if (r["camera_height"]) rb.camera_height = length(c, r["camera_height"], "robot.camera_height");
  if (r["step"]) rb.step = length(c, r["step"], "robot.step"), rb.step_given = true;
  if (r["up"]) {
    rb.up = up_axis_from_string(
        choice(c, r["up"], "robot.up", {"+x", "-x", "+y", "-y", "+z", "-z", "x", "y", "z"}));
    rb.up_given = true;
  }
  if (r["grid"]) rb.grid = boolean(c, r["grid"], "robot.grid");
  if (r["inflate"]) rb.inflate = boolean(c, r["inflate"], "robot.inflate");
  if (r["costmap"]) rb.costmap = boolean(c, r["costmap"], "robot.costmap");
  if (r["inflation_radius"])
    rb.inflation_radius = length(c, r["inflation_radius"], "robot.inflation_radius");
  if (r["cost_scaling_factor"])
    rb.cost_scaling_factor =
        number(c, r["cost_scaling_factor"], "robot.cost_scaling_factor", 1e-9, 1e9);
}

void parse_planner(const Ctx& c, const YAML::Node& p, PlannerStage& pl) {
  keys(c, p, "planner",
       {"enabled", "pairs", "seed", "unknown", "max_iterations", "min_separation", "margin",
        "padding"});
  if (p["enabled"]) pl.enabled = boolean(c, p["enabled"], "planner.enabled");
  if (p["pairs"])
    pl.pairs = static_cast<std::size_t>(integer(c, p["pairs"], "planner.pairs", 0, 100000));
  if (p["seed"])
    pl.seed = static_cast<std::uint64_t>(integer(c, p["seed"], "planner.seed", 0, 2147483647));
  if (p["unknown"])
    pl.unknown = planning::unknown_space_from_string(
        choice(c, p["unknown"], "planner.unknown", {"free", "occupied"}));
  if (p["max_iterations"])
    pl.max_iterations = static_cast<std::size_t>(
        integer(c, p["max_iterations"], "planner.max_iterations", 1, 100000000));
  if (p["min_separation"])
    pl.min_separation = number(c, p["min_separation"], "planner.min_separation", 0, 0.999);
  if (p["margin"]) pl.margin = number(c, p["margin"], "planner.margin", 0, 100);
  if (p["padding"]) pl.padding = number(c, p["padding"], "planner.padding", 0, 100);
}

}  // namespace

Config parse_config(std::string_view yaml, std::string_view source) {
  Ctx c{std::string(source)};
  const YAML::Node root = load(c, yaml);
  Config cfg = default_config();
  cfg.source = c.source;
  if (root.IsNull()) return cfg;
  keys(c, root, "pipeline",
       {"align", "chain", "filters", "upsample", "evaluate", "octomap", "robot", "planner",
        "outputs", "units"});
  if (root["units"])
    cfg.units =
        choice(c, root["units"], "units", {"auto", "m"}) == "m" ? Units::Metres : Units::Auto;
  if (const YAML::Node a = root["align"]) parse_align(c, a, cfg.align);
  if (const YAML::Node ch = root["chain"]) {
    for (const char* old : {"filters", "upsample"})
      if (root[old])
        c.fail(root[old],
               std::string(old) + ": the chain replaces filters and upsample: give one form");
    cfg.chain.clear();
    if (!ch.IsNull()) {
      if (!ch.IsSequence()) c.fail(ch, "chain: expected a list (- statistical: {k: 50, std: 1.8})");
      for (const auto& item : ch) cfg.chain.push_back(parse_stage(c, item, "chain"));
    }
  }
  // The older form is refused (issue 49): its upsample: section kept what it left out of the
  // default upsampler, so the same entries meant another stage than in a chain (or a sweep).
  // It is still read, so that the message can give the chain the file meant.
  const YAML::Node f = root["filters"], u = root["upsample"];
  if (f) {
    remove_stages(cfg, StageRole::Filter);
    std::vector<Stage> filters;
    if (!f.IsNull()) {
      if (!f.IsSequence()) c.fail(f, "filters: expected a list (- statistical: {k: 50, std: 1.8})");
      for (const auto& item : f) filters.push_back(parse_stage(c, item, "filters"));
    }
    cfg.chain.insert(cfg.chain.begin(), filters.begin(), filters.end());
  }
  if (u) parse_upsample_section(c, u, cfg);
  if (f || u)
    c.fail(f ? f : u, std::string(f ? "filters" : "upsample") +
                          ": the older form (filters: / upsample:) is no longer read: its "
                          "upsample: kept the default upsampler's settings it left out, so it "
                          "meant another map than a chain with the same entries. This file "
                          "meant:\n" +
                          chain_yaml(cfg.chain));
  if (const YAML::Node e = root["evaluate"])
    parse_evaluate(c, e, cfg.evaluate, [&](const YAML::Node& t) { return pipeline_taus(c, t); });
  if (const YAML::Node o = root["octomap"]) {
    parse_octomap(c, o, cfg.octomap);
    // The older spelling of robot.radius.
    if (o["robot_radius"]) {
      // A robot that is not a mapping is parse_robot's error below (indexing it would throw
      // yaml-cpp's BadSubscript: found by fuzz_config).
      if (const YAML::Node rb = root["robot"]; rb && rb.IsMap() && rb["radius"])
        c.fail(o["robot_radius"], "octomap.robot_radius is robot.radius: give one");
      cfg.robot.radius = length(c, o["robot_radius"], "octomap.robot_radius");
    }
  }
  if (const YAML::Node r = root["robot"]) parse_robot(c, r, cfg.robot);
  if (const YAML::Node p = root["planner"]) parse_planner(c, p, cfg.planner);
  if (const YAML::Node o = root["outputs"]) {
    keys(c, o, "outputs", {"stages"});
    if (o["stages"]) cfg.write_stages = boolean(c, o["stages"], "outputs.stages");
  }
  return cfg;
}

void detail::parse_evaluate(const Ctx& c, const YAML::Node& e, EvaluateStage& ev,
                            const std::function<std::vector<double>(const YAML::Node&)>& taus) {
  std::vector<std::string> allowed = {"tau", "crop", "crop_margin"};
  allowed.insert(allowed.end(), kProjectiveKeys.begin(), kProjectiveKeys.end());
  keys(c, e, "evaluate", allowed);
  parse_projective(c, e, ev);
  if (e["tau"]) ev.taus = taus(e["tau"]);
  if (e["crop"]) {
    const std::string m = choice(c, e["crop"], "evaluate.crop", {"none", "box"});
    ev.crop = m == "box" ? metrics::Crop::MapBox : metrics::Crop::None;
  }
  if (e["crop_margin"])
    ev.crop_margin = number(c, e["crop_margin"], "evaluate.crop_margin", 0, 1e12);
}

void detail::parse_projective(const Ctx& c, const YAML::Node& e, EvaluateStage& ev) {
  if (e["projective"]) {
    const std::string m =
        choice(c, e["projective"], "evaluate.projective", {"auto", "true", "false"});
    ev.projective = m == "auto"   ? ProjectiveMode::Auto
                    : m == "true" ? ProjectiveMode::On
                                  : ProjectiveMode::Off;
  }
  if (e["depth_tolerance"])
    ev.depth_tolerance = number(c, e["depth_tolerance"], "evaluate.depth_tolerance", 0, 1e6);
  if (e["pixel_match"])
    ev.pixel_match = metrics::pixel_match_from_string(
        choice(c, e["pixel_match"], "evaluate.pixel_match", {"nearest", "every"}));
}

namespace {
PinholeCamera parse_camera_file(std::string_view text, std::string_view source) {
  Ctx c{std::string(source)};
  std::string t(text);
  // OpenCV's YAML 1.0 directive (ORB-SLAM settings files) is not YAML 1.2: made a comment, so
  // the line numbers stay.
  if (t.rfind("%YAML:", 0) == 0) t[0] = '#';
  const YAML::Node root = load(c, t);
  const char* want = "width, height, fx, fy, cx, cy";
  if (!root.IsMap()) c.fail(root, std::string("camera: expected a mapping with ") + want);
  YAML::Node node = root;
  std::string prefix;
  if (root["camera"]) {
    node = root["camera"];
    if (!node.IsMap()) c.fail(node, std::string("camera: expected a mapping with ") + want);
  } else if (root["Camera1.fx"]) {
    prefix = "Camera1.";
  } else if (root["Camera.fx"]) {
    prefix = "Camera.";
  }
  auto find = [&](const std::string& key) {
    YAML::Node v = node[prefix + key];
    // ORB-SLAM3 keeps the image size as Camera.width beside Camera1.fx.
    if (!v && prefix == "Camera1.") v = node["Camera." + key];
    if (!v)
      c.fail(node, "camera: missing '" + prefix + key + "' (a camera file gives " + want +
                       ", in pixels)");
    return v;
  };
  auto get = [&](const std::string& key, double lo, double hi) {
    return number(c, find(key), prefix + key, lo, hi);
  };
  auto whole = [&](const std::string& key) {
    const double v = get(key, 16, 10000);
    if (std::floor(v) != v)
      c.fail(find(key), "camera: " + key + " must be a whole number of pixels");
    return static_cast<int>(v);
  };
  PinholeCamera cam;
  cam.width = whole("width");
  cam.height = whole("height");
  cam.fx = get("fx", 1e-9, 1e9);
  cam.fy = get("fy", 1e-9, 1e9);
  cam.cx = get("cx", -1e9, 1e9);
  cam.cy = get("cy", -1e9, 1e9);
  return cam;
}
}  // namespace

PinholeCamera parse_camera(std::string_view text, std::string_view source) {
  // A camera file is input data, not the command's parameters: its problems are InputErrors
  // (exit 1), with the located messages of the YAML readers.
  try {
    return parse_camera_file(text, source);
  } catch (const ParameterError& e) {
    throw InputError(e.what());
  }
}

PinholeCamera read_camera(const std::filesystem::path& path) {
  return parse_camera(io::read_file(path), path.string());
}

Config read_config(const std::filesystem::path& path) {
  return parse_config(io::read_file(path), path.string());
}

void validate(const Config& cfg) {
  for (const Stage& s : cfg.chain) validate(s);
  const std::string src = cfg.source + ": ";
  if (!std::isfinite(cfg.align.t_max_diff) || cfg.align.t_max_diff < 0)
    throw ParameterError(src + "align.t_max_diff must be a finite number >= 0");
  if (!std::isfinite(cfg.align.t_offset))
    throw ParameterError(src + "align.t_offset must be a finite number");
  if (cfg.evaluate.taus.empty()) throw ParameterError(src + "evaluate.tau: give at least one");
  for (double t : cfg.evaluate.taus)
    if (!(t > 0) || !std::isfinite(t))
      throw ParameterError(src + "evaluate.tau must be a finite number > 0, got " +
                           std::to_string(t));
  if (!(cfg.evaluate.crop_margin >= 0) || !std::isfinite(cfg.evaluate.crop_margin))
    throw ParameterError(src + "evaluate.crop_margin must be >= 0");
  if (!(cfg.evaluate.depth_tolerance >= 0) || !std::isfinite(cfg.evaluate.depth_tolerance))
    throw ParameterError(src + "evaluate.depth_tolerance must be a finite number >= 0");
  const OctomapStage& o = cfg.octomap;
  if (!(o.resolution.value > 0) || !std::isfinite(o.resolution.value))
    throw ParameterError(src + "octomap.resolution must be > 0");
  const RobotStage& r = cfg.robot;
  for (const auto& [len, name] : {std::pair{r.radius, "radius"},
                                  {r.height, "height"},
                                  {r.camera_height, "camera_height"},
                                  {r.step, "step"}})
    if (!(len.value >= 0) || !std::isfinite(len.value))
      throw ParameterError(src + "robot." + name + " must be a length >= 0");
  if (!(r.inflation_radius.value >= 0) || !std::isfinite(r.inflation_radius.value))
    throw ParameterError(src + "robot.inflation_radius must be a length >= 0");
  if (!(r.cost_scaling_factor >= 0) || !std::isfinite(r.cost_scaling_factor))
    throw ParameterError(src + "robot.cost_scaling_factor must be a number >= 0 (0: default)");
  const PlannerStage& pl = cfg.planner;
  if (pl.max_iterations == 0) throw ParameterError(src + "planner.max_iterations must be > 0");
  if (!(pl.min_separation >= 0 && pl.min_separation < 1))
    throw ParameterError(src + "planner.min_separation must be in [0, 1)");
  if (!(pl.margin >= 0) || !std::isfinite(pl.margin))
    throw ParameterError(src + "planner.margin must be >= 0");
  if (!(pl.padding >= 0) || !std::isfinite(pl.padding))
    throw ParameterError(src + "planner.padding must be >= 0 (octree cells)");
  if (!(o.prob_hit > 0.5 && o.prob_hit < 1))
    throw ParameterError(src + "octomap.prob_hit must be in (0.5, 1)");
  if (!(o.prob_miss > 0 && o.prob_miss < 0.5))
    throw ParameterError(src + "octomap.prob_miss must be in (0, 0.5)");
}

void remove_stages(Config& cfg, StageRole role) {
  std::erase_if(cfg.chain, [&](const Stage& s) { return s.role() == role; });
}

void replace_upsampler(Config& cfg, std::string_view type) {
  std::optional<Stage> old;
  for (const auto& s : cfg.chain)
    if (s.role() == StageRole::Upsampler && !old) old = s;
  remove_stages(cfg, StageRole::Upsampler);
  if (type == "off") return;
  Stage s = make_stage(upsampler_type(type), old ? old->where : "defaults");
  if (s.role() != StageRole::Upsampler)
    throw ParameterError(std::string(type) + " is not an upsampler");
  if (old) {
    const auto& from = old->spec().params;
    const auto& to = s.spec().params;
    for (std::size_t i = 0; i < to.size(); ++i)
      for (std::size_t j = 0; j < from.size(); ++j)
        if (to[i].name == from[j].name) s.values[i] = old->values[j];
  }
  cfg.chain.push_back(std::move(s));
}

}  // namespace slampost::pipeline
