#pragma once
/// @file pipeline.hpp
/// The main job: load -> (align to ground truth) -> outlier filters in order -> upsampling ->
/// (evaluate against a reference) -> OctoMap. Built from a Config (YAML or code); the same
/// object serves the CLI (`slampost process`), the sweep and bindings. docs/PIPELINE.md has the
/// YAML schema.
#include <functional>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/align/align.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/robot_estimate.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/metrics/projective.hpp"
#include "slampost/octomap/esdf.hpp"
#include "slampost/octomap/grid.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/planning/planner.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::pipeline {

struct AlignStage {
  align::Method method = align::Method::Sim3;
  double t_max_diff = 0.01;
  double t_offset = 0.0;
};

/// Whether the study's projective deviation (metrics/projective.hpp) is measured: Auto when a
/// camera, keyframes and a reference are all known; On: an error when one is missing; Off.
enum class ProjectiveMode { Auto, On, Off };

struct EvaluateStage {
  std::vector<double> taus = {0.05};  ///< units of the reference (metres after alignment)
  metrics::Crop crop = metrics::Crop::MapBox;
  double crop_margin = 0.1;
  ProjectiveMode projective = ProjectiveMode::Auto;
  double depth_tolerance = 0.05;  ///< metrics::ProjectiveParams::depth_tolerance
  metrics::PixelMatch pixel_match = metrics::PixelMatch::Nearest;  ///< ProjectiveParams::match
};

struct OctomapStage {
  bool enabled = true;
  search::Length resolution{2.0, true};  ///< Nx: of the raw (aligned) input map's spacing
                                         ///< (as the robot's lengths): raw and final share it
  bool rays = true;
  /// Every cell holding an observed point ends occupied (OccupancyParams; for the final map the
  /// points the first upsampler started from, and the samples of a mesh stage's surface).
  bool points_occupied = true;
  double max_range = -1.0;
  double prob_hit = 0.7, prob_miss = 0.4;  ///< liboctomap's sensor model (defaults as liboctomap)
  /// One ray per distinct cell of each keyframe's points (OccupancyParams::discretize).
  bool discretize = true;
  /// The robot's body along the flown path (the ground truth, else the keyframes) is known free
  /// space (octo::flown_body_cells, OccupancyMap::mark_known_free): its unknown cells are set
  /// free in both octrees, before the figures, the grid and the planner see them. Occupied cells
  /// inside it (observed points where the robot was) stay and are counted
  /// (MapFigures::flown_body).
  bool flown_free = true;
  /// The final octree's 3D distance field (octo::compute_esdf; esdf.bin) and each plan's
  /// smallest distance in its map's field (MapFigures::plan_esdf_distance).
  bool esdf = true;
  bool resolution_given = false;  ///< set by the YAML / --resolution (metric defaults, below)
};

/// The robot that plans in the map (RobotModel before its lengths are resolved). Every
/// relative length ("Nx") is a multiple of one base, the raw (aligned) map's median spacing,
/// as octomap.resolution is; absolute lengths are map units (metres once aligned).
struct RobotStage {
  RobotType type = RobotType::Aerial;
  search::Length radius{3.0, true};
  search::Length height{0.0, false};         ///< ground: the body's top above the ground
  search::Length camera_height{0.0, false};  ///< ground: the camera above the ground
  search::Length step{4.0, true};  ///< ground: driven over (2 cells at the default resolution)
  UpAxis up = UpAxis::PosZ;
  /// Ground robots: also the 2D grid (Result::grid, map.pgm + map.yaml) over the body's band
  /// above the median ground under the path, occupied cells grown by the radius when inflate.
  bool grid = true;
  bool inflate = false;
  /// Ground robots: also Nav2's inflated costmap (costmap.pgm + costmap.yaml, map_server scale
  /// mode; octo::inflate_costmap) over the grid. Lengths as above; 0 = the default:
  /// inflation_radius 2 x radius, cost_scaling_factor 3 / radius (Nav2's 10 for a 0.3 m robot).
  bool costmap = true;
  search::Length inflation_radius{0.0, false};
  double cost_scaling_factor = 0.0;
  /// Which of the above were given (YAML keys or flags): the metric defaults
  /// (PLANNING.md, "Defaults from the map") fill in only what was not.
  bool type_given = false, radius_given = false, step_given = false, up_given = false;
};

/// The map's units: Auto (metres when aligned to a ground truth, else map units) or Metres (the
/// map is metric without a ground truth: `units: m`, `--units m`).
enum class Units { Auto, Metres };

/// The planner's check (planning/planner.hpp): `pairs` start/goal pairs on the flown path (the
/// ground truth when given, else the keyframes), planned by OMPL's RRTConnect in the raw and in
/// the final map (3D over the octree for aerial robots, 2D over the grid of the body's band for
/// ground robots), each plan checked against the reference when one is given. Needs the octree.
struct PlannerStage {
  bool enabled = true;
  std::size_t pairs = 10;  ///< 0: no planner check
  std::uint64_t seed = 1;
  planning::UnknownSpace unknown = planning::UnknownSpace::Free;
  std::size_t max_iterations = 5000;  ///< RRTConnect iterations per plan
  double min_separation = 0.2;        ///< start and goal apart along the path, share of its length
  /// The planning box: the path's box widened on each axis by this share of its extent there,
  /// plus the robot's radius and two octree cells.
  double margin = 0.25;
  /// Octree cells added to the robot's radius while planning, as Nav2's footprint padding: the
  /// map places an obstacle only to within its cell. The clearance rule (trajectory-clearance
  /// with robot) clears the padded body along the flown path, so its starts and goals stay free;
  /// the false-obstacle figure and the truth's check keep the robot's own radius. >= 0.
  double padding = 0.5;
};

struct Config {
  AlignStage align;
  /// The stages (stage.hpp), run in order: filters keep a subset of their input, upsamplers make
  /// a new cloud. A trajectory-clearance stage with after_upsampling is applied again, with the
  /// same resolved clearance, after every later upsampler.
  std::vector<Stage> chain;
  EvaluateStage evaluate;
  OctomapStage octomap;
  RobotStage robot;
  PlannerStage planner;
  Units units = Units::Auto;
  bool write_stages = false;  ///< keep every stage's cloud in the result
  std::string source = "defaults";
};

/// The study's best combination with scale-aware parameters: statistical filter (k 50, h 1.8),
/// a radius filter (6x, 2 neighbours) for isolated false matches, a trajectory clearance
/// (6.5x, before and after upsampling; skipped without keyframes), then voxel-grid dilation
/// (R 8x, voxel 1x, 3 iterations).
Config default_config();

/// Every stage (as pipeline::validate(Stage)) and every section of the configuration; throws a
/// ParameterError naming where the bad value came from. `run` calls it first; so can a front
/// end after changing a parsed configuration.
void validate(const Config& config);

/// Removes every stage of `role` from the chain (`process --no-filters`, `--no-upsample`).
void remove_stages(Config& config, StageRole role);

/// Replaces the chain's upsamplers by one stage of type `type` (appended when the chain has
/// none); the parameters both types have keep their values. `type` "off" removes them.
void replace_upsampler(Config& config, std::string_view type);

/// Parses and validates a YAML configuration. Every problem (unknown section, stage or key, a
/// value of the wrong type or out of range) is a ParameterError naming `source:line:column`
/// and the allowed values, before any work starts. Sections left out keep their defaults; a
/// `chain:` list replaces the default chain. The older form, a `filters:` list and an
/// `upsample:` section, is refused: the message gives the chain the file meant (its upsample:
/// kept what it left out of the default upsampler; docs/PIPELINE.md).
Config parse_config(std::string_view yaml, std::string_view source);
Config read_config(const std::filesystem::path& path);

/// A pinhole camera from a YAML or JSON file: the keys width, height, fx, fy, cx, cy at the top
/// or under `camera:` (as in the simulator's scenario.json), or ORB-SLAM's settings keys
/// (Camera.fx ... Camera.width, or Camera1.fx ... with ORB-SLAM3; a first line "%YAML:1.0" is
/// skipped). InputError (bad input, exit 1) naming file:line:column for a missing key or a bad
/// value.
PinholeCamera parse_camera(std::string_view text, std::string_view source);
PinholeCamera read_camera(const std::filesystem::path& path);

struct Inputs {
  PointCloud map;                         ///< in the estimate's frame
  Trajectory keyframes;                   ///< in the map's frame (may be empty)
  std::optional<Trajectory> groundtruth;  ///< metric; the map is aligned to it when given
  std::optional<TriangleMesh> reference;  ///< dense surface (cloud or mesh) in the GT frame
  /// The keyframes' camera: with keyframes and a reference, the study's projective deviation.
  std::optional<PinholeCamera> camera;
};

struct StageReport {
  std::string name;
  std::size_t input_points = 0, output_points = 0, removed = 0;
  double seconds = 0.0;
  double median_spacing = 0.0;  ///< of the stage's input, when a length was relative
  std::vector<std::pair<std::string, double>> parameters;  ///< resolved values
  /// What the stage measured (StageResult::statistics: e.g. edge_trimmed, free_space_removed).
  std::vector<std::pair<std::string, double>> statistics;
  std::size_t removed_labelled_outliers = 0;  ///< when the map has is_outlier
};

struct MapFigures {
  std::size_t points = 0;
  std::optional<metrics::EvalResult> eval;  ///< with a reference
  /// With a reference, keyframes and a camera (EvaluateStage::projective); its deviation % is
  /// normalised by eval's reference diagonal, as eval's deviation %.
  std::optional<metrics::ProjectiveResult> projective;
  octo::OccupancyStats octomap;
  octo::PlanningFigures planning;
  std::optional<planning::PlanReport> plans;  ///< the planner's check (PlannerStage)
  /// The flown body's cells (OctomapStage::flown_free): set free, already free, occupied.
  octo::OccupancyMap::KnownFree flown_body;
  std::size_t flown_body_cells = 0;
  /// Per plan of `plans` (in order): the smallest distance of the plan, sampled every half
  /// cell, in this map's ESDF (the distance of the cell holding the sample); -1 for a plan not
  /// found. Empty without the ESDF.
  std::vector<double> plan_esdf_distance;
};

/// How the robot was set up (PLANNING.md, "Defaults from the map"): what was measured and which
/// defaults applied, in map units.
struct RobotSetup {
  bool metric = false;                ///< lengths in metres (aligned to a ground truth, or units m)
  bool metric_defaults = false;       ///< metric and the robot's kind named: lengths in metres
  std::string scene;                  ///< metric defaults: "road" (a vehicle) or "indoor"
  double speed = -1.0;                ///< the path's median speed (units / s); -1 without stamps
  std::string up_source = "default";  ///< "given", "default" or "measured"
  UpEstimate up;                      ///< when measured
  std::string camera_height_source;   ///< ground: "given" or "measured"
  CameraHeightEstimate ground;        ///< when measured
  /// Where each length came from ("given", "Nx", "metric default: <rule>").
  std::vector<std::pair<std::string, std::string>> sources;
  std::vector<std::string> notes;  ///< in words, for the summary and the CLI
  /// Ground robots: the costmap's inflation (RobotStage::inflation_radius, resolved).
  double inflation_radius = 0.0, cost_scaling_factor = 0.0;
};

struct Result {
  PointCloud map;      ///< the final cloud (in the ground-truth frame when one was given)
  PointCloud raw_map;  ///< the input map in the same frame (aligned), before any stage
  PointCloud removed;  ///< points removed by the filters, attribute "removed_by_stage"
  /// The surface the last upsampler that made one sampled the map from (the mesh stage:
  /// StageResult::mesh), in the final map's frame; null otherwise. The clearance re-applied
  /// after upsampling removes samples, not faces.
  std::shared_ptr<const TriangleMesh> mesh;
  std::vector<PointCloud> stage_clouds;  ///< with Config::write_stages
  std::vector<StageReport> stages;
  std::optional<align::AlignResult> alignment;
  Trajectory keyframes;   ///< the input keyframes in the final map's frame (aligned with the map)
  MapFigures raw, final;  ///< the input map (aligned) and the output
  std::unique_ptr<octo::OccupancyMap> octomap;  ///< of the final map (Config::octomap.enabled)
  /// The final map's 2D grid, for a ground robot with RobotStage::grid and an octree.
  std::optional<octo::OccupancyGrid> grid;
  octo::GridParams grid_params;  ///< the band and inflation it was made with
  /// Nav2's inflated costmap of the grid (RobotStage::costmap).
  std::optional<octo::Costmap> costmap;
  /// The final octree's distance field (OctomapStage::esdf).
  std::optional<octo::Esdf> esdf;
  RobotSetup robot_setup;
  std::size_t labelled_outliers = 0;  ///< in the input, when it carries is_outlier
  /// What a person should look at (warnings(), below), in words; also in the summary.
  std::vector<std::string> warnings;
  double seconds = 0.0;
};

/// Shares and counts behind Result::warnings: a filter stage that removes more than
/// kWarnRemovedShare (stage.hpp) of its input; an alignment with fewer than kWarnMinPairs pairs, or
/// pairs for under kWarnPairShare of the keyframes, or an APE RMSE above kWarnApeShare of the
/// ground-truth path length.
inline constexpr double kWarnPairShare = 0.5, kWarnApeShare = 0.05;
inline constexpr std::size_t kWarnMinPairs = 10;

/// The names of the stages `run` will report, in order (as StageReport::name and Progress's
/// `stage`): align (with ground truth), each filter, the upsampler, the clearance re-applied
/// after upsampling, evaluate+octomap. A stage can still be skipped at run time (an empty cloud
/// is not upsampled).
std::vector<std::string> stage_names(const Inputs& inputs, const Config& config);

/// Progress of a stage: name and fraction done in [0, 1]; every stage reports 0 when it starts
/// and 1 when it ends (called from the calling thread).
using Progress = std::function<void(std::string_view stage, double fraction)>;

/// The reference prepared for the study's projective deviation (metrics/projective.hpp): a cloud's
/// points, or a mesh's surface samples at min(taus) / 2 (the completeness' spacing), seen by the
/// keyframes (camera -> world, in the reference's frame). `medians`: ProjectiveParams::medians.
metrics::ProjectiveReference projective_reference(const TriangleMesh& reference,
                                                  const Trajectory& keyframes,
                                                  const PinholeCamera& camera,
                                                  const EvaluateStage& evaluate,
                                                  const Parallel& parallel, bool medians = true);

Result run(const Inputs& inputs, const Config& config, const Parallel& parallel = {},
           const Progress& progress = {});

/// The summary (every stage's counts, seconds and parameters, metrics of the raw and final maps,
/// OctoMap and planning figures); the CLI adds the input and output paths.
nlohmann::ordered_json summary_json(const Result& result, const Config& config);

/// The planner's plans of the raw and final maps (`paths.json`): per plan its start and goal
/// (path indices), OMPL's status, lengths, the check against the truth, and the waypoints
/// (map units, the final map's frame). Empty when the planner did not run.
nlohmann::ordered_json paths_json(const Result& result);

}  // namespace slampost::pipeline
