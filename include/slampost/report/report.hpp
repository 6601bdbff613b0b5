#pragma once
/// @file report.hpp
/// One self-contained HTML report of a `process` run (issue 18): before/after renders, the
/// error-coloured map (with a reference), the 2D grid (ground robots), the stage and metrics
/// tables, plots (F-score against tau, points per stage, plans) and an interactive 3D viewer.
///
/// Self-contained: the JavaScript it needs is embedded when slampost is built, from Debian's
/// packages (three.js r111 from libjs-three for the WebGL viewer with its OrbitControls, Chart.js
/// 3.9 from libjs-chart.js for the plots); the images are PNG data URIs, the clouds base64 data.
/// A Content-Security-Policy forbids every network request. Opened with `#selftest` appended to
/// its URL, the page writes what it saw (errors, blocked requests, the viewer's non-background
/// pixel share, the plots drawn, the images decoded) as JSON into `<pre id="selftest">`.
#include <cstddef>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/octomap/esdf.hpp"
#include "slampost/octomap/grid.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/render/render.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::report {

struct ReportParams {
  /// The viewer's clouds together hold at most this many points: each cloud keeps every k-th
  /// point (the same k for all), so its density is thinned evenly. Positions are quantised to
  /// 16 bits per axis over the cloud's box (5 m box: 0.08 mm steps).
  std::size_t max_viewer_points = 400'000;
  /// A mesh stage's surface in the viewer: at most this many of its triangles (in order; 14 bytes
  /// a triangle in the page), every vertex.
  std::size_t max_viewer_faces = 1'000'000;
  int render_width = 960, render_height = 720;  ///< each render, pixels
  Parallel parallel;
};

/// What a report shows; the clouds are in the final map's frame.
struct ProcessReportData {
  nlohmann::ordered_json summary;  ///< pipeline::summary_json (+ the CLI's inputs and outputs)
  std::optional<PointCloud> raw;   ///< the input map, aligned (absent: not shown)
  PointCloud final, removed;
  /// The surface of a mesh stage (pipeline::Result::mesh, mesh.ply): shown in the 3D viewer.
  std::optional<TriangleMesh> mesh;
  Trajectory trajectory;               ///< the flown path (ground truth, else keyframes)
  std::vector<double> final_accuracy;  ///< per final point, with a reference (else empty)
  std::optional<octo::OccupancyGrid> grid;
  std::optional<octo::Costmap> costmap;  ///< Nav2's inflated costmap (ground robots)
  /// The final ESDF's layer at the path's median height (esdf_slice).
  std::optional<octo::OccupancyGrid> esdf_layout;  ///< its size, resolution and origin only
  std::vector<float> esdf_values;                  ///< row-major, row 0 at the smallest v
  double esdf_height = 0.0, esdf_shown_max = 0.0;
  /// The final octree's layer of cells at the path's median height (report_slice).
  std::optional<octo::OccupancyGrid> slice;
  double slice_height = 0.0;
  /// The APE of every associated keyframe (fill_ape_series): seconds since the first pair's
  /// (pose indices when associated by index) and metres, in association order.
  std::vector<double> ape_time, ape_error;
  bool ape_by_index = false;
  UpAxis up = UpAxis::PosZ;        ///< the robot's up axis: the renders and viewer follow it
  std::vector<std::string> notes;  ///< what could not be shown, in words
};

/// The report's APE over time (evo_ape's plot): for each pair of `a`, |ref[a.ref[i]] -
/// est_aligned[a.est[i]]| (plain distances, the reference's units) at the estimate's stamp,
/// seconds since the first pair's (times a.est_stamp_scale), or at the pair's index when the
/// association is by index or the estimate has no stamps.
void fill_ape_series(const Trajectory& ref, const Trajectory& est_aligned,
                     const align::Association& a, ProcessReportData& d);

/// The final octree's layer of cells that holds the median height of `path` (along `up`), seen
/// from above as a grid: what an aerial robot meets at its usual height. Empty (width 0) when the
/// octree has no cell there.
octo::OccupancyGrid report_slice(const octo::OccupancyMap& map, const Trajectory& path, UpAxis up,
                                 double* height = nullptr);

/// The layer of `esdf` at the median height of `path` along `up`, in the ground plane's axes
/// (plane_axes), into d's esdf_layout / esdf_values / esdf_height; esdf_shown_max = the larger of
/// 10 cells and 2 x `radius`.
void esdf_slice(const octo::Esdf& esdf, const Trajectory& path, UpAxis up, double radius,
                ProcessReportData& d);

/// The data of a finished run (the raw map as `raw`, aligned; the path the planner used).
ProcessReportData report_data(const pipeline::Inputs& inputs, const pipeline::Result& result,
                              const nlohmann::ordered_json& summary);

/// The data from a `process` output folder: summary.json, map.ply, removed.ply, map.yaml (ground
/// robots); the input map, keyframes and ground truth named in the summary, aligned with the
/// summary's transform; the reference, when named, for the per-point accuracy. An input that is
/// gone is left out with a note. Throws InputError when the folder has no summary.json.
ProcessReportData report_data_from_dir(const std::filesystem::path& dir,
                                       const Parallel& parallel = {});

/// One of the report's map renders: its caption and its pixels.
struct Panel {
  std::string title;
  render::Image image;
};
/// The report's map renders in the page's order: the raw map with the removed points over it
/// (when `raw` is given), the final map by height from the top (removed points over it) and in
/// perspective, and by distance to the reference (with `final_accuracy`). Lengths on the bars are
/// in metres once the map is aligned, else in map units.
std::vector<Panel> process_report_renders(const ProcessReportData& data,
                                          const ReportParams& params = {});

/// The HTML page.
std::string process_report_html(const ProcessReportData& data, const ReportParams& params = {});

/// The sweep's page (Chart.js only): the study's table 1 layout (the best combination per stage
/// type and overall), every combination's mean over the datasets plotted as deviation % against
/// map points with the Pareto front (hover names the combination and its parameters), deviation
/// and F-score per dataset for the raw map and the best combination, and the computations the
/// sweep shared. `table` is the sweep's final table (every combination, as final_table gives);
/// `summary` is pipeline::summary_json's object. Throws InputError for a summary
/// without the sweep's sections.
std::string sweep_report_html(const std::vector<pipeline::Row>& table,
                              const nlohmann::ordered_json& summary);
/// Whether `dir` is a sweep's output folder (results.json and summary.json).
bool is_sweep_dir(const std::filesystem::path& dir);
/// sweep_report_html from a sweep's output folder.
std::string sweep_report_html_from_dir(const std::filesystem::path& dir);

/// Every file that `slampost report DIR` reads, for the output guard (io::check_outputs): a sweep
/// folder's results.json and summary.json; a process folder's summary.json, map.ply,
/// removed.ply, map.bt and every input its summary names (the map, trajectories, their times
/// files, the reference, the camera). A summary that cannot be read adds nothing (the report
/// fails on it later, with its own message).
std::vector<std::filesystem::path> report_inputs(const std::filesystem::path& dir);

}  // namespace slampost::report
