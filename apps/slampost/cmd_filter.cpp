// slampost filter ...: outlier removal (argument handling and printing only).
#include <cmath>
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::cli {

namespace {

struct FilterArgs {
  std::string in, out, removed, radius, traj, traj_format = "auto", max_distance, attribute,
                                              clearance, duplicates = "keep";
  filters::StatisticalParams sp;
  filters::RadiusParams rp;
  double std_mul = 1.0, min_observations = 2;
  CLI::App *statistical = nullptr, *radius_cmd = nullptr, *traj_distance = nullptr,
           *traj_clearance = nullptr, *observations = nullptr, *viewing_distance = nullptr;
  bool needs_trajectory() const { return *traj_distance || *viewing_distance || *traj_clearance; }
};

/// Validates every parameter before anything is loaded; returns the length argument, if any.
search::Length validate(FilterArgs& a) {
  if (!a.removed.empty() && fs::exists(a.removed) && fs::exists(a.out) &&
      fs::equivalent(a.removed, a.out))
    throw ParameterError("--removed and OUT name the same file");
  if (*a.statistical) {
    if (a.sp.k < 1) throw ParameterError("--k must be >= 1, got " + std::to_string(a.sp.k));
    if (!std::isfinite(a.sp.std_mul)) throw ParameterError("--std must be a finite number");
  }
  search::Length len;
  if (*a.radius_cmd) {
    len = search::parse_length(a.radius, "--radius");
    if (len.value <= 0) throw ParameterError("--radius must be > 0");
    if (a.rp.min_neighbors < 0) throw ParameterError("--min-neighbors must be >= 0");
  }
  if (*a.traj_distance || *a.viewing_distance)
    len = search::parse_length(a.max_distance, "--max-distance");
  if (*a.traj_clearance) {
    len = search::parse_length(a.clearance, "--clearance");
    if (!(len.value >= 0)) throw ParameterError("--clearance must be >= 0, got " + a.clearance);
  }
  if (*a.observations && !std::isfinite(a.min_observations))
    throw ParameterError("--min must be a finite number");
  return len;
}

/// Runs the selected filter with `length` resolved; fills j's filter, parameters, statistics.
filters::FilterResult dispatch(FilterArgs& a, const PointCloud& cloud, const Trajectory& traj,
                               double length, const Parallel& par, json& j) {
  if (*a.statistical) {
    const filters::StatisticalResult r = filters::statistical_outlier_removal(cloud, a.sp);
    j["filter"] = "statistical";
    j["parameters"] = {{"k", a.sp.k},
                       {"std", a.sp.std_mul},
                       {"negative", a.sp.negative},
                       {"duplicates", a.duplicates}};
    j["statistics"] = {{"mean", r.mean}, {"std", r.stddev}, {"threshold", r.threshold}};
    return r;
  }
  if (*a.radius_cmd) {
    a.rp.radius = length;
    const filters::RadiusResult r = filters::radius_outlier_removal(cloud, a.rp);
    j["filter"] = "radius";
    j["parameters"] = {{"radius", a.rp.radius},
                       {"radius_arg", a.radius},
                       {"min_neighbors", a.rp.min_neighbors},
                       {"negative", a.rp.negative},
                       {"duplicates", a.duplicates}};
    return r;
  }
  if (*a.traj_distance) {
    filters::TrajectoryDistanceParams tp;
    tp.max_distance = length;
    tp.parallel = par;
    const filters::TrajectoryDistanceResult r =
        filters::trajectory_distance_filter(cloud, traj, tp);
    j["filter"] = "trajectory-distance";
    j["parameters"] = {{"max_distance", tp.max_distance}, {"max_distance_arg", a.max_distance}};
    double dmax = 0;
    for (double x : r.distances) dmax = std::max(dmax, x);
    j["statistics"] = {{"max_point_distance", dmax}};
    return r;
  }
  if (*a.traj_clearance) {
    filters::TrajectoryClearanceParams tp;
    tp.clearance = length;
    tp.parallel = par;
    j["filter"] = "trajectory-clearance";
    j["parameters"] = {{"clearance", tp.clearance}, {"clearance_arg", a.clearance}};
    return filters::trajectory_clearance_filter(cloud, traj, tp);
  }
  if (*a.observations) {
    filters::ObservationParams op;
    if (!a.attribute.empty()) op.attribute = a.attribute;
    op.min_observations = a.min_observations;
    j["filter"] = "observations";
    j["parameters"] = {{"min", op.min_observations}, {"attribute", op.attribute}};
    return filters::observation_filter(cloud, op);
  }
  filters::ViewingDistanceParams vp;
  if (!a.attribute.empty()) vp.attribute = a.attribute;
  vp.max_distance = length;
  j["filter"] = "viewing-distance";
  j["parameters"] = {{"max_distance", vp.max_distance},
                     {"max_distance_arg", a.max_distance},
                     {"attribute", vp.attribute}};
  return filters::viewing_distance_filter(cloud, traj, vp);
}

int run_filter(const Globals& g, FilterArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const Parallel par{g.threads};
  a.sp.parallel = par;
  a.rp.parallel = par;
  a.sp.std_mul = a.std_mul;
  a.sp.duplicates = a.rp.duplicates =
      a.duplicates == "merge" ? filters::Duplicates::Merge : filters::Duplicates::Keep;
  const search::Length len = validate(a);
  const io::CloudData d = load(g, a.in);
  const double t_load = since(t0);
  json j;
  j["input"] = a.in;
  j["output"] = a.out;
  j["input_points"] = d.cloud.size();
  j["dropped_non_finite"] = d.report.dropped_non_finite;
  double median = 0;
  if (len.relative) {
    median = search::compute_spacing(d.cloud, par).median;
    if (!(median > 0))
      throw InputError(a.in +
                       ": the median spacing is 0 (duplicate points): give the length as an "
                       "absolute value");
  }
  Trajectory traj;
  if (a.needs_trajectory()) {
    io::TrajectoryReadOptions o;
    o.format = io::trajectory_format_from_string(a.traj_format);
    const io::TrajectoryData td = io::read_trajectory(a.traj, o);
    print_notes(g, a.traj, td.report.notes);
    traj = td.trajectory;
    j["trajectory"] = a.traj;
    j["trajectory_poses"] = traj.size();
  }
  const filters::FilterResult res = dispatch(a, d.cloud, traj, len.resolve(median), par, j);
  if (len.relative) j["parameters"]["median_spacing"] = median;
  j["kept"] = res.kept.size();
  j["removed"] = res.removed.size();
  if (!res.merged.empty()) j["merged_duplicates"] = res.merged.size();
  j["output_points"] = res.kept.size();
  if (auto ls = label_scores(d.cloud, res); !ls.is_null()) j["labels"] = ls;
  io::WriteOptions wo;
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
  c->add_option(flag, a.traj, help)->required();
  c->add_option("--format", a.traj_format, "Trajectory format")
      ->check(CLI::IsMember({"auto", "tum", "kitti", "euroc"}));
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
  for (CLI::App* sub : {fst, frad, ftd, ftc, fob, fvd}) add_globals(sub, g);
  return {filt, [a, &g] { return run_filter(g, *a); }};
}

}  // namespace slampost::cli
