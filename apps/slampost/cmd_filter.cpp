// slampost filter ...: outlier removal (argument handling and printing only).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <type_traits>
#include <variant>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::cli {

namespace {

struct FilterArgs {
  std::string in, out, removed, radius, traj, traj_format = "auto", max_distance, attribute,
                                              clearance, duplicates = "keep", tolerance = "0.5x",
                                              margin = "4x", support_radius = "3x";
  filters::StatisticalParams sp;
  filters::RadiusParams rp;
  double std_mul = 1.0, min_observations = 2;
  int min_rays = 2, support_neighbors = 4;
  CLI::App *statistical = nullptr, *radius_cmd = nullptr, *traj_distance = nullptr,
           *traj_clearance = nullptr, *observations = nullptr, *viewing_distance = nullptr,
           *visibility = nullptr;
  bool needs_trajectory() const {
    return *traj_distance || *viewing_distance || *traj_clearance || *visibility;
  }
  std::string traj_flag() const {
    return (*traj_distance || *traj_clearance) ? "--trajectory" : "--keyframes";
  }
};

/// The selected filter as a stage of the registry, every value checked before anything is
/// loaded. `length_param` / `length_arg`: the stage's length parameter and the text given.
pipeline::Stage stage_of(const FilterArgs& a, std::string& length_param, std::string& length_arg) {
  const CLI::App* sel = nullptr;
  for (const CLI::App* c : {a.statistical, a.radius_cmd, a.traj_distance, a.traj_clearance,
                            a.observations, a.viewing_distance, a.visibility})
    if (*c) sel = c;
  pipeline::Stage s = pipeline::make_stage(sel->get_name(), "command line");
  // Each value under its option's name in messages ("--k: 0 is outside [1, 100000]").
  auto set = [&](const char* param, const char* flag, pipeline::ParamValue v) {
    set_stage_option(s, param, flag, std::move(v));
  };
  auto len = [&](const char* param, const char* flag, const std::string& text) {
    set(param, flag, search::parse_length(text, flag));
    length_param = param;
    length_arg = text;
  };
  if (*a.statistical || *a.radius_cmd) set("duplicates", "--duplicates", a.duplicates);
  if (*a.statistical) {
    set("k", "--k", static_cast<double>(a.sp.k));
    set("std", "--std", a.std_mul);
    set("negative", "--negative", a.sp.negative);
  }
  if (*a.radius_cmd) {
    len("radius", "--radius", a.radius);
    set("min_neighbors", "--min-neighbors", static_cast<double>(a.rp.min_neighbors));
    set("negative", "--negative", a.rp.negative);
  }
  if (*a.traj_distance || *a.viewing_distance)
    len("max_distance", "--max-distance", a.max_distance);
  if (*a.traj_clearance) len("clearance", "--clearance", a.clearance);
  if (*a.observations) set("min", "--min", a.min_observations);
  if (*a.observations || *a.viewing_distance || *a.visibility)
    set("attribute", "--attribute", a.attribute);
  if (*a.visibility) {
    set("margin", "--margin", search::parse_length(a.margin, "--margin"));
    set("min_rays", "--min-rays", static_cast<double>(a.min_rays));
    set("support_radius", "--support-radius",
        search::parse_length(a.support_radius, "--support-radius"));
    set("support_neighbors", "--support-neighbors", static_cast<double>(a.support_neighbors));
    len("tolerance", "--tolerance", a.tolerance);
  }
  pipeline::validate(s);
  return s;
}

/// Every parameter value of the stage as the command reports it: lengths in map units, with the
/// text given under NAME_arg.
json parameters_json(const pipeline::Stage& s, const pipeline::StageResult& r,
                     const std::string& length_param, const std::string& length_arg) {
  json j;
  const auto& params = s.spec().params;
  for (std::size_t i = 0; i < params.size(); ++i) {
    const std::string& n = params[i].name;
    if (n == "after_upsampling" || n == "skip_without_keyframes") continue;
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, search::Length>) {
            for (const auto& [k, x] : r.parameters)
              if (k == n) j[n] = x;
          } else if constexpr (std::is_same_v<T, double>) {
            if (params[i].type == pipeline::ParamType::Integer)
              j[n] = static_cast<long long>(v);
            else
              j[n] = v;
          } else {
            j[n] = v;
          }
        },
        s.values[i]);
    if (n == length_param) j[n + "_arg"] = length_arg;
  }
  if (r.median_spacing > 0) j["median_spacing"] = r.median_spacing;
  return j;
}

int run_filter(const Globals& g, FilterArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const Parallel par{g.threads};
  std::string length_param, length_arg;
  const pipeline::Stage stage = stage_of(a, length_param, length_arg);
  {
    std::vector<fs::path> ins{a.in};
    if (!a.traj.empty()) ins.push_back(a.traj);
    io::check_outputs(std::vector<fs::path>{a.out, a.removed}, ins);
  }
  // A sparse model (COLMAP, stella_vslam) brings its keyframes: they serve without --keyframes.
  io::MapData d = load_map(g, a.in);
  const bool model = d.keyframes.has_value();
  const double t_load = since(t0);
  json j;
  j["input"] = a.in;
  j["output"] = a.out;
  j["input_points"] = d.cloud.size();
  j["dropped_non_finite"] = d.report.dropped_non_finite;
  Trajectory traj;
  if (a.needs_trajectory() && a.traj.empty()) {
    if (!model)
      throw ParameterError(a.traj_flag() +
                           " is required (the keyframes in the map's frame; a "
                           "COLMAP or stella_vslam model brings its own)");
    traj = std::move(*d.keyframes);
    j["trajectory"] = a.in;
    j["trajectory_poses"] = traj.size();
  } else if (a.needs_trajectory()) {
    io::TrajectoryReadOptions o;
    o.format = io::trajectory_format_from_string(a.traj_format);
    const io::TrajectoryData td = io::read_trajectory(a.traj, o);
    print_notes(g, a.traj, td.report.notes);
    traj = td.trajectory;
    j["trajectory"] = a.traj;
    j["trajectory_poses"] = traj.size();
  }
  const pipeline::StageResult sr = pipeline::run_stage(stage, d.cloud, {&traj, par});
  const filters::FilterResult& res = sr.filter;
  j["filter"] = sr.name;
  j["parameters"] = parameters_json(stage, sr, length_param, length_arg);
  if (!sr.statistics.empty()) {
    json st;
    for (const auto& [k, v] : sr.statistics) st[k] = v;
    j["statistics"] = st;
  }
  j["kept"] = res.kept.size();
  j["removed"] = res.removed.size();
  if (!res.merged.empty()) j["merged_duplicates"] = res.merged.size();
  j["output_points"] = res.kept.size();
  if (auto ls = label_scores(d.cloud, res); !ls.is_null()) j["labels"] = ls;
  io::WriteOptions wo;
  wo.parallel = Parallel{g.threads};
  wo.inputs = {a.in};
  if (!a.traj.empty()) wo.inputs.push_back(a.traj);
  const auto t1 = std::chrono::steady_clock::now();
  io::write_cloud(a.out, d.cloud.select(res.kept), wo);
  if (!a.removed.empty()) {
    wo.inputs.push_back(a.out);
    io::write_cloud(a.removed, d.cloud.select(res.removed), wo);
  }
  j["seconds"] = {
      {"load", t_load}, {"filter", res.seconds}, {"write", since(t1)}, {"total", since(t0)}};
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s filter: %zu points -> %zu kept, %zu removed (%.3f s)\n",
                j["filter"].get<std::string>().c_str(), d.cloud.size(), res.kept.size(),
                res.removed.size(), res.seconds);
  std::string human = buf;
  if (j.contains("labels")) {
    std::snprintf(buf, sizeof buf,
                  "  labelled outliers: %zu of %zu removed (precision %.3f, recall %.3f)\n",
                  j["labels"]["removed_labelled_outliers"].get<std::size_t>(),
                  j["labels"]["labelled_outliers"].get<std::size_t>(),
                  j["labels"]["precision"].get<double>(), j["labels"]["recall"].get<double>());
    human += buf;
  }
  j["warnings"] = sr.warnings;
  for (const auto& w : sr.warnings) human += "warning: " + w + "\n";
  emit(g, j, human);
  return 0;
}

/// IN, OUT and --removed, the options every filter subcommand has.
CLI::App* add_filter_subcommand(CLI::App* filt, FilterArgs& a, const char* name, const char* help,
                                const char* in_help) {
  CLI::App* c = filt->add_subcommand(name, help);
  c->add_option("IN", a.in, in_help)->required();
  c->add_option("OUT", a.out, "Output cloud (kept points)")->required();
  return c;
}

void add_trajectory_options(CLI::App* c, FilterArgs& a, const char* flag, const char* help) {
  c->add_option(flag, a.traj, std::string(help) + " (default: a sparse model's own keyframes)");
  c->add_option("--format", a.traj_format, "Trajectory format")
      ->check(CLI::IsMember(kTrajectoryFormats));
}

}  // namespace

Command add_filter_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<FilterArgs>();
  CLI::App* filt = app.add_subcommand("filter", "Outlier removal");
  filt->require_subcommand(1);
  const char* in = "Input cloud";
  const char* removed = "Also write the removed points here";
  const char* traj = "Trajectory in the map's frame (TUM, KITTI or EuRoC)";

  CLI::App* fst = a->statistical = add_filter_subcommand(
      filt, *a, "statistical", "Statistical outlier removal (PCL semantics)", in);
  fst->add_option("--k", a->sp.k, "Neighbours per point, the point itself excluded")
      ->default_val(50);
  fst->add_option("--std", a->std_mul, "Std-dev multiplier h: keep mean distance <= mean + h*std")
      ->default_val(1.0);
  fst->add_flag("--negative", a->sp.negative, "Keep the outliers instead");
  fst->add_option("--removed", a->removed, removed);
  fst->footer(
      "Example:\n  slampost filter statistical map.ply clean.ply --k 50 --std 1.0 --removed "
      "outliers.ply --json");

  CLI::App* frad = a->radius_cmd =
      add_filter_subcommand(filt, *a, "radius", "Radius outlier removal (PCL semantics)", in);
  frad->add_option("--radius", a->radius,
                   "Radius: a length (0.05) or a multiple of the median spacing (3x)")
      ->required();
  frad->add_option("--min-neighbors", a->rp.min_neighbors,
                   "Keep points with at least this many other points within the radius")
      ->default_val(1);
  frad->add_flag("--negative", a->rp.negative, "Keep the outliers instead");
  frad->add_option("--removed", a->removed, removed);
  frad->footer(
      "Example:\n  slampost filter radius map.ply clean.ply --radius 3x --min-neighbors 4");
  for (CLI::App* sub : {fst, frad})
    sub->add_option("--duplicates", a->duplicates,
                    "Exact duplicate positions: keep (PCL) or merge (collapse to the first copy "
                    "before filtering)")
        ->check(CLI::IsMember({"keep", "merge"}));

  CLI::App* ftd = a->traj_distance =
      add_filter_subcommand(filt, *a, "trajectory-distance",
                            "Drop points farther than D from every camera/keyframe position", in);
  add_trajectory_options(ftd, *a, "--trajectory", traj);
  ftd->add_option("--max-distance", a->max_distance,
                  "D: a length, or a multiple of the map's median spacing (50x)")
      ->required();
  ftd->add_option("--removed", a->removed, removed);
  ftd->footer(
      "Example:\n  slampost filter trajectory-distance MapPoints.txt near.ply --trajectory "
      "KeyFrameTrajectory.txt --max-distance 8");

  CLI::App* ftc = a->traj_clearance = add_filter_subcommand(
      filt, *a, "trajectory-clearance",
      "Drop points closer than C to the camera path (the polyline through the poses)", in);
  add_trajectory_options(ftc, *a, "--trajectory", traj);
  ftc->add_option("--clearance", a->clearance,
                  "C: a length, or a multiple of the map's median spacing (6.5x)")
      ->required();
  ftc->add_option("--removed", a->removed, removed);
  ftc->footer(
      "Example:\n  slampost filter trajectory-clearance map.ply clear.ply --trajectory "
      "keyframes.txt --clearance 0.5");

  CLI::App* fob = a->observations = add_filter_subcommand(
      filt, *a, "observations",
      "Keep points observed at least N times (needs a per-point observation attribute)", in);
  fob->add_option("--min", a->min_observations, "Minimum observation count")->required();
  fob->add_option("--attribute", a->attribute,
                  "Attribute holding the count (default: observations)");
  fob->add_option("--removed", a->removed, removed);
  fob->footer("Example:\n  slampost filter observations map.ply clean.ply --min 3");

  CLI::App* fvd = a->viewing_distance =
      add_filter_subcommand(filt, *a, "viewing-distance",
                            "Drop points farther than D from the keyframe that observed them",
                            "Input cloud with a per-point keyframe index");
  add_trajectory_options(fvd, *a, "--keyframes", "Keyframe trajectory the indices refer to");
  fvd->add_option("--max-distance", a->max_distance,
                  "D: a length, or a multiple of the map's median spacing")
      ->required();
  fvd->add_option("--attribute", a->attribute,
                  "Attribute holding the keyframe index (default: first_keyframe)");
  fvd->add_option("--removed", a->removed, removed);
  fvd->footer(
      "Example:\n  slampost filter viewing-distance map.ply clean.ply --keyframes keyframes.txt "
      "--max-distance 5");
  CLI::App* fvis = a->visibility = add_filter_subcommand(
      filt, *a, "visibility",
      "Drop points that the rays from the keyframes to other points pass through",
      "Input cloud (with a per-point keyframe index, else rays start at the nearest keyframe)");
  add_trajectory_options(fvis, *a, "--keyframes", "Keyframe trajectory (the rays' starts)");
  fvis->add_option("--tolerance", a->tolerance,
                   "A ray passes through points within this of it: a length or Nx (0.5x)");
  fvis->add_option("--margin", a->margin,
                   "Each ray stops this far before its own point: a length or Nx (4x)");
  fvis->add_option("--min-rays", a->min_rays, "Rays through a point that remove it (2)");
  fvis->add_option("--support-neighbors", a->support_neighbors,
                   "Only points with this many others within --support-radius cast carving "
                   "rays (4; 0: every point)");
  fvis->add_option("--support-radius", a->support_radius,
                   "Radius of that support: a length or Nx (3x)");
  fvis->add_option("--attribute", a->attribute,
                   "Attribute holding the keyframe index (default: first_keyframe)");
  fvis->add_option("--removed", a->removed, removed);
  fvis->footer(
      "Example:\n  slampost filter visibility map.ply clean.ply --keyframes keyframes.txt");
  for (CLI::App* sub : {fst, frad, ftd, ftc, fob, fvd, fvis}) add_globals(sub, g);
  return {filt, [a, &g] { return run_filter(g, *a); }};
}

}  // namespace slampost::cli
