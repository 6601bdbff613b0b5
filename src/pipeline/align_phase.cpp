// The alignment phase of process: the map and keyframes brought into the ground-truth frame,
// and the warnings on a doubtful fit (phases.hpp).
#include <chrono>
#include <cstdio>

#include "phases.hpp"
#include "slampost/core/error.hpp"

namespace slampost::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Few associated pairs, or an APE large against the path: the map's frame and scale are doubtful.
void alignment_warnings(const Trajectory& gt, std::size_t keyframes, const align::AlignResult& a,
                        std::vector<std::string>& w) {
  char b[320];
  const std::size_t pairs = a.ape.pairs;
  if (pairs < kWarnMinPairs ||
      static_cast<double>(pairs) < kWarnPairShare * static_cast<double>(keyframes)) {
    std::snprintf(
        b, sizeof b,
        "alignment: only %zu pairs of %zu keyframes associated with the ground truth: the map's "
        "frame and scale rest on few poses (check the stamps' units and --t-max-diff)",
        pairs, keyframes);
    w.push_back(b);
  }
  if (a.association.repeated_stamps) w.push_back("alignment: " + a.association.note);
  double length = 0;
  for (std::size_t i = 1; i < gt.size(); ++i)
    length += (gt.positions[i] - gt.positions[i - 1]).norm();
  if (length > 0 && a.ape.rmse > kWarnApeShare * length) {
    std::snprintf(
        b, sizeof b,
        "alignment: APE RMSE %.3g is %.1f %% of the ground-truth path length %.3g: a poor fit",
        a.ape.rmse, 100.0 * a.ape.rmse / length, length);
    w.push_back(b);
  }
}

}  // namespace

void align_phase(const Inputs& in, const Config& cfg, PointCloud& cur, Trajectory& kf, Result& r,
                 const std::function<void(std::string_view, double)>& tick) {
  if (!in.groundtruth) return;
  tick("align", 0);
  const auto ta = Clock::now();
  if (kf.empty())
    throw ParameterError("aligning to ground truth needs the keyframe trajectory (--keyframes)");
  align::AlignParams ap;
  ap.method = cfg.align.method;
  ap.association.t_max_diff = cfg.align.t_max_diff;
  ap.association.t_offset = cfg.align.t_offset;
  r.alignment = align::align_trajectories(*in.groundtruth, kf, ap);
  if (!r.alignment->association.note.empty())
    r.warnings.push_back("alignment: " + r.alignment->association.note);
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
  alignment_warnings(*in.groundtruth, kf.size(), *r.alignment, r.warnings);
  tick("align", 1);
}

}  // namespace slampost::pipeline
