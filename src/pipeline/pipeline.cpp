// pipeline::run: alignment, the stage chain, evaluation and OctoMaps, in named phases; the summary.
#include "slampost/pipeline/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "robot_setup.hpp"
#include "slampost/core/error.hpp"
#include "slampost/filters/labels.hpp"

namespace slampost::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The name a stage reports (StageResult::name) before it runs.
std::string report_name(const Stage& s) {
  if (s.role() == StageRole::Filter) return s.type;
  return "upsample:" + (s.type == "mls-smoothing" ? std::string("none") : s.type);
}

constexpr const char* kClearanceAgain = "trajectory-clearance-after-upsampling";

MapFigures figures(const PointCloud& map, const Config& cfg, const Inputs& in, const Trajectory& kf,
                   const Trajectory& path, const octo::CellKeys* reference_cells, double resolution,
                   const RobotModel& robot, const Parallel& par, const PointCloud* observed,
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
    op.points_occupied = cfg.octomap.points_occupied;
    op.discretize = cfg.octomap.discretize;
    op.max_range = cfg.octomap.max_range;
    op.prob_hit = cfg.octomap.prob_hit;
    op.prob_miss = cfg.octomap.prob_miss;
    auto m = std::make_unique<octo::OccupancyMap>(octo::build_occupancy_map(map, kf, op, observed));
    if (cfg.octomap.flown_free && !path.empty()) {
      const octo::CellKeys body = octo::flown_body_cells(path, robot, resolution);
      f.flown_body = m->mark_known_free(body);
      f.flown_body_cells = body.size();
    }
    f.octomap = m->stats();
    f.planning = octo::planning_figures(*m, path, robot,
                                        reference_cells ? *reference_cells : octo::CellKeys{});
    if (keep) *keep = std::move(m);
  }
  return f;
}

}  // namespace

namespace {

/// What the chain phase works on and produces.
struct ChainState {
  PointCloud cur;
  const Trajectory& kf;
  Result& r;
  const Config& cfg;
  const Parallel& par;
  const std::function<void(std::string_view, double)>& tick;
  std::vector<Stage> again;  ///< clearances, resolved, to apply again after each upsampler
  /// The positions the first upsampler started from (the observed map points that the filters
  /// kept): their cells stay occupied in the final octree (OccupancyParams::points_occupied),
  /// where the final map still holds a point. Kept only when the octree will use them.
  std::optional<PointCloud> observed;
};

/// Appends the points a filter removed to r.removed, with the attribute removed_by_stage.
void collect_removed(Result& r, const PointCloud& cur, const std::vector<std::uint32_t>& removed) {
  PointCloud gone = cur.select(removed);
  gone.add_attribute("removed_by_stage", ScalarType::UInt8, static_cast<double>(r.stages.size()));
  if (r.removed.empty()) {
    r.removed = std::move(gone);
    return;
  }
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
  for (auto& l : r.removed.lists) {
    const IndexList* m = gone.find_list(l.name);
    for (std::size_t i = 0; i < gone.size(); ++i)
      l.push_back(m ? m->of(i) : std::span<const std::uint32_t>{});
  }
}

StageReport report_of(const StageResult& res, std::size_t input_points) {
  StageReport s;
  s.name = res.name;
  s.input_points = input_points;
  s.median_spacing = res.median_spacing;
  s.parameters = res.parameters;
  s.statistics = res.statistics;
  return s;
}

/// The stage's report and its warnings (StageResult::warnings) into the result.
void finish_stage(ChainState& st, StageReport& s, const StageResult& res, Clock::time_point t0) {
  s.output_points = st.cur.size();
  st.r.warnings.insert(st.r.warnings.end(), res.warnings.begin(), res.warnings.end());
  s.seconds = since(t0);
  st.r.stages.push_back(s);
  if (st.cfg.write_stages) st.r.stage_clouds.push_back(st.cur);
  st.tick(s.name, 1);
}

/// A filter stage: the kept points go on, the removed ones to r.removed.
void filter_phase(ChainState& st, const Stage& stage, const StageContext& ctx) {
  const auto t0 = Clock::now();
  st.tick(stage.type, 0);
  const StageResult res = run_stage(stage, st.cur, ctx);
  StageReport s = report_of(res, st.cur.size());
  s.removed = res.filter.removed.size();
  s.removed_labelled_outliers = filters::count_labelled(st.cur, res.filter.removed);
  collect_removed(st.r, st.cur, res.filter.removed);
  st.cur = st.cur.select(res.filter.kept);
  if (!res.skipped && repeats_after_upsampling(stage, st.kf)) {
    // A robot's clearance resolves the same again (the robot's lengths do not depend on the
    // stage's input); a relative clearance is kept as the length it resolved to here.
    Stage again = stage;
    if (!stage.flag("robot"))
      again.set("clearance", search::Length{res.parameters.front().second, false});
    st.again.push_back(again);
  }
  finish_stage(st, s, res, t0);
}

/// An upsampler stage, then every earlier clearance again: upsampled points inside the tube are
/// dropped (they are not map points, so they do not go to r.removed).
void upsample_phase(ChainState& st, const Stage& stage, const StageContext& ctx) {
  if (st.cur.empty()) return;  // nothing to fit
  const auto t0 = Clock::now();
  st.tick(report_name(stage), 0);
  if (!st.observed && st.cfg.octomap.enabled && st.cfg.octomap.rays &&
      st.cfg.octomap.points_occupied) {
    st.observed.emplace();
    st.observed->positions = st.cur.positions;  // positions are all the octree needs
  }
  StageResult res = run_stage(stage, st.cur, ctx);
  StageReport s = report_of(res, st.cur.size());
  st.cur = std::move(res.mls.cloud);
  finish_stage(st, s, res, t0);
  for (const Stage& again : st.again) {
    st.tick(kClearanceAgain, 0);
    const auto tc = Clock::now();
    const StageResult cr = run_stage(again, st.cur, ctx);
    StageReport c = report_of(cr, st.cur.size());
    c.name = kClearanceAgain;
    c.removed = cr.filter.removed.size();
    // Upsampled points are not map points: reported apart from the labelled-outlier recall.
    c.parameters.push_back(
        {"removed_with_labelled_source",
         static_cast<double>(filters::count_labelled(st.cur, cr.filter.removed))});
    if (!cr.filter.removed.empty()) st.cur = st.cur.select(cr.filter.kept);
    finish_stage(st, c, cr, tc);
  }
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

/// The map and keyframes brought into the ground-truth frame (when one is given).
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

/// Whether a stage of the chain clears the robot's body.
bool uses_robot(const Config& cfg) {
  for (const Stage& s : cfg.chain)
    if (s.type == "trajectory-clearance" && s.flag("robot")) return true;
  return false;
}

/// The ground robot's band, (ground + step, ground + height], over the median ground height
/// under the path.
octo::GridParams ground_band(const RobotModel& robot, const Trajectory& path) {
  std::vector<double> g;
  g.reserve(path.size());
  for (const auto& p : path.positions) g.push_back(height_of(p, robot.up));
  std::nth_element(g.begin(), g.begin() + static_cast<std::ptrdiff_t>(g.size() / 2), g.end());
  const double ground = g[g.size() / 2] - robot.camera_height;
  octo::GridParams gp;
  gp.up = robot.up;
  gp.band_min = ground + robot.step;
  gp.band_max = ground + robot.height;
  return gp;
}

/// Whether run() will make the planner's check (PlannerStage): with the octree and a path.
bool plans(const Config& cfg, const Inputs& in) {
  return cfg.octomap.enabled && cfg.planner.enabled && cfg.planner.pairs > 0 && !in.map.empty() &&
         (in.groundtruth ? !in.groundtruth->empty() : !in.keyframes.empty());
}

/// The planner's check of the raw and final maps, against the truth when there is one.
void planner_phase(const Config& cfg, const Trajectory& path, const RobotContext& rc_robot,
                   const octo::OccupancyMap& raw_map, const octo::OccupancyMap& final_map,
                   const std::vector<Eigen::Vector3f>* truth_points, Result& r,
                   const Parallel& par) {
  const auto t0 = Clock::now();
  const RobotModel& robot = rc_robot.robot;
  const double res = rc_robot.resolution;
  const PlannerStage& pc = cfg.planner;
  const bool ground = robot.type == RobotType::Ground;
  octo::GridParams band;
  double ground_height = 0;
  if (ground) {
    band = ground_band(robot, path);
    ground_height = band.band_min - robot.step;
  }
  // The truth's radius: the robot's, or less where the flown path itself came closer to the
  // reference (the robot model is then larger than the space it flew through), less half a cell.
  const double step = (robot.radius > 0 ? std::min(res, robot.radius) : res) / 2;
  std::optional<planning::Truth> truth;
  double flown_clearance = -1, truth_radius = robot.radius;
  if (truth_points) {
    truth.emplace(*truth_points, robot, ground_height);
    flown_clearance = truth->path_clearance(path, record_gap(path), step);
    // Less half a cell: the octree places an obstacle no more precisely than within its cell.
    truth_radius = std::max(0.0, std::min(robot.radius, flown_clearance) - res / 2);
  }
  // No reference point in reach (a ground robot's empty band): nothing to record.
  if (!std::isfinite(flown_clearance)) flown_clearance = -1;
  planning::PairParams pp;
  pp.pairs = pc.pairs;
  pp.seed = pc.seed;
  pp.min_share = pc.min_separation;
  // With the truth, pairs whose straight line it blocks: they test whether the map shows what is
  // in the way (a pair in open sight tests only false obstacles).
  planning::PairPreference blocked;
  if (truth)
    blocked = [&](std::size_t a, std::size_t b) {
      return truth->clearance({path.positions[a], path.positions[b]}, step) < truth_radius;
    };
  const std::vector<planning::PlanPair> pairs = planning::choose_pairs(path, pp, blocked);
  // How many pairs the truth separates: only their plans can show a hole of the map.
  std::size_t separated = 0;
  if (truth)
    for (const planning::PlanPair& q : pairs) separated += blocked(q.start, q.goal);
  planning::PlannerParams pl;
  pl.unknown = pc.unknown;
  pl.max_iterations = pc.max_iterations;
  pl.seed = pc.seed;
  pl.parallel = par;
  // The planner's body: the robot's radius and the padding (PlannerStage::padding).
  RobotModel padded = robot;
  padded.radius += rc_robot.padding;
  planning::planning_box(path, pc.margin, padded.radius + 2 * res, pl.lo, pl.hi);
  auto plan = [&](const octo::OccupancyMap& m) {
    planning::PlanReport rep;
    if (ground) {
      const octo::OccupancyGrid g = octo::project_grid(m, band);
      rep = planning::plan_in_grid(g, path, pairs, padded, ground_height, pl);
    } else {
      rep = planning::plan_in_octree(m, path, pairs, padded, pl);
    }
    if (truth) planning::check_against_truth(rep, *truth, truth_radius, step, par);
    return rep;
  };
  try {
    r.raw.plans = plan(raw_map);
    r.final.plans = plan(final_map);
  } catch (const ParameterError& e) {
    r.raw.plans.reset();
    r.final.plans.reset();
    r.warnings.push_back(std::string("planner check skipped: ") + e.what());
  }
  StageReport s;
  s.name = "planner";
  s.input_points = s.output_points = r.map.size();
  s.seconds = since(t0);
  s.parameters = {{"pairs", static_cast<double>(pairs.size())},
                  {"max_iterations", static_cast<double>(pc.max_iterations)},
                  {"unknown_occupied", pc.unknown == planning::UnknownSpace::Occupied ? 1.0 : 0.0},
                  {"padding", rc_robot.padding}};
  if (truth && flown_clearance >= 0)
    s.parameters.insert(s.parameters.end(),
                        {{"flown_clearance", flown_clearance},
                         {"truth_radius", truth_radius},
                         {"pairs_blocked_by_truth", static_cast<double>(separated)}});
  r.stages.push_back(s);
}

/// Evaluation and OctoMaps of the raw and final maps (the same resolution for both), then the
/// planner's check.
void evaluate_phase(const Inputs& in, const Config& cfg, const PointCloud& raw,
                    const PointCloud* observed, const Trajectory& kf, const Trajectory& path,
                    const RobotContext& rc_robot, Result& r, const Parallel& par,
                    const std::function<void(std::string_view, double)>& tick) {
  tick("evaluate+octomap", 0);
  const auto te = Clock::now();
  // OctoMap lengths relative to the raw (aligned) map's spacing (resolved in run): the raw and
  // final octrees share one resolution, whatever the stages did to the density.
  const double res = cfg.octomap.enabled ? rc_robot.resolution : 0.0;
  const RobotModel& robot = rc_robot.robot;
  // The reference surface (its points, or samples of its mesh every half cell) and its occupied
  // cells, once for both maps.
  std::optional<octo::CellKeys> ref_cells;
  PointCloud samples;
  const std::vector<Eigen::Vector3f>* truth = nullptr;
  if (in.reference && res > 0) {
    if (in.reference->triangles.empty()) {
      truth = &in.reference->vertices.positions;
      ref_cells = octo::occupied_cells(in.reference->vertices, res);
    } else {
      samples.positions = metrics::sample_mesh_surface(*in.reference, res / 2, 20'000'000);
      truth = &samples.positions;
      ref_cells = octo::occupied_cells(samples, res);
    }
  }
  const octo::CellKeys* rc = ref_cells ? &*ref_cells : nullptr;
  std::unique_ptr<octo::OccupancyMap> raw_octree;
  r.raw = figures(raw, cfg, in, kf, path, rc, res, robot, par, nullptr, &raw_octree);
  r.final = figures(r.map, cfg, in, kf, path, rc, res, robot, par, observed, &r.octomap);
  if (in.reference && in.camera && !kf.empty() && cfg.evaluate.projective != ProjectiveMode::Off) {
    const metrics::ProjectiveReference pref =
        projective_reference(*in.reference, kf, *in.camera, cfg.evaluate, par);
    const std::pair<const PointCloud*, MapFigures*> maps[] = {{&raw, &r.raw}, {&r.map, &r.final}};
    for (auto [map, f] : maps)
      if (f->eval)
        f->projective = metrics::evaluate_projective(*map, pref, f->eval->reference_diagonal);
  }
  if (r.octomap && robot.type == RobotType::Ground && cfg.robot.grid && !path.empty()) {
    r.grid_params = ground_band(robot, path);
    r.grid = octo::project_grid(*r.octomap, r.grid_params);
    if (cfg.robot.costmap)
      r.costmap = octo::inflate_costmap(*r.grid, {robot.radius, r.robot_setup.inflation_radius,
                                                  r.robot_setup.cost_scaling_factor});
    if (cfg.robot.inflate) {
      r.grid_params.inflation = robot.radius;
      r.grid = octo::project_grid(*r.octomap, r.grid_params);
    }
  }
  if (r.final.flown_body.occupied > 0)
    r.warnings.push_back("flown path: " + std::to_string(r.final.flown_body.occupied) +
                         " occupied cells of the final map lie inside the robot's body along its "
                         "flown path (observed points where it was): left occupied");
  StageReport s;
  s.name = "evaluate+octomap";
  s.input_points = s.output_points = r.map.size();
  s.seconds = since(te);
  s.parameters = {{"resolution", res}, {"robot_radius", robot.radius}};
  if (robot.type == RobotType::Ground)
    s.parameters.insert(s.parameters.end(), {{"robot_height", robot.height},
                                             {"camera_height", robot.camera_height},
                                             {"step", robot.step}});
  r.stages.push_back(s);
  tick("evaluate+octomap", 1);
  if (plans(cfg, in) && res > 0) {
    tick("planner", 0);
    // An empty map has no octree: plan in an empty one (every cell unknown).
    octo::OccupancyParams op;
    op.resolution = res;
    const octo::OccupancyMap empty(op);
    planner_phase(cfg, path, rc_robot, raw_octree ? *raw_octree : empty,
                  r.octomap ? *r.octomap : empty, truth, r, par);
    tick("planner", 1);
  }
  if (cfg.octomap.esdf && res > 0) esdf_phase(raw_octree.get(), r.octomap.get(), r);
}

}  // namespace

std::vector<std::string> stage_names(const Inputs& in, const Config& cfg) {
  std::vector<std::string> v;
  if (in.groundtruth) v.emplace_back("align");
  std::size_t tubes = 0;
  for (const auto& s : cfg.chain) {
    v.push_back(report_name(s));
    if (s.role() == StageRole::Upsampler)
      v.insert(v.end(), tubes, kClearanceAgain);
    else
      tubes += repeats_after_upsampling(s, in.keyframes);
  }
  v.emplace_back("evaluate+octomap");
  if (plans(cfg, in)) v.emplace_back("planner");
  return v;
}

metrics::ProjectiveReference projective_reference(const TriangleMesh& reference,
                                                  const Trajectory& keyframes,
                                                  const PinholeCamera& camera,
                                                  const EvaluateStage& evaluate,
                                                  const Parallel& par, bool medians) {
  metrics::ProjectiveParams pp;
  pp.medians = medians;
  pp.camera = camera;
  pp.depth_tolerance = evaluate.depth_tolerance;
  pp.match = evaluate.pixel_match;
  pp.parallel = par;
  if (reference.triangles.empty())
    return metrics::ProjectiveReference(reference.vertices.positions, keyframes, pp);
  // A mesh: its surface samples at the spacing the completeness uses (EvalParams' default).
  pp.reference_spacing = *std::min_element(evaluate.taus.begin(), evaluate.taus.end()) / 2;
  return metrics::ProjectiveReference(
      metrics::sample_mesh_surface(reference, pp.reference_spacing, 20'000'000), keyframes, pp);
}

Result run(const Inputs& in, const Config& cfg, const Parallel& par, const Progress& progress) {
  validate(cfg);
  if (cfg.evaluate.projective == ProjectiveMode::On &&
      (!in.camera || !in.reference || in.keyframes.empty()))
    throw ParameterError(
        "evaluate.projective: true needs a camera (--camera), the keyframes and a reference");
  const auto t0 = Clock::now();
  const std::function<void(std::string_view, double)> tick = [&](std::string_view s, double f) {
    if (progress) progress(s, f);
  };
  Result r;
  in.map.validate();
  in.keyframes.validate();
  PointCloud cur = in.map;
  Trajectory kf = in.keyframes;
  r.labelled_outliers = filters::count_labelled(cur);

  align_phase(in, cfg, cur, kf, r, tick);
  const Trajectory& path = in.groundtruth ? *in.groundtruth : kf;
  const PointCloud raw = cur;
  // The robot and the OctoMap resolution, from the raw (aligned) map's spacing: the clearance
  // stages, the octrees and the planning figures share them.
  RobotContext robot;
  robot.path = &path;
  if (!raw.empty() && (cfg.octomap.enabled || uses_robot(cfg))) {
    LengthBase base(raw, par);
    const bool metric = in.groundtruth.has_value() || cfg.units == Units::Metres;
    r.robot_setup = setup_robot(cfg, raw, path, kf, metric, base, robot);
    octo::check_step(robot.robot, robot.resolution);
  }

  ChainState st{std::move(cur), kf, r, cfg, par, tick, {}, {}};
  const StageContext ctx{&kf, par, &robot};
  for (const Stage& stage : cfg.chain) {
    if (stage.role() == StageRole::Filter)
      filter_phase(st, stage, ctx);
    else
      upsample_phase(st, stage, ctx);
  }
  r.map = std::move(st.cur);

  r.keyframes = kf;
  evaluate_phase(in, cfg, raw, st.observed ? &*st.observed : nullptr, kf, path, robot, r, par,
                 tick);
  r.raw_map = raw;
  r.seconds = since(t0);
  return r;
}

}  // namespace slampost::pipeline
