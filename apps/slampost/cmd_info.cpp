// slampost info: describe a cloud, mesh, trajectory, OctoMap file or sparse model (argument
// handling and printing only).
#include <cstdio>

#include "cli_common.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::cli {

namespace {

struct InfoArgs {
  std::string file, as = "auto", times, format = "auto";
  bool no_spacing = false;
};

int info_trajectory(const Globals& g, const InfoArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  json j;
  j["file"] = a.file;
  io::TrajectoryReadOptions o;
  o.format = io::trajectory_format_from_string(a.format);
  o.kitti_times = a.times;
  const io::TrajectoryData d = io::read_trajectory(a.file, o);
  print_notes(g, a.file, d.report.notes);
  const Trajectory& t = d.trajectory;
  j["kind"] = "trajectory";
  j["format"] = d.report.format;
  j["poses"] = t.size();
  j["poses_in_file"] = d.report.poses_in_file;
  j["dropped_non_finite"] = d.report.dropped_non_finite;
  j["has_stamps"] = t.has_stamps();
  if (t.has_stamps()) {
    j["first_stamp"] = t.stamps.front();
    j["last_stamp"] = t.stamps.back();
    j["duration"] = t.stamps.back() - t.stamps.front();
  }
  j["path_length"] = t.path_length();
  j["notes"] = d.report.notes;
  j["seconds"] = {{"load", since(t0)}};
  char buf[256];
  const std::string dropped = d.report.dropped_non_finite
                                  ? " (" + std::to_string(d.report.poses_in_file) + " in file, " +
                                        std::to_string(d.report.dropped_non_finite) +
                                        " non-finite dropped)"
                                  : std::string();
  std::snprintf(buf, sizeof buf, "%s: %s trajectory, %zu poses%s, path length %.3f%s\n",
                a.file.c_str(), d.report.format.c_str(), t.size(), dropped.c_str(), t.path_length(),
                t.has_stamps() ? "" : ", no timestamps");
  emit(g, j, buf);
  return 0;
}

int info_cloud(const Globals& g, const InfoArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  json j;
  j["file"] = a.file;
  const io::MeshData d =
      io::read_mesh(a.file, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}});
  print_notes(g, a.file, d.report.notes);
  const double t_load = since(t0);
  const PointCloud& c = d.mesh.vertices;
  j["kind"] = d.mesh.triangles.empty() ? "cloud" : "mesh";
  j["points"] = c.size();
  const json rj = report_json(d.report);
  for (auto it = rj.begin(); it != rj.end(); ++it) j[it.key()] = it.value();
  json attrs = json::array();
  for (const auto& at : c.attributes)
    attrs.push_back({{"name", at.name}, {"type", std::string(to_string(at.type))}});
  j["has_colors"] = c.has_colors();
  j["has_normals"] = c.has_normals();
  j["attributes"] = attrs;
  json lists = json::array();
  for (const auto& l : c.lists) lists.push_back({{"name", l.name}, {"entries", l.values.size()}});
  j["lists"] = lists;
  const BoundingBox bb = bounding_box(c);
  j["bbox"] = {{"min", vec3(bb.min)},
               {"max", vec3(bb.max)},
               {"extent", vec3(bb.extent())},
               {"diagonal", bb.diagonal()}};
  double t_sp = 0;
  search::SpacingStats s;
  if (!a.no_spacing) {
    const auto t1 = std::chrono::steady_clock::now();
    s = search::compute_spacing(c, Parallel{g.threads});
    t_sp = since(t1);
    j["spacing"] = {{"mean", s.mean},
                    {"median", s.median},
                    {"min", s.min},
                    {"max", s.max},
                    {"exact_duplicates", s.zero_distance}};
  }
  j["seconds"] = {{"load", t_load}, {"spacing", t_sp}};
  char buf[512];
  std::snprintf(
      buf, sizeof buf,
      "%s: %s %s (%s), %zu points (%llu in file, %llu non-finite dropped)%s\n"
      "  bbox [%.6g %.6g %.6g] .. [%.6g %.6g %.6g], diagonal %.6g\n",
      a.file.c_str(), d.report.format.c_str(), d.mesh.triangles.empty() ? "cloud" : "mesh",
      d.report.encoding.c_str(), c.size(), static_cast<unsigned long long>(d.report.points_in_file),
      static_cast<unsigned long long>(d.report.dropped_non_finite),
      d.report.faces ? (", " + std::to_string(d.report.faces) + " triangles").c_str() : "",
      bb.min.x(), bb.min.y(), bb.min.z(), bb.max.x(), bb.max.y(), bb.max.z(), bb.diagonal());
  std::string human = buf;
  for (const auto& l : c.lists)
    human +=
        "  list '" + l.name + "': " + std::to_string(l.values.size()) + " entries (" +
        (c.size()
             ? std::to_string(static_cast<double>(l.values.size()) / static_cast<double>(c.size()))
                   .substr(0, 4)
             : std::string("0")) +
        " per point)\n";
  if (!a.no_spacing) {
    std::snprintf(buf, sizeof buf, "  spacing: median %.6g, mean %.6g, max %.6g\n", s.median,
                  s.mean, s.max);
    human += buf;
  }
  emit(g, j, human);
  return 0;
}

int info_model(const Globals& g, const InfoArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const io::SparseModel m = io::read_sparse_model(a.file);
  print_notes(g, a.file, m.report.notes);
  const io::ModelStats s = io::model_stats(m);
  json j;
  j["file"] = a.file;
  j["kind"] = "model";
  j["format"] = std::string(io::to_string(m.format));
  json cams = json::array();
  for (const auto& c : m.cameras)
    cams.push_back({{"id", c.id},
                    {"name", c.name},
                    {"model", c.model},
                    {"width", c.width},
                    {"height", c.height},
                    {"params", c.params}});
  j["cameras"] = cams;
  j["keyframes"] = s.keyframes;
  j["keyframes_have_stamps"] = m.keyframes.has_stamps();
  j["keyframe_path_length"] = m.keyframes.path_length();
  j["points"] = s.points;
  j["points_in_file"] = m.report.points_in_file;
  j["dropped_non_finite"] = m.report.dropped_non_finite;
  j["observations"] = {{"total", s.observations},
                       {"mean_per_point", s.mean_track},
                       {"median_per_point", s.median_track},
                       {"min_per_point", s.min_track},
                       {"max_per_point", s.max_track},
                       {"points_observed_2_plus", s.points_2plus},
                       {"points_observed_3_plus", s.points_3plus},
                       {"mean_points_per_keyframe", s.mean_points_per_keyframe}};
  if (s.mean_error >= 0) j["mean_reprojection_error_px"] = s.mean_error;
  const BoundingBox bb = bounding_box(m.points);
  j["bbox"] = {{"min", vec3(bb.min)}, {"max", vec3(bb.max)}, {"diagonal", bb.diagonal()}};
  j["notes"] = m.report.notes;
  j["seconds"] = {{"load", since(t0)}};
  char buf[768];
  std::snprintf(buf, sizeof buf,
                "%s: %s model, %zu cameras, %zu keyframes (%s), %zu points (%llu in file)\n"
                "  observations: %zu, per point mean %.3g, median %.3g, min %zu, max %zu; "
                "observed by >= 2 keyframes %zu, >= 3 %zu; points per keyframe %.4g\n"
                "  bbox [%.6g %.6g %.6g] .. [%.6g %.6g %.6g], diagonal %.6g\n",
                a.file.c_str(), std::string(io::to_string(m.format)).c_str(), s.cameras,
                s.keyframes, m.keyframes.has_stamps() ? "stamped" : "no stamps", s.points,
                static_cast<unsigned long long>(m.report.points_in_file), s.observations,
                s.mean_track, s.median_track, s.min_track, s.max_track, s.points_2plus,
                s.points_3plus, s.mean_points_per_keyframe, bb.min.x(), bb.min.y(), bb.min.z(),
                bb.max.x(), bb.max.y(), bb.max.z(), bb.diagonal());
  std::string human = buf;
  for (const auto& c : m.cameras) {
    human += "  camera " + c.name + ": " + c.model + " " + std::to_string(c.width) + "x" +
             std::to_string(c.height);
    for (const double v : c.params) {
      std::snprintf(buf, sizeof buf, " %.6g", v);
      human += buf;
    }
    human += "\n";
  }
  if (s.mean_error >= 0) {
    std::snprintf(buf, sizeof buf, "  mean reprojection error %.4g px\n", s.mean_error);
    human += buf;
  }
  emit(g, j, human);
  return 0;
}

int info_octree(const Globals& g, const InfoArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const octo::OccupancyMap map = [&] {
    const QuietStderr quiet;  // liboctomap reports on its own streams
    return octo::OccupancyMap::read(a.file);
  }();
  const octo::OccupancyStats s = map.stats();
  json j;
  j["file"] = a.file;
  j["kind"] = "octree";
  j["resolution"] = map.resolution();
  j["leaves"] = s.leaves;
  j["occupied_leaves"] = s.occupied_leaves;
  j["free_leaves"] = s.free_leaves;
  j["tree_nodes"] = s.tree_nodes;
  j["occupied_volume"] = s.occupied_volume;
  j["free_volume"] = s.free_volume;
  j["unknown_volume"] = s.unknown_volume;
  j["bbox"] = {{"min", {s.bbox_min[0], s.bbox_min[1], s.bbox_min[2]}},
               {"max", {s.bbox_max[0], s.bbox_max[1], s.bbox_max[2]}}};
  j["memory_bytes"] = s.memory_bytes;
  j["seconds"] = {{"load", since(t0)}};
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "%s: OctoMap octree, resolution %.6g, %zu leaves (%zu occupied, %zu free)\n"
                "  known cells' bbox [%.6g %.6g %.6g] .. [%.6g %.6g %.6g]\n"
                "  volume: occupied %.6g, free %.6g, unknown in the bbox %.6g\n",
                a.file.c_str(), map.resolution(), s.leaves, s.occupied_leaves, s.free_leaves,
                s.bbox_min[0], s.bbox_min[1], s.bbox_min[2], s.bbox_max[0], s.bbox_max[1],
                s.bbox_max[2], s.occupied_volume, s.free_volume, s.unknown_volume);
  emit(g, j, buf);
  return 0;
}

}  // namespace

Command add_info_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<InfoArgs>();
  CLI::App* c =
      app.add_subcommand("info", "Describe a point cloud, mesh, trajectory or OctoMap file");
  c->add_option("FILE", a->file,
                "Input file (.ply .pcd .xyz .txt .csv .off, a trajectory, an OctoMap .bt/.ot, a "
                "COLMAP model folder or a stella_vslam map database .msg)")
      ->required();
  c->add_option("--as", a->as,
                "Read as: auto (an octree by its first line, a sparse model by its files or "
                "first byte, a trajectory when the rows are poses), cloud, mesh, trajectory, "
                "octree or model")
      ->check(CLI::IsMember({"auto", "cloud", "mesh", "trajectory", "octree", "model"}));
  c->add_option("--format", a->format, "Trajectory format: auto, tum, kitti, euroc")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--times", a->times, "KITTI times file (one time in seconds per pose)");
  c->add_flag("--no-spacing", a->no_spacing, "Skip the nearest-neighbour spacing statistics");
  c->footer(
      "Examples:\n  slampost info map.ply --json\n  slampost info traj.txt --as trajectory "
      "--format tum");
  add_globals(c, g);
  return {
      c, [a, &g] {
        if (a->as == "octree" || (a->as == "auto" && octo::OccupancyMap::is_octree_file(a->file)))
          return info_octree(g, *a);
        if (a->as == "model" || (a->as == "auto" && io::is_sparse_model(a->file)))
          return info_model(g, *a);
        const bool traj =
            a->as == "trajectory" || (a->as == "auto" && io::is_trajectory_file(a->file));
        return traj ? info_trajectory(g, *a) : info_cloud(g, *a);
      }};
}

}  // namespace slampost::cli
