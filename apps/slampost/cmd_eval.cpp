// slampost eval: a map scored against a reference cloud or mesh (argument handling and printing
// only).
#include <cmath>
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/metrics/projective.hpp"
#include "slampost/pipeline/pipeline.hpp"

namespace slampost::cli {

namespace {

struct EvalArgs {
  std::vector<std::string> maps;
  std::string ref, crop = "none", traj, traj_format = "auto";
  std::string keyframes, keyframes_format = "auto", camera, pixel_match = "nearest";
  std::vector<double> taus;
  double margin = 0.0, crop_distance = 0.0, depth_tolerance = 0.05;
};

/// The human figures of one evaluation.
std::string eval_text(const metrics::EvalResult& r,
                      const std::optional<metrics::ProjectiveResult>& pr) {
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
  std::string text = buf;
  if (pr) {
    std::snprintf(
        buf, sizeof buf,
        "  study's deviation (projective, %s, %zu keyframes): %zu correspondences, %.1f %% of "
        "the map points matched;\n"
        "  mean |D| %.6g (deviation %.4f %%), |Dx| %.6g |Dy| %.6g |Dz| %.6g "
        "(%.4f / %.4f / %.4f %%)\n",
        metrics::to_string(pr->match), pr->keyframes, pr->correspondences,
        100.0 * pr->matched_share, pr->mean_abs[3], pr->deviation_pct[3], pr->mean_abs[0],
        pr->mean_abs[1], pr->mean_abs[2], pr->deviation_pct[0], pr->deviation_pct[1],
        pr->deviation_pct[2]);
    text += buf;
  }
  return text;
}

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
  const io::MeshData ref =
      io::read_mesh(a.ref, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}});
  print_notes(g, a.ref, ref.report.notes);
  if (a.keyframes.empty() != a.camera.empty())
    throw ParameterError(
        "the study's projective deviation needs both --keyframes and --camera (one was given)");
  // Every map is scored against the one reference, prepared once (its search structure and,
  // with --keyframes, its depth images): the same figures as one `eval` per map.
  const metrics::Reference prepared(ref.mesh, ep);
  std::optional<metrics::ProjectiveReference> pref;
  if (!a.keyframes.empty()) {
    io::TrajectoryReadOptions o;
    o.format = io::trajectory_format_from_string(a.keyframes_format);
    const Trajectory kf = io::read_trajectory(a.keyframes, o).trajectory;
    pipeline::EvaluateStage es;
    es.taus = ep.taus;
    es.depth_tolerance = a.depth_tolerance;
    es.pixel_match = metrics::pixel_match_from_string(a.pixel_match);
    pref.emplace(pipeline::projective_reference(ref.mesh, kf, pipeline::read_camera(a.camera), es,
                                                ep.parallel));
  }
  json all = json::array();
  std::string text;
  for (const std::string& path : a.maps) {
    const auto tm = std::chrono::steady_clock::now();
    const io::CloudData m = load(g, path);
    const metrics::EvalResult r = metrics::evaluate(m.cloud, prepared, ep);
    std::optional<metrics::ProjectiveResult> pr;
    if (pref) pr = metrics::evaluate_projective(m.cloud, *pref, r.reference_diagonal);
    json j;
    j["map"] = path;
    j["reference"] = a.ref;
    j.update(json(r));
    if (pr) j["study_deviation"] = *pr;
    j["seconds"] = {{"evaluate", r.seconds}, {"total", since(a.maps.size() == 1 ? t0 : tm)}};
    all.push_back(std::move(j));
    if (a.maps.size() > 1) text += path + ":\n";
    text += eval_text(r, pr);
  }
  // One map: its object (as always); several: {"reference", "maps": [one object per map]}.
  json j = all.size() == 1 ? all[0] : json{{"reference", a.ref}, {"maps", all}};
  emit(g, j, text);
  return 0;
}

}  // namespace

Command add_eval_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<EvalArgs>();
  CLI::App* c = app.add_subcommand(
      "eval",
      "Score a map against a reference cloud or mesh (accuracy, completeness, F-score, ...)");
  c->add_option("MAP", a->maps,
                "Map(s) (in the reference's frame and units: align first); several are each "
                "scored against the one reference, prepared once")
      ->required();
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
  c->add_option("--keyframes", a->keyframes,
                "Keyframe poses in the reference's frame (camera -> world), for the study's "
                "projective deviation (with --camera)");
  c->add_option("--keyframes-format", a->keyframes_format, "Their format")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--camera", a->camera,
                "Pinhole camera (YAML/JSON: width, height, fx, fy, cx, cy; the simulator's "
                "scenario.json; ORB-SLAM settings)");
  c->add_option("--depth-tolerance", a->depth_tolerance,
                "A map point hidden more than this fraction of the reference's depth behind it "
                "gets no correspondence (default 0.05)");
  c->add_option("--pixel-match", a->pixel_match,
                "Which visible map points of a pixel are matched: nearest (in depth, as a depth "
                "image shows the map) or every")
      ->check(CLI::IsMember({"nearest", "every"}));
  c->footer(
      "Examples:\n  slampost eval map_gt.ply --reference reference.ply --tau 0.05 --tau 0.1 "
      "--json\n"
      "  slampost eval map_gt.ply --reference room.off --crop box --crop-margin 0.5\n"
      "  slampost eval map_gt.ply --reference reference.ply --keyframes keyframes_gt.txt "
      "--camera scenario.json\n"
      "  slampost eval raw.ply final.ply --reference reference.ply --json   (one object per map "
      "under \"maps\")");
  add_globals(c, g);
  return {c, [a, &g] { return run_eval(g, *a); }};
}

}  // namespace slampost::cli
