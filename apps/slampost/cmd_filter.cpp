// slampost filter NAME: one filter stage of the registry (argument handling and printing only).
// The subcommands and their options are generated from the registry (stage_options.hpp).
#include <cstdio>
#include <deque>
#include <type_traits>
#include <variant>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/stage.hpp"
#include "stage_options.hpp"

namespace slampost::cli {

namespace {

struct FilterSub {
  CLI::App* app = nullptr;
  const pipeline::StageType* type = nullptr;
  StageOptions options;
};

struct FilterArgs {
  std::string in, out, removed, traj, traj_format = "auto";
  std::deque<FilterSub> subs;  ///< one per filter stage of the registry
  const FilterSub& selected() const {
    for (const FilterSub& s : subs)
      if (*s.app) return s;
    throw ParameterError("filter: give a filter");
  }
};

/// The trajectory a filter that needs keyframes runs with: --keyframes, else a sparse model's.
Trajectory trajectory_of(const Globals& g, const FilterArgs& a, io::MapData& d, json& j) {
  Trajectory traj;
  if (a.traj.empty()) {
    if (!d.keyframes)
      throw ParameterError(
          "--keyframes is required (the keyframes in the map's frame; a COLMAP or "
          "stella_vslam model brings its own)");
    traj = std::move(*d.keyframes);
    j["trajectory"] = a.in;
  } else {
    io::TrajectoryReadOptions o;
    o.format = io::trajectory_format_from_string(a.traj_format);
    const io::TrajectoryData td = io::read_trajectory(a.traj, o);
    print_notes(g, a.traj, td.report.notes);
    traj = td.trajectory;
    j["trajectory"] = a.traj;
  }
  j["trajectory_poses"] = traj.size();
  return traj;
}

std::string filter_text(const json& j, const pipeline::StageResult& sr, std::size_t points) {
  const filters::FilterResult& res = sr.filter;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s filter: %zu points -> %zu kept, %zu removed (%.3f s)\n",
                sr.name.c_str(), points, res.kept.size(), res.removed.size(), res.seconds);
  std::string human = buf;
  if (j.contains("labels")) {
    std::snprintf(buf, sizeof buf,
                  "  labelled outliers: %zu of %zu removed (precision %.3f, recall %.3f)\n",
                  j["labels"]["removed_labelled_outliers"].get<std::size_t>(),
                  j["labels"]["labelled_outliers"].get<std::size_t>(),
                  j["labels"]["precision"].get<double>(), j["labels"]["recall"].get<double>());
    human += buf;
  }
  for (const auto& w : sr.warnings) human += "warning: " + w + "\n";
  return human;
}

int run_filter(const Globals& g, FilterArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const Parallel par{g.threads};
  const FilterSub& sub = a.selected();
  const pipeline::Stage stage =
      stage_from_options(sub.type->name, sub.options, "filter " + sub.type->name);
  {
    std::vector<fs::path> ins{a.in};
    if (!a.traj.empty()) ins.push_back(a.traj);
    io::check_outputs(std::vector<fs::path>{a.out, a.removed}, ins);
  }
  // A sparse model (COLMAP, stella_vslam) brings its keyframes: they serve without --keyframes.
  io::MapData d = load_map(g, a.in);
  const double t_load = since(t0);
  json j;
  j["input"] = a.in;
  j["output"] = a.out;
  j["input_points"] = d.cloud.size();
  j["dropped_non_finite"] = d.report.dropped_non_finite;
  Trajectory traj;
  if (sub.type->needs_keyframes) traj = trajectory_of(g, a, d, j);
  const pipeline::StageResult sr = pipeline::run_stage(stage, d.cloud, {&traj, par});
  const filters::FilterResult& res = sr.filter;
  j["filter"] = sr.name;
  j["parameters"] = stage_parameters_json(stage, sr);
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
  j["warnings"] = sr.warnings;
  emit(g, j, filter_text(j, sr, d.cloud.size()));
  return 0;
}

}  // namespace

Command add_filter_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<FilterArgs>();
  CLI::App* filt =
      app.add_subcommand("filter", "One filter stage of the registry (docs/PIPELINE.md)");
  filt->require_subcommand(1);
  filt->footer(
      "Examples:\n"
      "  slampost filter statistical map.ply clean.ply --k 50 --std 1.0 --removed outliers.ply\n"
      "  slampost filter radius map.ply clean.ply --radius 6x --min-neighbors 4\n"
      "  slampost filter NAME --help   # a filter's parameters and their defaults");
  for (const pipeline::StageType& t : pipeline::stage_types()) {
    if (t.role != pipeline::StageRole::Filter) continue;
    FilterSub& s = a->subs.emplace_back();
    s.type = &t;
    std::string help = t.summary;
    help[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(help[0])));
    s.app = filt->add_subcommand(t.name, help);
    s.app->add_option("IN", a->in, "Input cloud or sparse model")->required();
    s.app->add_option("OUT", a->out, "Output cloud (kept points)")->required();
    s.app->add_option("--removed", a->removed, "Also write the removed points here");
    if (t.needs_keyframes) {
      s.app->add_option("--keyframes,--trajectory", a->traj,
                        "Keyframe trajectory in the map's frame (TUM, KITTI or EuRoC; default: a "
                        "sparse model's own keyframes)");
      s.app->add_option("--format", a->traj_format, "Trajectory format")
          ->check(CLI::IsMember(kTrajectoryFormats));
    }
    add_stage_options(s.app, t, s.options);
    if (!t.example.empty())
      s.app->footer("Example:\n  slampost filter " + t.name + " " + t.example);
    add_globals(s.app, g);
  }
  return {filt, [a, &g] { return run_filter(g, *a); }};
}

}  // namespace slampost::cli
