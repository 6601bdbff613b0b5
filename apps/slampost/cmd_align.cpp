// slampost align: a trajectory (and its map) aligned to ground truth, APE statistics as evo_ape
// (argument handling and printing only).
#include <cmath>
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/align/align.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"

namespace slampost::cli {

namespace {

struct AlignArgs {
  std::string est, gt, format = "auto", est_format, gt_format, method = "sim3", map, map_out,
                       traj_out, est_times, gt_times;
  align::AlignParams p;
};

/// The library's JSON of the alignment, with the association parameters this run used.
json alignment_json(const AlignArgs& a, const align::AlignResult& r) {
  json j = r;
  j["method"] = a.method;
  j["t_max_diff"] = a.p.association.t_max_diff;
  j["t_offset"] = a.p.association.t_offset;
  j["aligned_on"] = a.p.n_to_align ? std::min(a.p.n_to_align, r.ape.pairs) : r.ape.pairs;
  return j;
}

int run_align(const Globals& g, AlignArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!a.map_out.empty() && a.map.empty()) throw ParameterError("-o/--output needs --map");
  if (!a.map.empty() && a.map_out.empty())
    throw ParameterError("--map needs -o/--output for the aligned map");
  if (!std::isfinite(a.p.association.t_max_diff) || a.p.association.t_max_diff < 0)
    throw ParameterError("--t-max-diff must be >= 0");
  a.p.method = align::method_from_string(a.method);
  {
    std::vector<fs::path> ins{a.est, a.gt};
    for (const auto& t : {a.est_times, a.gt_times, a.map})
      if (!t.empty()) ins.push_back(t);
    io::check_outputs(std::vector<fs::path>{a.map_out, a.traj_out}, ins);
  }
  const io::TrajectoryData est = read_trajectory_arg(a.est, a.est_format, a.format, a.est_times);
  const io::TrajectoryData gt = read_trajectory_arg(a.gt, a.gt_format, a.format, a.gt_times);
  print_notes(g, a.est, est.report.notes);
  print_notes(g, a.gt, gt.report.notes);
  const align::AlignResult r = align::align_trajectories(gt.trajectory, est.trajectory, a.p);
  if (!r.association.note.empty()) print_notes(g, a.est, {r.association.note});
  json j;
  j["est"] = a.est;
  j["gt"] = a.gt;
  j["est_poses"] = est.trajectory.size();
  j["gt_poses"] = gt.trajectory.size();
  j.update(alignment_json(a, r));
  j["notes"] = est.report.notes;
  std::vector<fs::path> inputs{a.est, a.gt};
  for (const auto& t : {a.est_times, a.gt_times})
    if (!t.empty()) inputs.push_back(t);
  if (!a.map.empty()) {
    inputs.push_back(a.map);
    const io::CloudData m = load(g, a.map);
    const PointCloud aligned = align::apply(r.alignment, m.cloud);
    io::WriteOptions wo;
    wo.parallel = Parallel{g.threads};
    wo.inputs = inputs;
    io::write_cloud(a.map_out, aligned, wo);
    const BoundingBox bb = bounding_box(aligned);
    j["map"] = {
        {"input", a.map},
        {"output", a.map_out},
        {"input_points", m.cloud.size()},
        {"output_points", aligned.size()},
        {"bbox", {{"min", vec3(bb.min)}, {"max", vec3(bb.max)}, {"diagonal", bb.diagonal()}}}};
  }
  // The trajectory must not replace the map just written.
  if (!a.map_out.empty()) inputs.push_back(a.map_out);
  if (!a.traj_out.empty())
    io::write_trajectory(a.traj_out, align::apply(r.alignment, est.trajectory),
                         io::TrajectoryFormat::Tum, inputs);
  j["seconds"] = since(t0);
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "%s alignment on %zu pairs: APE rmse %.6f, mean %.6f, median %.6f, std %.6f, min "
                "%.6f, max %.6f, scale %.6f\n",
                a.method.c_str(), r.ape.pairs, r.ape.rmse, r.ape.mean, r.ape.median, r.ape.std,
                r.ape.min, r.ape.max, r.alignment.scale);
  std::string human = buf;
  if (!a.map.empty()) human += "aligned map written to " + a.map_out + "\n";
  emit(g, j, human);
  return 0;
}

}  // namespace

Command add_align_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<AlignArgs>();
  CLI::App* c = app.add_subcommand(
      "align",
      "Align an estimated trajectory (and its map) to ground truth; APE statistics as evo_ape");
  c->add_option("--est", a->est, "Estimated trajectory (the map's frame)")->required();
  c->add_option("--gt", a->gt, "Ground-truth trajectory")->required();
  c->add_option("--format", a->format,
                "Trajectory format of both files (or --est-format, --gt-format)")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--est-format", a->est_format, "Trajectory format of --est (default: --format)")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--gt-format", a->gt_format, "Trajectory format of --gt (default: --format)")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--method", a->method,
                "sim3 (evo -as), se3 (evo -a), per-axis (the study's Algorithm 2), origin, none")
      ->check(CLI::IsMember({"sim3", "se3", "per-axis", "origin", "none"}));
  c->add_option("--t-max-diff", a->p.association.t_max_diff,
                "Max. time difference for associating stamps (s)")
      ->default_val(0.01);
  c->add_option("--t-offset", a->p.association.t_offset,
                "Time offset added to the estimate's stamps (s)")
      ->default_val(0.0);
  c->add_option("--n-to-align", a->p.n_to_align, "Align on the first N pairs only (0 = all)")
      ->default_val(0);
  c->add_option("--map", a->map,
                "Map in the estimate's frame, brought into the ground-truth frame");
  c->add_option("-o,--output", a->map_out, "Where to write the aligned map (needs --map)");
  c->add_option("--aligned-trajectory", a->traj_out, "Write the aligned estimate here (TUM)");
  c->add_option("--est-times", a->est_times, "KITTI times file for --est");
  c->add_option("--gt-times", a->gt_times, "KITTI times file for --gt");
  c->footer(
      "Examples:\n  slampost align --est KeyFrameTrajectory.txt --gt groundtruth.txt --map "
      "MapPoints.txt -o map_gt.ply --json\n"
      "  slampost align --est KITTI_00_ORB.txt --gt KITTI_00_gt.txt --method se3");
  add_globals(c, g);
  return {c, [a, &g] { return run_align(g, *a); }};
}

}  // namespace slampost::cli
