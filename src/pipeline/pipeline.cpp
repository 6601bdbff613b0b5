// pipeline::run: alignment, the stage chain, evaluation and OctoMaps, in named phases; the summary.
#include "slampost/pipeline/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "phases.hpp"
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
  if (res.mesh) st.r.mesh = res.mesh;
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
  // A surface cut by the cameras' rays (the mesh stage) is where they ended, as observed as the
  // points: its samples (after the clearance) end occupied too, so that a hole no ray crossed,
  // which the cut closed, stays an obstacle whatever rays graze it.
  if (res.mesh && st.observed)
    st.observed->positions.insert(st.observed->positions.end(), st.cur.positions.begin(),
                                  st.cur.positions.end());
}

/// Whether a stage of the chain clears the robot's body.
bool uses_robot(const Config& cfg) {
  for (const Stage& s : cfg.chain)
    if (s.type == "trajectory-clearance" && s.flag("robot")) return true;
  return false;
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
