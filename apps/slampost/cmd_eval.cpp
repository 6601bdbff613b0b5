// slampost eval: a map scored against a reference cloud or mesh (argument handling and printing
// only).
#include <cmath>
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/metrics/metrics.hpp"

namespace slampost::cli {

namespace {

struct EvalArgs {
  std::string map, ref, crop = "none", traj, traj_format = "auto";
  std::vector<double> taus;
  double margin = 0.0, crop_distance = 0.0;
};

int run_eval(const Globals& g, const EvalArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  metrics::EvalParams ep;
  if (!a.taus.empty()) ep.taus = a.taus;
  for (double t : ep.taus)
    if (!(t > 0) || !std::isfinite(t)) throw ParameterError("--tau must be a finite number > 0");
  ep.crop = a.crop == "box"          ? metrics::Crop::MapBox
            : a.crop == "trajectory" ? metrics::Crop::Trajectory
                                     : metrics::Crop::None;
  ep.crop_margin = a.margin;
  ep.crop_distance = a.crop_distance;
  ep.parallel = Parallel{g.threads};
  if (ep.crop == metrics::Crop::Trajectory && (a.traj.empty() || !(a.crop_distance > 0)))
    throw ParameterError("--crop trajectory needs --trajectory and --crop-distance > 0");
  Trajectory traj;
  if (!a.traj.empty()) {
    io::TrajectoryReadOptions o;
    o.format = io::trajectory_format_from_string(a.traj_format);
    traj = io::read_trajectory(a.traj, o).trajectory;
    ep.trajectory = &traj;
  }
  const io::CloudData m = load(g, a.map);
  const io::MeshData ref =
      io::read_mesh(a.ref, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}});
  print_notes(g, a.ref, ref.report.notes);
  const metrics::EvalResult r = metrics::evaluate(m.cloud, ref.mesh, ep);
  json j;
  j["map"] = a.map;
  j["reference"] = a.ref;
  j.update(json(r));
  j["seconds"] = {{"evaluate", r.seconds}, {"total", since(t0)}};
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "%zu map points vs %zu reference points%s: accuracy mean %.6g (deviation %.4f %%), "
                "completeness mean %.6g,\n"
                "  tau %.4g: precision %.4f recall %.4f F-score %.4f; Chamfer %.6g, Hausdorff "
                "%.6g\n",
                r.map_points, r.reference_points, r.reference_triangles ? " (mesh samples)" : "",
                r.accuracy_mean, r.deviation_pct, r.completeness_mean, r.per_tau[0].tau,
                r.per_tau[0].precision, r.per_tau[0].recall, r.per_tau[0].fscore, r.chamfer,
                r.hausdorff);
  emit(g, j, buf);
  return 0;
}

}  // namespace

Command add_eval_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* c = app.add_subcommand(
      "eval",
      "Score a map against a reference cloud or mesh (accuracy, completeness, F-score, ...)");
  c->add_option("MAP", a->map, "Map (in the reference's frame and units: align first)")->required();
  c->add_option("--reference", a->ref,
                "Dense reference cloud or triangle mesh (.ply/.off with faces)")
      ->required();
  c->add_option("--tau", a->taus,
                "Distance threshold(s) for precision/recall/F-score (repeatable; default 0.05)");
  c->add_option(
       "--crop", a->crop,
       "Crop the reference to what the map could see: none, box (map bbox + margin), trajectory")
      ->check(CLI::IsMember({"none", "box", "trajectory"}));
  c->add_option("--crop-margin", a->margin, "Margin for --crop box (units)");
  c->add_option("--trajectory", a->traj, "Trajectory for --crop trajectory (reference frame)");
  c->add_option("--trajectory-format", a->traj_format, "Its format")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--crop-distance", a->crop_distance,
                "Keep reference points within this distance of the trajectory");
  c->footer(
      "Examples:\n  slampost eval map_gt.ply --reference reference.ply --tau 0.05 --tau 0.1 "
      "--json\n"
      "  slampost eval map_gt.ply --reference room.off --crop box --crop-margin 0.5");
  add_globals(c, g);
  return {c, [a, &g] { return run_eval(g, *a); }};
}

}  // namespace slampost::cli
