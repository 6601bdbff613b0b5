// The simulator's outputs: scenario.json (every parameter and figure of a run) and the files
// of `slampost simulate`.
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "sim_detail.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/sim/simulator.hpp"

namespace slampost::sim {

using namespace detail;

PointCloud map_with_observer_lists(const SimResult& r) {
  PointCloud c = r.map;
  IndexList l{"keyframes", r.observer_offsets, r.observers};
  if (l.offsets.empty()) l.offsets.assign(c.size() + 1, 0);
  c.lists.push_back(std::move(l));
  c.validate();
  return c;
}

namespace {

using json = nlohmann::ordered_json;

json v3(const V3& v) {
  return json::array({v.x(), v.y(), v.z()});
}

/// scenario.json's "scene": the scene, and for a scan scene how its lengths and normals were
/// resolved.
json scene_json(const SimResult& r) {
  const SimParams& p = r.params;
  json sc = {
      {"name", r.scene.name},
      {"file", p.scene_file.string()},
      {"kind", p.scene_file.empty() ? std::string(to_string(p.scene)) : std::string("external")},
      {"triangles", r.scene.mesh.triangles.size()},
      {"cloud_points", r.scene.cloud.size()},
      {"visibility",
       r.scene.is_cloud() ? "z-buffer of the dense cloud (4x4 px cells)" : "BVH ray casting"}};
  if (p.obstacles) sc["obstacles"] = true;  // absent: none (SimParams::obstacles)
  if (!p.scene_file.empty()) {  // a scan scene: how its lengths and normals were resolved
    sc["diagonal"] = scene_diagonal(r.scene);
    sc["scale_to_scene"] = p.scale_to_scene;
    sc["length_scale"] = p.length_scale;
    sc["reference_diagonal"] = kScanReferenceDiagonal;
    sc["normals"] = r.scene.is_cloud() ? r.scene.normals_source : std::string("mesh");
    sc["path"] = p.trajectory_file.empty() ? std::string(to_string(p.path)) : "file";
    sc["min_map_points"] = p.min_map_points;
  }
  return sc;
}

/// scenario.json's "transform": the similarity of the map frame.
json transform_json(const SimResult& r) {
  const SimParams& p = r.params;
  Eigen::Matrix3d Rm = r.transform.rotation;
  json rot = json::array();
  for (int i = 0; i < 3; ++i) rot.push_back(json::array({Rm(i, 0), Rm(i, 1), Rm(i, 2)}));
  const Quat q(Rm);
  return {{"convention", "map = scale * rotation * world + translation (before drift)"},
          {"scale", r.transform.scale},
          {"rotation", rot},
          {"quaternion_xyzw", json::array({q.x(), q.y(), q.z(), q.w()})},
          {"translation", v3(r.transform.translation)},
          {"random_pose", p.random_pose},
          {"scale_range", json::array({p.scale_min, p.scale_max})},
          {"translation_range", p.translation_range}};
}

/// scenario.json's "stats": the figures of the run.
json stats_json(const SimResult& r) {
  const SimParams& p = r.params;
  const SimStats& s = r.stats;
  json st = {{"frames", s.frames},
             {"keyframes", s.keyframes},
             {"candidates", s.candidates},
             {"candidate_density_used", s.candidate_density},
             {"detections", s.detections},
             {"points", s.points},
             {"outliers", s.outliers},
             {"gross_outliers", s.gross_outliers},
             {"outlier_share", s.outlier_share},
             {"mean_observations", s.mean_observations},
             {"median_spacing", s.median_spacing},
             {"median_spacing_metric", s.median_spacing_metric},
             {"extent", v3(s.extent)},
             {"extent_metric", v3(s.extent_metric)},
             {"path_length", s.path_length},
             {"reference_points", s.reference_points},
             {"reference_points_full", s.reference_points_full}};
  if (!p.scene_file.empty()) {
    st["in_view"] = s.in_view;
    st["observed"] = s.observed;
    st["triangulated"] = s.triangulated;
  }
  return st;
}

}  // namespace

std::string scenario_json(const SimResult& r) {
  const SimParams& p = r.params;
  json j;
  j["generator"] = "slampost simulate";
  j["preset"] = p.preset;
  j["seed"] = p.seed;
  j["segment"] = p.segment;
  j["segment_seed"] = segment_seed(p.seed, p.segment);
  j["scene"] = scene_json(r);
  j["trajectory"] = {
      {"file", p.trajectory_file.string()},
      {"source", p.trajectory_file.empty()
                     ? (p.scene_file.empty() ? "built-in path" : "path through the scene file")
                     : "file"},
      {"frame_rate", p.frame_rate},
      {"duration", p.duration}};
  j["camera"] = {{"width", p.camera.width},  {"height", p.camera.height}, {"fx", p.camera.fx},
                 {"fy", p.camera.fy},        {"cx", p.camera.cx},         {"cy", p.camera.cy},
                 {"min_depth", p.min_depth}, {"max_depth", p.max_depth}};
  j["keyframes"] = {{"translation", p.keyframe_translation},
                    {"rotation", p.keyframe_rotation},
                    {"count", p.keyframes}};
  j["features"] = {{"per_keyframe", p.features},
                   {"grid_cols", p.grid_cols},
                   {"grid_rows", p.grid_rows},
                   {"match_rate", p.match_rate},
                   {"candidate_density", p.candidate_density},
                   {"edge_density", p.edge_density},
                   {"edge_weight", p.edge_weight},
                   {"score_jitter", p.score_jitter},
                   {"min_candidates", p.min_candidates},
                   {"min_observations", p.min_observations}};
  j["triangulation"] = {{"sensor", to_string(p.sensor)},
                        {"baseline", p.baseline},
                        {"pixel_sigma", p.pixel_sigma},
                        {"disparity_sigma", p.disparity_sigma},
                        {"min_parallax_deg", p.min_parallax}};
  j["outliers"] = {{"rate", p.outlier_rate},
                   {"depth_scale", p.outlier_depth_scale},
                   {"dof", p.outlier_dof},
                   {"gross_rate", p.gross_outlier_rate},
                   {"gross_distance", p.gross_distance}};
  j["drift"] = {{"translation", p.drift_translation},
                {"rotation", p.drift_rotation},
                {"frame_noise", p.frame_noise}};
  j["transform"] = transform_json(r);
  j["reference"] = {
      {"spacing", p.reference_spacing},
      {"reference.ply", "samples visible from at least one keyframe (world frame, metres)"},
      {"reference_full.ply", "all samples of the scene surface"}};
  j["stats"] = stats_json(r);
  j["files"] = {
      {"map.ply",
       "map frame; is_outlier (uchar), observations (int), first_keyframe (int, row of "
       "keyframes.txt)"},
      {"keyframes.txt", "keyframe poses, map frame, TUM"},
      {"estimated_trajectory.txt", "every frame, map frame, TUM (keyframes without jitter)"},
      {"groundtruth_trajectory.txt", "every frame, world frame, metres, TUM"},
      {"scene.ply", "the scene mesh (or cloud), world frame"}};
  return j.dump(2) + "\n";
}

std::vector<std::string> sim_output_names() {
  return {"map.ply",
          "keyframes.txt",
          "estimated_trajectory.txt",
          "groundtruth_trajectory.txt",
          "reference.ply",
          "reference_full.ply",
          "scene.ply",
          "scenario.json"};
}

std::vector<std::filesystem::path> write_sim_outputs(
    const std::filesystem::path& dir, const SimResult& r,
    const std::vector<std::filesystem::path>& inputs, const Parallel& parallel,
    bool observer_lists) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw InputError(dir.string() + ": cannot create folder: " + ec.message());
  io::WriteOptions wo;
  wo.inputs = inputs;
  wo.parallel = parallel;
  if (!r.params.scene_file.empty()) wo.inputs.push_back(r.params.scene_file);
  if (!r.params.trajectory_file.empty()) wo.inputs.push_back(r.params.trajectory_file);
  std::vector<std::filesystem::path> out;
  auto path = [&](const char* n) {
    out.push_back(dir / n);
    return out.back();
  };
  io::write_cloud(path("map.ply"), observer_lists ? map_with_observer_lists(r) : r.map, wo);
  io::write_trajectory(path("keyframes.txt"), r.keyframes, io::TrajectoryFormat::Tum, wo.inputs);
  io::write_trajectory(path("estimated_trajectory.txt"), r.estimated, io::TrajectoryFormat::Tum,
                       wo.inputs);
  io::write_trajectory(path("groundtruth_trajectory.txt"), r.groundtruth, io::TrajectoryFormat::Tum,
                       wo.inputs);
  io::write_cloud(path("reference.ply"), r.reference, wo);
  io::write_cloud(path("reference_full.ply"), r.reference_full, wo);
  if (r.scene.is_cloud())
    io::write_cloud(path("scene.ply"), r.scene.cloud, wo);
  else
    io::write_mesh(path("scene.ply"), r.scene.mesh, wo);
  const auto sj = path("scenario.json");
  io::ensure_not_input(sj, wo.inputs);
  io::write_file_atomic(sj, scenario_json(r));
  return out;
}

}  // namespace slampost::sim
