#pragma once
/// @file pipeline.hpp
/// The main job: load -> (align to ground truth) -> outlier filters in order -> upsampling ->
/// (evaluate against a reference) -> OctoMap. Built from a Config (YAML or code); the same
/// object serves the CLI (`slampost process`), the sweep and bindings. docs/PIPELINE.md has the
/// YAML schema.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/align/align.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::pipeline {

/// Lengths are absolute (units of the map after alignment) or multiples of the median spacing
/// of the stage's input cloud ("3x").
struct FilterStage {
  enum class Kind {
    Statistical,
    Radius,
    TrajectoryDistance,
    Observations,
    ViewingDistance,
    TrajectoryClearance
  } kind = Kind::Statistical;
  int k = 50;
  double std_mul = 1.0;
  search::Length radius{3.0, true};
  int min_neighbors = 4;
  search::Length max_distance{50.0, true};
  /// trajectory-clearance: points closer than this to the keyframe path are removed; with
  /// after_upsampling, the same (resolved) clearance is applied to the upsampled cloud too, so
  /// the upsampler cannot grow surfaces back into the tube.
  search::Length clearance{3.0, true};
  bool after_upsampling = true;
  bool skip_without_keyframes = false;  ///< else a missing trajectory is a ParameterError
  double min_observations = 2;
  std::string attribute;  ///< observations / viewing-distance attribute ("" = the default)
  filters::Duplicates duplicates = filters::Duplicates::Keep;
  std::string where;  ///< "file:line" of the stage in the config, for messages
};

struct UpsampleStage {
  bool enabled = true;
  upsample::Method method = upsample::Method::VoxelGridDilation;
  search::Length search_radius{8.0, true};
  int order = 2;
  upsample::Projection projection = upsample::Projection::Simple;
  search::Length upsampling_radius{1.5, true}, step{0.5, true}, voxel_size{1.0, true};
  int density = 100;
  int iterations = 3;  ///< the study's best voxel-grid dilation (table 1)
  std::uint64_t seed = 0;
  std::size_t max_points = 20'000'000;
};

struct AlignStage {
  align::Method method = align::Method::Sim3;
  double t_max_diff = 0.01;
  double t_offset = 0.0;
};

struct EvaluateStage {
  std::vector<double> taus = {0.05};  ///< units of the reference (metres after alignment)
  metrics::Crop crop = metrics::Crop::MapBox;
  double crop_margin = 0.1;
};

struct OctomapStage {
  bool enabled = true;
  search::Length resolution{2.0, true};  ///< Nx: of the raw (aligned) input map's spacing
                                         ///< (as robot_radius): raw and final share it
  bool rays = true;
  double max_range = -1.0;
  double prob_hit = 0.7, prob_miss = 0.4;  ///< liboctomap's sensor model (defaults as liboctomap)
  search::Length robot_radius{3.0, true};
};

struct Config {
  AlignStage align;
  std::vector<FilterStage> filters;
  UpsampleStage upsample;
  EvaluateStage evaluate;
  OctomapStage octomap;
  bool write_stages = false;  ///< keep every stage's cloud in the result
  std::string source = "defaults";
};

/// The study's best combination with scale-aware parameters: statistical filter (k 50, h 1.8),
/// a radius filter (6x, 2 neighbours) for isolated false matches, a trajectory clearance
/// (6.5x, before and after upsampling; skipped without keyframes), then voxel-grid dilation
/// (R 8x, voxel 1x, 3 iterations).
Config default_config();

/// Parses and validates a YAML configuration. Every problem (unknown section, stage or key, a
/// value of the wrong type or out of range) is a ParameterError naming `source:line:column`
/// and the allowed values, before any work starts. Sections left out keep their defaults; a
/// `filters:` list replaces the default filters.
Config parse_config(std::string_view yaml, std::string_view source);
Config read_config(const std::filesystem::path& path);

struct Inputs {
  PointCloud map;                         ///< in the estimate's frame
  Trajectory keyframes;                   ///< in the map's frame (may be empty)
  std::optional<Trajectory> groundtruth;  ///< metric; the map is aligned to it when given
  std::optional<TriangleMesh> reference;  ///< dense surface (cloud or mesh) in the GT frame
};

struct StageReport {
  std::string name;
  std::size_t input_points = 0, output_points = 0, removed = 0;
  double seconds = 0.0;
  double median_spacing = 0.0;  ///< of the stage's input, when a length was relative
  std::vector<std::pair<std::string, double>> parameters;  ///< resolved values
  std::size_t removed_labelled_outliers = 0;               ///< when the map has is_outlier
};

struct MapFigures {
  std::size_t points = 0;
  std::optional<metrics::EvalResult> eval;  ///< with a reference
  octo::OccupancyStats octomap;
  octo::PlanningFigures planning;
};

struct Result {
  PointCloud map;      ///< the final cloud (in the ground-truth frame when one was given)
  PointCloud removed;  ///< points removed by the filters, attribute "removed_by_stage"
  std::vector<PointCloud> stage_clouds;  ///< with Config::write_stages
  std::vector<StageReport> stages;
  std::optional<align::AlignResult> alignment;
  MapFigures raw, final;                        ///< the input map (aligned) and the output
  std::unique_ptr<octo::OccupancyMap> octomap;  ///< of the final map (Config::octomap.enabled)
  std::size_t labelled_outliers = 0;            ///< in the input, when it carries is_outlier
  double seconds = 0.0;
};

/// The names of the stages `run` will report, in order (as StageReport::name and Progress's
/// `stage`): align (with ground truth), each filter, the upsampler, the clearance re-applied
/// after upsampling, evaluate+octomap. A stage can still be skipped at run time (an empty cloud
/// is not upsampled).
std::vector<std::string> stage_names(const Inputs& inputs, const Config& config);

/// Progress of a stage: name and fraction done in [0, 1]; every stage reports 0 when it starts
/// and 1 when it ends (called from the calling thread).
using Progress = std::function<void(std::string_view stage, double fraction)>;

Result run(const Inputs& inputs, const Config& config, const Parallel& parallel = {},
           const Progress& progress = {});

/// The summary as JSON text (input, every stage's counts, seconds and parameters, metrics of the
/// raw and final maps, OctoMap and planning figures).
std::string summary_json(const Result& result, const Config& config);

}  // namespace slampost::pipeline
