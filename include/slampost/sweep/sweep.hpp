#pragma once
/// @file sweep.hpp
/// Parameter sweeps (`slampost sweep`, docs/SWEEP.md): a chain of slots, each slot a set of
/// alternatives (a stage of the registry with one value per parameter, or none), on one or more
/// datasets. Every combination (one alternative per slot) is run as `slampost process` would run
/// that chain, scored with metrics::evaluate and timed.
///
/// Work that combinations share is done once, through caches the runner consults for any slot:
///  - the statistical filter: one k-NN pass per (input, k); each h is a threshold;
///  - the radius filter: one pass per input collecting each point's sorted neighbour distances
///    up to the slot's largest radius; each (r, b) is a lookup;
///  - a filter's output is a subset of the dataset's map: equal subsets are one node (hash, then
///    a full comparison), so everything after it runs once per distinct subset;
///  - evaluation: once per distinct output cloud; the reference's search structure once per
///    dataset.
/// The shared primitives give exactly the kept sets of filters::statistical_outlier_removal and
/// filters::radius_outlier_removal (tested). Everything is deterministic for any thread count.
/// The library never prints; progress is reported through callbacks.
#include <array>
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
#include "slampost/filters/outlier.hpp"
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

/// The part of the statistical filter that does not depend on h (filters::StatisticalScores):
/// the mean k-NN distances and their mean and sample standard deviation. kept(h) equals the
/// `kept` of filters::statistical_outlier_removal with the same k and std_mul h
/// (Duplicates::Keep).
struct StatisticalSweep : filters::StatisticalScores {
  int k = 0;
  double seconds = 0.0;
  std::vector<std::uint32_t> kept(double h) const { return inliers(h); }
};
StatisticalSweep statistical_sweep(const PointCloud& cloud, const StatisticalSweepParams& params);

struct RadiusSweepParams {
  double max_radius = 0.0;  ///< the largest radius any query will use; finite, > 0
  int max_neighbors = 1;    ///< the largest b any query will use; >= 0
  Parallel parallel;
};

/// Per point, the nearest squared distances within max_radius (filters::RadiusNeighbors).
/// kept(r, b) equals the `kept` of filters::radius_outlier_removal with radius r <= max_radius
/// and min_neighbors b <= max_neighbors.
struct RadiusSweep : filters::RadiusNeighbors {
  double seconds = 0.0;
  /// min(other points within r of point i, max_neighbors) (binary search in the row).
  std::size_t neighbors(std::size_t i, double r) const { return count(i, r); }
  /// Throws ParameterError for r/b beyond the maxima.
  std::vector<std::uint32_t> kept(double r, int b) const { return inliers(r, b); }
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
  /// A preset with the simulator's obstacles (sim::SimParams::obstacles); its datasets are
  /// named "<preset>+obstacles/seed.../seg...".
  bool obstacles = false;
  std::string map, keyframes, groundtruth,
      reference;       ///< files (map + optional gt/reference), as written
  std::string camera;  ///< a camera file (pipeline::read_camera), as written; presets know theirs
  std::string where;   ///< "file:line"
  /// The sweep file's folder (read_sweep_config): relative file names resolve against it, as
  /// written in the file, not against the working directory. Empty: the working directory.
  std::filesystem::path folder;
  /// The file to open for one of the names above.
  std::filesystem::path path_of(const std::string& name) const {
    const std::filesystem::path p(name);
    return folder.empty() || p.is_absolute() ? p : folder / p;
  }
};

/// One concrete dataset: a preset segment or the files.
struct DatasetInstance {
  std::string name;  ///< "fr2-desk/seed1/seg0" or the map's path
  const DatasetSpec* spec = nullptr;
  std::uint64_t segment = 0;
};

/// The short text that names a stage's values in rows, ids and tables: the type's main
/// parameters always ("k=50;h=1.8" statistical, "r=3x;b=4" radius, "R=8x;s_vs=1x;d_i=3"
/// voxel-grid-dilation, "R=4x;u_r=1.5x;u_sz=0.5x" sample-local-plane, "R=4x;d=50"
/// random-uniform-density, "R=8x" mls-smoothing; other types: their first parameter, as
/// "clearance=6.5x"), then every other parameter that differs from its default ("o=3", "p=none",
/// "seed=5", "duplicates=merge", ...). docs/SWEEP.md lists the short names.
std::string sweep_label(const Stage& stage);

/// One alternative of a chain slot: a stage, or none (the slot passes its input on unchanged).
struct SweepChoice {
  std::optional<Stage> stage;
  std::string method() const;  ///< "none" or the stage type
  std::string label() const;   ///< "-" or sweep_label(*stage)
};

/// One slot of the sweep's chain: its alternatives, in table order.
struct SweepSlot {
  std::vector<SweepChoice> choices;
  /// The CSV columns of the slot: "filter"/"filter_params" for a slot of filters (and none),
  /// "upsampler"/"upsample_params" for upsamplers, "stage"/"stage_params" for a mix; a name
  /// used by an earlier slot gets the slot's number ("filter2").
  std::string column, params_column;
  std::string where;  ///< "file:line"
};

/// StudyDeviation: the lowest mean projective deviation % (|D|, metrics/projective.hpp); every
/// dataset needs a camera.
enum class Objective { FScore, Deviation, Chamfer, StudyDeviation };

struct SweepConfig {
  std::vector<DatasetSpec> datasets;
  /// The slots, in order. The older form of the file (`filters:` + `upsample:`) gives two slots:
  /// none + every filter setting, then none + every upsampling setting.
  std::vector<SweepSlot> chain;
  EvaluateStage evaluate;
  AlignStage align;
  Objective objective = Objective::FScore;
  /// The most combinations (and settings of one stage) the file may ask for: `max_combinations`
  /// (default 100,000, at most 1e8). A combination holds up to about 10 KB until the sweep ends
  /// (its row, the shared outcomes and subsets): 1,000,000 reached 1.05 GB after 100,000 rows.
  /// Not part of the fingerprint: it changes no row.
  std::size_t max_combinations = 100'000;
  std::string source = "defaults";
};

/// Parses a sweep YAML (docs/SWEEP.md). Every problem is a ParameterError naming
/// source:line:column and the allowed values, before any work.
SweepConfig parse_sweep_config(std::string_view yaml, std::string_view source);
SweepConfig read_sweep_config(const std::filesystem::path& path);

/// Every file the datasets name (map, keyframes, ground truth, reference, camera), resolved with
/// path_of, for the output guard; each must be there (a regular file, or a sparse model folder
/// for a map) before anything is written, else InputError naming the dataset's line.
std::vector<std::filesystem::path> sweep_input_files(const SweepConfig& config);

/// A text that changes whenever the rows a config produces could change (datasets, settings,
/// evaluation, alignment); its hash keys a resumable log.
std::string config_fingerprint(const SweepConfig& config);

// ---------------------------------------------------------------- plan

/// The combinations, in table order: dataset-major, then the first slot's choice, then the
/// second's, ...: combination c = ((dataset * n1 + choice1) * n2 + choice2) * ... (mixed radix).
struct SweepPlan {
  SweepConfig config;
  std::vector<DatasetInstance> datasets;
  std::size_t per_dataset() const;  ///< the product of the slots' sizes (1 for no slot)
  std::size_t combinations() const { return datasets.size() * per_dataset(); }
  std::size_t dataset_of(std::size_t c) const { return c / per_dataset(); }
  /// The choice of `slot` in combination c.
  std::size_t choice_of(std::size_t c, std::size_t slot) const;
  /// Stable combination id: "dataset|method(label)|method(label)..." (one per slot).
  std::string id(std::size_t c) const;
};
SweepPlan make_plan(const SweepConfig& config);

/// A unit of work: one dataset and some choices of the chain's last slot, over every choice of
/// the other slots. Every unit's rows depend only on the plan (never on which process runs it).
struct WorkUnit {
  std::size_t dataset = 0;
  std::vector<std::size_t> last;  ///< choices of the last slot (empty for a chain of no slot)
  double cost = 0.0;              ///< estimate, arbitrary units
};
/// The units: one per (dataset, last-slot choice) when there are few datasets, one per dataset
/// when there are at least 4 per process (so a process prepares each of its datasets once).
std::vector<WorkUnit> work_units(const SweepPlan& plan, int processes);
/// Greedy largest-first assignment to `processes` (ties by index): unit indices per process,
/// ascending. Deterministic.
std::vector<std::vector<std::size_t>> assign_units(const std::vector<WorkUnit>& units,
                                                   int processes);

// ---------------------------------------------------------------- running

/// One dataset loaded (or simulated) and aligned to its ground truth, with its reference.
struct PreparedDataset {
  std::string name;
  PointCloud map;        ///< aligned (ground-truth frame) when a ground truth is given
  Trajectory keyframes;  ///< in the map's frame (may be empty)
  std::optional<TriangleMesh> reference;
  std::optional<PinholeCamera> camera;  ///< the preset's, or the dataset's camera file
  std::size_t labelled_outliers = 0;
  double seconds = 0.0;
};
PreparedDataset prepare_dataset(const SweepPlan& plan, std::size_t dataset,
                                const Parallel& parallel = {});

/// A slot's choice in a row: "none" / "-" or the stage type and sweep_label.
struct RowStage {
  std::string method, params;
  bool operator==(const RowStage& o) const { return method == o.method && params == o.params; }
};

/// One result row.
struct Row {
  std::size_t combination = 0;
  std::string id, dataset;
  std::vector<RowStage> chain;  ///< one per slot
  /// The map's points, the points the first upsampler got (the final points when the row has no
  /// upsampler), the final points.
  std::size_t input_points = 0, filtered_points = 0, points = 0;
  bool evaluated = false;  ///< false when the dataset has no reference
  double deviation_pct = 0, accuracy_mean = 0, completeness_mean = 0, chamfer = 0;
  std::vector<metrics::TauScores> per_tau;
  /// The study's projective deviation % (metrics/projective.hpp) of |D|, Dx, Dy, Dz and the share
  /// of matched map points, when measured (a camera, keyframes, evaluate.projective not false).
  bool study = false;
  std::array<double, 4> study_deviation_pct{};
  double study_matched_share = 0;
  std::size_t removed_labelled_outliers = 0;
  /// Seconds of the (possibly shared) computations that produced this row: its filters, its
  /// upsamplers (with the clearance applied again after them), its evaluation.
  double seconds_filter = 0, seconds_upsample = 0, seconds_eval = 0;
};

/// Counts of computations done (a sweep without sharing would do one of each per combination).
struct SweepCounts {
  std::size_t combinations = 0;
  std::size_t knn_passes = 0, radius_passes = 0;  ///< shared filter passes
  /// Filter choices (and none) applied to a subset of the map, and the distinct subsets they gave.
  std::size_t filter_settings = 0, distinct_filter_sets = 0;
  std::size_t upsample_runs = 0, upsample_naive = 0;
  std::size_t evaluations = 0, evaluation_naive = 0;
  double seconds_filter = 0, seconds_upsample = 0, seconds_eval = 0, seconds_prepare = 0;
  SweepCounts& operator+=(const SweepCounts& o);
  /// Calls f(name, &SweepCounts::member) for every member above, in order: the one list that the
  /// sum and the messages of a distributed sweep walk.
  template <class F>
  static void for_each_member(F&& f) {
    for (const auto& [name, m] : kCounts) f(name, m);
    for (const auto& [name, m] : kSeconds) f(name, m);
  }

 private:
  struct CountName {
    const char* name;
    std::size_t SweepCounts::*member;
  };
  struct SecondsName {
    const char* name;
    double SweepCounts::*member;
  };
  static constexpr CountName kCounts[] = {
      {"combinations", &SweepCounts::combinations},
      {"knn_passes", &SweepCounts::knn_passes},
      {"radius_passes", &SweepCounts::radius_passes},
      {"filter_settings", &SweepCounts::filter_settings},
      {"distinct_filter_sets", &SweepCounts::distinct_filter_sets},
      {"upsample_runs", &SweepCounts::upsample_runs},
      {"upsample_naive", &SweepCounts::upsample_naive},
      {"evaluations", &SweepCounts::evaluations},
      {"evaluation_naive", &SweepCounts::evaluation_naive}};
  static constexpr SecondsName kSeconds[] = {{"seconds_filter", &SweepCounts::seconds_filter},
                                             {"seconds_upsample", &SweepCounts::seconds_upsample},
                                             {"seconds_eval", &SweepCounts::seconds_eval},
                                             {"seconds_prepare", &SweepCounts::seconds_prepare}};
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
  struct UnitRun;
  std::unique_ptr<DatasetState> state_;  ///< the current dataset, its subsets and evaluations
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
  /// is cut off; throws ParameterError if the header belongs to another configuration). With a
  /// `plan`, every row read must be one of its combinations, with its id (else InputError with
  /// the file and line, before any work: such a row used to fail the sweep after every missing
  /// row was computed, and every later resume).
  RowLog(const std::filesystem::path& path, const std::string& fingerprint, bool resume,
         const SweepPlan* plan = nullptr);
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
/// The rows of a log file (header checked against `fingerprint` when it is not empty). A file
/// that does not start with the log's header line is an InputError (never taken as empty).
std::vector<Row> read_row_log(const std::filesystem::path& path, const std::string& fingerprint);
/// The same for a log's text; `source` names it in errors. A partial last line is ignored.
std::vector<Row> parse_row_log(std::string_view text, const std::string& source,
                               const std::string& fingerprint);

/// Rows sorted by combination, one per combination (a duplicate is an InputError).
std::vector<Row> final_table(std::vector<Row> rows, std::size_t combinations);

/// The table as CSV: combination, id, dataset, two columns per slot (SweepSlot::column and
/// params_column), the point counts, the metrics per tau, the labelled outliers, the seconds.
std::string rows_csv(const std::vector<Row>& rows, const SweepConfig& config);
std::string rows_json(const std::vector<Row>& rows);

/// Summary over the combinations (each combination of slot choices averaged over datasets).
struct SummaryEntry {
  /// "raw map" (every slot none), "<filter> filter" / "<upsampler>" (the best combination whose
  /// slot chose that stage type and every later slot none), "best combination", "pareto".
  std::string method;
  std::vector<RowStage> chain;  ///< the combination's choice per slot
  double objective = 0, deviation_pct = 0, fscore = 0, chamfer = 0, seconds = 0, points = 0;
  /// The mean study deviation % (|D|) over the rows that have it; negative when none has.
  double study_deviation_pct = -1;
  std::size_t datasets = 0;
};
struct SweepSummary {
  std::string objective;             ///< in words
  double tau = 0;                    ///< the F-score threshold the objective uses
  std::vector<SummaryEntry> best;    ///< raw map, best per stage type, best overall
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

}  // namespace slampost::pipeline
