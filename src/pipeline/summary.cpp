// pipeline::summary_json and paths_json: a run's figures as JSON (summary.json, paths.json).
#include <cmath>
#include <nlohmann/json.hpp>

#include "slampost/pipeline/pipeline.hpp"

namespace slampost::pipeline {

namespace {

using json = nlohmann::ordered_json;

/// summary.json's "robot_setup": how the robot's lengths, up axis and scene were resolved.
json robot_setup_json(const RobotSetup& rs) {
  json s = {{"metric", rs.metric},
            {"metric_defaults", rs.metric_defaults},
            {"up_source", rs.up_source},
            {"notes", rs.notes}};
  if (!rs.scene.empty()) s["scene"] = rs.scene;
  if (rs.speed >= 0) s["median_speed"] = rs.speed;
  if (rs.up_source == "measured" || !rs.up.reason.empty()) {
    s["up_measured"] = {
        {"found", rs.up.found},
        {"direction", {rs.up.direction.x(), rs.up.direction.y(), rs.up.direction.z()}},
        {"angle_to_axis_deg", rs.up.angle_deg},
        {"source", rs.up.source}};
    if (!rs.up.reason.empty()) s["up_measured"]["reason"] = rs.up.reason;
  }
  if (!rs.camera_height_source.empty()) s["camera_height_source"] = rs.camera_height_source;
  if (rs.camera_height_source == "measured")
    s["ground_fit"] = {{"camera_height", rs.ground.camera_height},
                       {"candidates", rs.ground.candidates},
                       {"inliers", rs.ground.inliers},
                       {"radius", rs.ground.radius}};
  json src = json::object();
  for (const auto& [k, v] : rs.sources) src[k] = v;
  s["sources"] = src;
  return s;
}

/// summary.json's "alignment": the fit to the ground truth and the transform itself.
json alignment_json(const align::AlignResult& a) {
  json al = {{"method", std::string(align::to_string(a.alignment.method))},
             {"scale", a.alignment.scale},
             {"pairs", a.ape.pairs},
             {"ape_rmse", a.ape.rmse},
             {"ape_mean", a.ape.mean},
             {"ape_max", a.ape.max}};
  // The transform itself (estimate -> ground truth: scale * rotation * p + translation).
  const auto& R = a.alignment.rotation;
  al["rotation"] = {
      {R(0, 0), R(0, 1), R(0, 2)}, {R(1, 0), R(1, 1), R(1, 2)}, {R(2, 0), R(2, 1), R(2, 2)}};
  al["translation"] = {a.alignment.translation.x(), a.alignment.translation.y(),
                       a.alignment.translation.z()};
  if (a.alignment.method == align::Method::PerAxis)
    al["axis_scale"] = {a.alignment.axis_scale.x(), a.alignment.axis_scale.y(),
                        a.alignment.axis_scale.z()};
  return al;
}

/// summary.json's "stages": every stage's report.
json stages_json(const Result& r) {
  json stages = json::array();
  for (const auto& s : r.stages) {
    json p = json::object();
    for (const auto& [k, v] : s.parameters) p[k] = v;
    json js = {{"stage", s.name},
               {"input_points", s.input_points},
               {"output_points", s.output_points},
               {"removed", s.removed},
               {"seconds", s.seconds},
               {"parameters", p}};
    if (s.median_spacing > 0) js["median_spacing"] = s.median_spacing;
    if (!s.statistics.empty()) {
      json st = json::object();
      for (const auto& [k, v] : s.statistics) st[k] = v;
      js["statistics"] = st;
    }
    if (r.labelled_outliers) js["removed_labelled_outliers"] = s.removed_labelled_outliers;
    stages.push_back(js);
  }
  return stages;
}

/// A map's "planning": the robot, the flown body, the blocked positions, the cells against the
/// reference and the plans.
json planning_json(const MapFigures& f) {
  const auto& p = f.planning;
  json robot = {{"type", std::string(to_string(p.robot.type))},
                {"radius", p.robot.radius},
                {"up", std::string(to_string(p.robot.up))}};
  if (p.robot.type == RobotType::Ground)
    robot.update({{"height", p.robot.height},
                  {"camera_height", p.robot.camera_height},
                  {"step", p.robot.step}});
  json pj = {{"positions", p.positions},
             {"robot", robot},
             {"flown_body",
              {{"cells", f.flown_body_cells},
               {"set_free", f.flown_body.set_free},
               {"already_free", f.flown_body.already_free},
               {"occupied", f.flown_body.occupied}}},
             {"robot_radius", p.robot_radius},
             {"blocked_positions", p.blocked_positions},
             {"blocked_share", p.blocked_share},
             {"occupied_cells", p.occupied_cells}};
  if (p.precision >= 0) {
    pj["reference_cells"] = p.reference_cells;
    pj["precision"] = p.precision;
    pj["recall"] = p.recall;
    pj["iou"] = p.iou;
  }
  if (f.plans) {
    const auto& pr = *f.plans;
    json pl = {{"pairs", pr.plans.size()},
               {"found", pr.found},
               {"unknown", std::string(planning::to_string(pr.unknown))},
               {"mean_length_ratio", pr.mean_length_ratio},
               {"seconds", pr.seconds}};
    if (pr.colliding >= 0) pl["colliding_with_truth"] = pr.colliding;
    if (pr.closest_to_truth >= 0) pl["closest_to_truth"] = pr.closest_to_truth;
    double esdf_min = -1;
    for (const double d : f.plan_esdf_distance)
      if (d >= 0 && (esdf_min < 0 || d < esdf_min)) esdf_min = d;
    if (esdf_min >= 0) pl["min_esdf_distance"] = esdf_min;
    pj["plans"] = pl;
  }
  return pj;
}

/// summary.json's "raw" and "final": a map's figures.
json map_figures_json(const MapFigures& f, const Config& cfg) {
  json m;
  m["points"] = f.points;
  if (f.eval) {
    const auto& e = *f.eval;
    m["deviation_pct"] = e.deviation_pct;
    m["accuracy_mean"] = e.accuracy_mean;
    m["completeness_mean"] = e.completeness_mean;
    m["chamfer"] = e.chamfer;
    m["per_tau"] = e.per_tau;
    // The map's points that carry is_outlier = 1: an upsampled point inherits its source's
    // label, so the final map's count is no count of surviving outliers.
    if (e.has_labels) m["points_labelled_outlier"] = e.labelled_outliers;
  }
  if (f.projective) m["study_deviation"] = *f.projective;
  if (cfg.octomap.enabled) {
    const auto& o = f.octomap;
    m["octomap"] = {{"leaves", o.leaves},
                    {"occupied_leaves", o.occupied_leaves},
                    {"free_leaves", o.free_leaves},
                    {"occupied_volume", o.occupied_volume},
                    {"free_volume", o.free_volume},
                    {"unknown_volume", o.unknown_volume},
                    {"rays", o.rays},
                    {"rays_cast", o.rays_cast},
                    {"rays_from_lists", o.origin_from_list},
                    {"scans", o.scans},
                    {"cells_kept_occupied", o.cells_kept_occupied}};
    m["planning"] = planning_json(f);
  }
  return m;
}

}  // namespace

nlohmann::ordered_json summary_json(const Result& r, const Config& cfg) {
  json j;
  j["config"] = cfg.source;
  // The world's up axis (the robot's, as resolved: given, measured or the default).
  j["up"] = std::string(
      to_string(r.robot_setup.up_source == "measured" ? r.robot_setup.up.axis : cfg.robot.up));
  j["units"] = r.robot_setup.metric ? "m" : "map units";
  j["robot_setup"] = robot_setup_json(r.robot_setup);
  if (r.alignment) j["alignment"] = alignment_json(*r.alignment);
  j["stages"] = stages_json(r);
  j["warnings"] = r.warnings;
  j["raw"] = map_figures_json(r.raw, cfg);
  j["final"] = map_figures_json(r.final, cfg);
  if (r.grid) {
    const auto& g = *r.grid;
    j["final"]["grid"] = {{"width", g.width},
                          {"height", g.height},
                          {"resolution", g.resolution},
                          {"origin", {g.origin_u, g.origin_v}},
                          {"band", {r.grid_params.band_min, r.grid_params.band_max}},
                          {"up", std::string(to_string(g.up))},
                          {"inflation", r.grid_params.inflation},
                          {"occupied", g.occupied},
                          {"free", g.free},
                          {"unknown", g.unknown},
                          {"inflated", g.inflated}};
  }
  if (r.esdf)
    j["final"]["esdf"] = {{"size", {r.esdf->nx, r.esdf->ny, r.esdf->nz}},
                          {"resolution", r.esdf->resolution},
                          {"origin", {r.esdf->origin.x(), r.esdf->origin.y(), r.esdf->origin.z()}},
                          {"occupied", r.esdf->occupied}};
  if (r.costmap) {
    const auto& c = *r.costmap;
    j["final"]["costmap"] = {{"width", c.width},
                             {"height", c.height},
                             {"resolution", c.resolution},
                             {"origin", {c.origin_u, c.origin_v}},
                             {"inscribed_radius", c.params.inscribed_radius},
                             {"inflation_radius", c.params.inflation_radius},
                             {"cost_scaling_factor", c.params.cost_scaling_factor},
                             {"lethal", c.lethal},
                             {"inscribed", c.inscribed},
                             {"inflated", c.inflated},
                             {"free", c.free}};
  }
  if (r.labelled_outliers) {
    std::size_t removed = 0;
    for (const auto& s : r.stages) removed += s.removed_labelled_outliers;
    j["labelled_outliers"] = {
        {"input", r.labelled_outliers},
        {"removed", removed},
        {"recall", static_cast<double>(removed) / static_cast<double>(r.labelled_outliers)}};
  }
  j["seconds"] = r.seconds;
  return j;
}

nlohmann::ordered_json paths_json(const Result& r) {
  using json = nlohmann::ordered_json;
  auto one = [](const planning::PlanReport& rep, const std::vector<double>& esdf) {
    json plans = json::array();
    for (std::size_t i = 0; i < rep.plans.size(); ++i) {
      const planning::Plan& p = rep.plans[i];
      json w = json::array();
      for (const auto& q : p.waypoints) w.push_back({q.x(), q.y(), q.z()});
      json jp = {{"start", p.pair.start},
                 {"goal", p.pair.goal},
                 {"flown_length", p.pair.flown_length},
                 {"status", p.status},
                 {"found", p.found},
                 {"length", p.length},
                 {"iterations", p.iterations},
                 {"seconds", p.seconds}};
      if (p.collides_truth >= 0) {
        jp["collides_with_truth"] = p.collides_truth == 1;
        // +inf (no reference point in reach) is left out: JSON has no infinity.
        if (std::isfinite(p.truth_clearance)) jp["truth_clearance"] = p.truth_clearance;
      }
      if (i < esdf.size() && esdf[i] >= 0) jp["esdf_distance"] = esdf[i];
      jp["waypoints"] = w;
      plans.push_back(jp);
    }
    return json{{"unknown", std::string(planning::to_string(rep.unknown))}, {"plans", plans}};
  };
  json j = json::object();
  if (r.raw.plans) j["raw"] = one(*r.raw.plans, r.raw.plan_esdf_distance);
  if (r.final.plans) j["final"] = one(*r.final.plans, r.final.plan_esdf_distance);
  return j;
}

}  // namespace slampost::pipeline
