#pragma once
/// @file sweep.hpp
/// Parameter sweeps (`slampost sweep`, docs/SWEEP.md): every combination of an outlier filter
/// setting (or none) and an upsampling setting (or none), on one or more datasets, scored with
/// metrics::evaluate and timed.
///
/// Work that combinations share is done once:
///  - statistical filter: one k-NN pass per k (the mean distances); each h is a threshold;
///  - radius filter: one pass collecting each point's sorted neighbour distances up to the
///    largest radius; each (r, b) is a lookup;
///  - upsampling: once per distinct kept index set (many settings keep the same points);
///  - evaluation: once per distinct output cloud.
/// The shared primitives give exactly the kept sets of filters::statistical_outlier_removal and
/// filters::radius_outlier_removal (tested). Everything is deterministic for any thread count.
/// The library never prints; progress is reported through callbacks.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::pipeline {

// ---------------------------------------------------------------- shared-computation primitives

struct StatisticalSweepParams {
  int k = 50;  ///< neighbours per point, the point itself excluded; >= 1
  Parallel parallel;
};

/// The part of the statistical filter that does not depend on h: the mean k-NN distances and
/// their mean and sample standard deviation. kept(h) equals the `kept` of
/// filters::statistical_outlier_removal with the same k and std_mul h (Duplicates::Keep).
struct StatisticalSweep {
  int k = 0;
  std::vector<double> mean_distances;
  double mean = 0.0, stddev = 0.0;
  double seconds = 0.0;
  double threshold(double h) const { return mean + h * stddev; }
  std::vector<std::uint32_t> kept(double h) const;
};
StatisticalSweep statistical_sweep(const PointCloud& cloud, const StatisticalSweepParams& params);

struct RadiusSweepParams {
  double max_radius = 0.0;  ///< the largest radius any query will use; finite, > 0
  int max_neighbors = 1;    ///< the largest b any query will use; >= 0
  Parallel parallel;
};

/// Per point, the sorted squared distances (in double from the float coordinates, as the
/// radius filter computes them) to its nearest points within max_radius, the point itself
/// included, truncated to max_neighbors + 1 entries (enough for every b <= max_neighbors).
/// kept(r, b) equals the `kept` of filters::radius_outlier_removal with radius r <= max_radius
/// and min_neighbors b <= max_neighbors.
struct RadiusSweep {
  double max_radius = 0.0;
  int max_neighbors = 0;
  std::vector<std::size_t> offsets;  ///< CSR rows, one per point
  std::vector<double> sq_dists;
  double seconds = 0.0;
  /// min(other points within r of point i, max_neighbors) (binary search in the row).
  std::size_t neighbors(std::size_t i, double r) const;
  std::vector<std::uint32_t> kept(double r, int b) const;  ///< throws for r/b beyond the maxima
};
RadiusSweep radius_sweep(const PointCloud& cloud, const RadiusSweepParams& params);

/// 64-bit FNV-1a of a kept index set (with its size): a key for grouping equal sets (equal
/// keys are confirmed by comparing the sets).
std::uint64_t index_set_hash(const std::vector<std::uint32_t>& kept);
/// 64-bit FNV-1a of a cloud's positions (their bytes) and size.
std::uint64_t cloud_hash(const PointCloud& cloud);

// ---------------------------------------------------------------- configuration

/// One dataset entry of the sweep file: a simulator preset with segments, or files.
struct DatasetSpec {
  std::string preset;  ///< "" for files
  std::uint64_t seed = 1;
  std::vector<std::uint64_t> segments = {0};
  std::string map, keyframes, groundtruth, reference;  ///< files (map + optional gt/reference)
  std::string where;                                   ///< "file:line"
};

/// One concrete dataset: a preset segment or the files.
struct DatasetInstance {
  std::string name;  ///< "fr2-desk/seed1/seg0" or the map's path
  const DatasetSpec* spec = nullptr;
  std::uint64_t segment = 0;
};

struct FilterSetting {
  enum class Kind { None, Statistical, Radius } kind = Kind::None;
  int k = 50;
  double std_mul = 1.0;
  search::Length radius{3.0, true};
  int min_neighbors = 4;
  std::string method() const;  ///< "none", "statistical", "radius"
  std::string label() const;   ///< e.g. "k=50;h=1.8", "r=3x;b=4", "-"
};

struct UpsampleSetting {
  bool enabled = false;  ///< false: no upsampling
  upsample::Method method = upsample::Method::VoxelGridDilation;
  search::Length search_radius{8.0, true};
  int order = 2;
  upsample::Projection projection = upsample::Projection::Simple;
  search::Length upsampling_radius{1.5, true}, step{0.5, true}, voxel_size{1.0, true};
  int density = 100;
  int iterations = 3;
  std::uint64_t seed = 0;
  std::string method_name() const;  ///< "none" or upsample::to_string(method)
  std::string label() const;        ///< e.g. "R=8x;v=1x;i=3", "-"
};

enum class Objective { FScore, Deviation, Chamfer };

struct SweepConfig {
  std::vector<DatasetSpec> datasets;
  std::vector<FilterSetting> filters;       ///< every filter setting, in order ("none" first)
  std::vector<UpsampleSetting> upsamplers;  ///< every upsampling setting ("none" first)
  EvaluateStage evaluate;
  AlignStage align;
  Objective objective = Objective::FScore;
  std::size_t max_points = 20'000'000;  ///< upsampling output limit (capped evenly beyond)
  std::string source = "defaults";
};

/// Parses a sweep YAML (docs/SWEEP.md). Every problem is a ParameterError naming
/// source:line:column and the allowed values, before any work.
SweepConfig parse_sweep_config(std::string_view yaml, std::string_view source);
SweepConfig read_sweep_config(const std::filesystem::path& path);

/// A text that changes whenever the rows a config produces could change (datasets, settings,
/// evaluation, alignment); its hash keys a resumable log.
std::string config_fingerprint(const SweepConfig& config);

// ---------------------------------------------------------------- plan

/// The combinations, in table order: dataset-major, then filter setting, then upsampler.
/// Combination c = (dataset * filters + filter) * upsamplers + upsampler.
struct SweepPlan {
  SweepConfig config;
  std::vector<DatasetInstance> datasets;
  std::size_t combinations() const {
    return datasets.size() * config.filters.size() * config.upsamplers.size();
  }
  std::size_t dataset_of(std::size_t c) const;
  std::size_t filter_of(std::size_t c) const;
  std::size_t upsampler_of(std::size_t c) const;
  /// Stable combination id: "dataset|filter(label)|upsampler(label)".
  std::string id(std::size_t c) const;
};
SweepPlan make_plan(const SweepConfig& config);

/// A unit of work: one dataset and a set of upsampling settings, over every filter setting.
/// Every unit's rows depend only on the plan (never on which process runs it).
struct WorkUnit {
  std::size_t dataset = 0;
  std::vector<std::size_t> upsamplers;
  double cost = 0.0;  ///< estimate, arbitrary units
};
/// The units: one per (dataset, upsampler) when there are few datasets, one per dataset when
/// there are at least 4 per process (so a process prepares each of its datasets once).
std::vector<WorkUnit> work_units(const SweepPlan& plan, int processes);
/// Greedy largest-first assignment to `processes` (ties by index): unit indices per process,
/// ascending. Deterministic.
std::vector<std::vector<std::size_t>> assign_units(const std::vector<WorkUnit>& units,
                                                   int processes);

// ---------------------------------------------------------------- running

/// One dataset loaded (or simulated) and aligned to its ground truth, with its reference.
struct PreparedDataset {
  std::string name;
  PointCloud map;  ///< aligned (ground-truth frame) when a ground truth is given
  std::optional<TriangleMesh> reference;
  std::size_t labelled_outliers = 0;
  double seconds = 0.0;
};
PreparedDataset prepare_dataset(const SweepPlan& plan, std::size_t dataset,
                                const Parallel& parallel = {});

/// One result row.
struct Row {
  std::size_t combination = 0;
  std::string id, dataset, filter, filter_params, upsampler, upsample_params;
  std::size_t input_points = 0, filtered_points = 0, points = 0;
  bool evaluated = false;  ///< false when the dataset has no reference
  double deviation_pct = 0, accuracy_mean = 0, completeness_mean = 0, chamfer = 0;
  std::vector<metrics::TauScores> per_tau;
  std::size_t removed_labelled_outliers = 0;
  /// Seconds of the (possibly shared) computation that produced this row's stage result.
  double seconds_filter = 0, seconds_upsample = 0, seconds_eval = 0;
};

/// Counts of computations done (a sweep without sharing would do one of each per combination).
struct SweepCounts {
  std::size_t combinations = 0;
  std::size_t knn_passes = 0, radius_passes = 0;  ///< shared filter passes
  std::size_t filter_settings = 0, distinct_filter_sets = 0;
  std::size_t upsample_runs = 0, upsample_naive = 0;
  std::size_t evaluations = 0, evaluation_naive = 0;
  double seconds_filter = 0, seconds_upsample = 0, seconds_eval = 0, seconds_prepare = 0;
  SweepCounts& operator+=(const SweepCounts& o);
};

/// Runs the units of a plan. `skip(c)` true: combination c is already done (resume) and not
/// recomputed. `on_rows` receives each finished batch of rows (from the calling thread).
class SweepRunner {
 public:
  SweepRunner(const SweepPlan& plan, const Parallel& parallel);
  ~SweepRunner();
  SweepRunner(const SweepRunner&) = delete;
  SweepRunner& operator=(const SweepRunner&) = delete;
  void run_unit(const WorkUnit& unit, const std::function<bool(std::size_t)>& skip,
                const std::function<void(std::vector<Row>&&)>& on_rows);
  const SweepCounts& counts() const { return counts_; }

 private:
  struct DatasetState;
  const SweepPlan& plan_;
  Parallel par_;
  std::unique_ptr<DatasetState> state_;  ///< the current dataset and its shared filter passes
  SweepCounts counts_;
};

// ---------------------------------------------------------------- rows, log, outputs

/// One row as a single-line JSON object (round-trip exact numbers) and back. row_from_json
/// throws InputError for a line that is not a complete row.
std::string row_to_json(const Row& row);
Row row_from_json(std::string_view line);

/// The resumable row log: a header line {"slampost_sweep": fingerprint hash, ...} then one row
/// per line. Batches are appended with a single write() followed by fsync().
class RowLog {
 public:
  /// Creates the log (resume = false; throws ParameterError if it exists) or opens it for
  /// appending (resume = true: reads the rows present, ignoring a trailing partial line, which
  /// is cut off; throws ParameterError if the header belongs to another configuration).
  RowLog(const std::filesystem::path& path, const std::string& fingerprint, bool resume);
  ~RowLog();
  RowLog(const RowLog&) = delete;
  RowLog& operator=(const RowLog&) = delete;
  const std::vector<Row>& existing() const { return existing_; }
  std::size_t dropped_partial_bytes() const { return dropped_; }
  void append(const std::vector<Row>& rows);

 private:
  int fd_ = -1;
  std::vector<Row> existing_;
  std::size_t dropped_ = 0;
};
/// The rows of a log file (header checked against `fingerprint` when it is not empty).
std::vector<Row> read_row_log(const std::filesystem::path& path, const std::string& fingerprint);

/// Rows sorted by combination, one per combination (a duplicate is an InputError).
std::vector<Row> final_table(std::vector<Row> rows, std::size_t combinations);

std::string rows_csv(const std::vector<Row>& rows, const std::vector<double>& taus);
std::string rows_json(const std::vector<Row>& rows);

/// Summary over the combinations (each filter x upsampler setting averaged over datasets).
struct SummaryEntry {
  std::string method;  ///< "raw map", a filter or an upsampler name, "best combination"
  std::string filter, filter_params, upsampler, upsample_params;
  double objective = 0, deviation_pct = 0, fscore = 0, chamfer = 0, seconds = 0, points = 0;
  std::size_t datasets = 0;
};
struct SweepSummary {
  std::string objective;             ///< in words
  double tau = 0;                    ///< the F-score threshold the objective uses
  std::vector<SummaryEntry> best;    ///< raw map, best per filter, per upsampler, best overall
  std::vector<SummaryEntry> pareto;  ///< deviation % (lower) vs points (higher), by points
  /// Per dataset: the raw map's and the best combination's deviation % and F-score.
  struct PerDataset {
    std::string dataset;
    double raw_deviation = 0, best_deviation = 0, raw_fscore = 0, best_fscore = 0;
    std::size_t raw_points = 0, best_points = 0;
  };
  std::vector<PerDataset> per_dataset;
  SweepCounts counts;
};
SweepSummary summarize(const std::vector<Row>& table, const SweepPlan& plan,
                       const SweepCounts& counts);
/// Markdown: the study's table 1 layout (algorithm | parameters | deviation % | time s | map
/// points), the Pareto front, the per-dataset table and the sharing counts.
std::string summary_markdown(const SweepSummary& summary);
std::string summary_json(const SweepSummary& summary);

/// A PNG line plot of raw vs processed deviation % per dataset (stb_image_write).
void write_deviation_plot(const std::filesystem::path& path, const SweepSummary& summary,
                          const std::string& title);

}  // namespace slampost::pipeline
