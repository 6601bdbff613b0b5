#pragma once
/// @file stage.hpp
/// The stage engine. Every map-processing step (the outlier filters, the vSLAM-aware filters and
/// the MLS upsamplers) is a *stage*: a registered type and a value for each of its parameters.
/// One registry serves `slampost process` (a chain of stages from YAML), every `slampost filter
/// ...` and `slampost upsample` command (a chain of one stage) and the bindings: it lists the
/// parameters with their types, defaults and ranges, validates values, resolves lengths, runs a
/// stage and reports what it did. docs/PIPELINE.md lists the stages and their parameters.
///
/// Lengths ("Nx" or absolute, in map units) resolve through one function, `LengthBase::resolve`,
/// against one base: the median nearest-neighbour spacing of the stage's input cloud.
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/robot.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::pipeline {

enum class ParamType {
  Integer,  ///< a whole number (stored as double, exact to 2^53)
  Number,   ///< a finite number
  Length,   ///< map units or "Nx" (N times the base spacing)
  Flag,     ///< true / false
  Choice,   ///< one word of ParamSpec::choices
  Text,     ///< free text (an attribute name; a guard-rail length: auto, off, a length or Nx)
};

/// A parameter value: double (Integer, Number), Length, bool (Flag) or string (Choice, Text).
using ParamValue = std::variant<double, search::Length, bool, std::string>;

struct ParamSpec {
  std::string name;  ///< the YAML key, e.g. "min_neighbors"
  ParamType type = ParamType::Number;
  ParamValue fallback;  ///< the default
  /// Allowed range of a number, an integer or a length's value (inclusive; `above_min`: > min).
  double min = -std::numeric_limits<double>::max(), max = std::numeric_limits<double>::max();
  bool above_min = false;
  std::vector<std::string> choices;  ///< Choice
  std::string help;                  ///< meaning and units
  /// Only `process` and the sweep can use it (the pipeline's robot, a later upsampler): the
  /// commands `filter` and `upsample` have no option for it.
  bool pipeline_only = false;
};

enum class StageRole {
  Filter,     ///< keeps a subset of its input (kept / removed indices)
  Upsampler,  ///< makes a new cloud from its input
};

struct Stage;
struct StageContext;
struct StageResult;
class LengthBase;

/// How the sweep answers a filter setting from one pass it shares with the slot's other
/// settings (sweep/primitives.cpp) instead of running the stage.
enum class SharedPass {
  None,         ///< the stage runs
  Statistical,  ///< one k-NN pass per k serves every std
  Radius,       ///< one neighbour-count pass serves every radius and count
};

/// A stage type: everything about a stage, defined in one file (src/pipeline/stages/<name>.cpp,
/// listed in stages/list.hpp; docs/DESIGN.md, "Adding a stage"). The YAML chain, the sweep
/// grammar, the commands `filter NAME` and `upsample --method NAME`, `process --upsample` and
/// Python's keyword arguments and docstrings are all made from it.
struct StageType {
  std::string name;  ///< "statistical", ..., "voxel-grid-dilation"
  StageRole role = StageRole::Filter;
  std::string summary;
  std::vector<ParamSpec> params;
  bool needs_keyframes = false;  ///< the keyframe trajectory (in the map's frame) is required
  /// The stage's own work on `cloud`, every length through `base`, into `r` (its filter result
  /// or MLS output, resolved parameters, statistics, warnings). run_stage validates, times, and
  /// adds an upsampler's common steps (smooth_radius, trim_edges, free_space, keep_input).
  void (*run)(const Stage& stage, const PointCloud& cloud, const StageContext& context,
              LengthBase& base, StageResult& r) = nullptr;
  /// The sweep's labels: the parameters every label shows (empty: the first one), and the short
  /// names some parameters show under ("std" as "h").
  std::vector<std::string> label_params;
  std::vector<std::pair<std::string, std::string>> short_names;
  /// The sweep plan's rough cost of one setting (null: 1 for a filter, 2 for an upsampler).
  double (*cost)(const Stage& stage) = nullptr;
  /// The sweep's shared pass for a setting (null: none).
  SharedPass (*shared_pass)(const Stage& stage) = nullptr;
  /// Whether a setting applies again, with what it resolved, after every later upsampler
  /// (null: never); `keyframes` are the ones the chain runs with.
  bool (*repeats_after_upsampling)(const Stage& stage, const Trajectory& keyframes) = nullptr;
  /// An MLS method (mls_params applies): the sweep runs it through upsample::mls directly.
  bool mls = false;
  /// Its command-line example: the arguments after `slampost filter NAME` (a filter) or
  /// `slampost upsample` (an upsampler), shown under --help.
  std::string example;
};

/// Every stage type, in documentation order (filters first, then upsamplers).
const std::vector<StageType>& stage_types();
/// The type called `name`; a ParameterError lists the allowed names otherwise.
const StageType& stage_type(std::string_view name);

/// One stage of a chain: a type and a value for every parameter of the type.
struct Stage {
  std::string type;
  std::vector<ParamValue> values;  ///< in the order of StageType::params
  std::string where = "defaults";  ///< "file:line" of the stage in its YAML, for messages

  const StageType& spec() const { return stage_type(type); }
  StageRole role() const { return spec().role; }
  /// The value of a parameter (a ParameterError for a name the type does not have).
  const ParamValue& value(std::string_view name) const;
  double number(std::string_view name) const;  ///< Integer or Number
  int integer(std::string_view name) const;
  search::Length length(std::string_view name) const;
  bool flag(std::string_view name) const;
  const std::string& text(std::string_view name) const;  ///< Choice or Text
  /// Sets a parameter, checked against its spec (type, range, choices): a ParameterError names
  /// `where`, the stage, the parameter and what is allowed.
  void set(std::string_view name, ParamValue v);
};

/// The upsampler stage type of an MLS method as PCL and `slampost upsample --method` name it:
/// "none" (PCL's NONE: smoothing only) is the stage "mls-smoothing", every other method is the
/// stage of the same name. The inverse is upsampler_method.
std::string upsampler_type(std::string_view method);
/// The MLS method of an upsampler stage type (a ParameterError for a type that is not one).
upsample::Method upsampler_method(std::string_view type);

/// StageType::shared_pass of the stage's type (SharedPass::None without one).
SharedPass shared_pass(const Stage& stage);
/// StageType::repeats_after_upsampling of the stage's type (false without one).
bool repeats_after_upsampling(const Stage& stage, const Trajectory& keyframes);

/// A stage of type `type` with every parameter at its default.
Stage make_stage(std::string_view type, std::string where = "defaults");

/// "" when `value` is a valid value of `param`, else what is wrong (no location, no name).
std::string check_value(const ParamSpec& param, const ParamValue& value);

/// Every value of `stage` against its spec (as Stage::set checks), plus the rules that involve
/// several parameters. Throws ParameterError naming stage.where.
void validate(const Stage& stage);

/// "mean k-NN distance, k 50, std 1.8", a short text of the stage's values for tables and ids.
std::string describe(const Stage& stage);

/// The value as a YAML scalar that parses back to the same value (numbers in the fewest digits
/// that round-trip, lengths with their x, "" for empty text).
std::string value_yaml(const ParamSpec& param, const ParamValue& value);
/// A stage as its YAML chain entry, every value that is not the default given:
/// `statistical: {std: 1.8}` (a bare name when all are defaults).
std::string stage_yaml(const Stage& stage);
/// A chain as the `chain:` section that parses back to it (`chain: []` when empty).
std::string chain_yaml(const std::vector<Stage>& chain);

/// The base "Nx" lengths resolve against: the median nearest-neighbour spacing of `cloud`,
/// computed on first need (once).
class LengthBase {
 public:
  LengthBase(const PointCloud& cloud, const Parallel& parallel) : cloud_(&cloud), par_(parallel) {}
  /// A base known in advance (`spacing` > 0).
  explicit LengthBase(double spacing) : sp_(spacing) {}
  /// The length in map units. A relative length over a base that is not > 0 (coincident
  /// points) is an InputError naming `what`.
  double resolve(const search::Length& length, std::string_view what);
  /// The base (computed on first need; 0 for coincident points), without an error.
  double spacing();
  /// The base when a relative length needed it, else 0.
  double used() const { return std::isnan(sp_) ? 0.0 : sp_; }

 private:
  const PointCloud* cloud_ = nullptr;
  Parallel par_;
  double sp_ = std::numeric_limits<double>::quiet_NaN();
};

/// The robot a trajectory-clearance stage with `robot` clears the body of: the resolved robot,
/// the OctoMap resolution, and the path it flew (in the map's frame: the ground truth when the
/// pipeline has one, else the keyframes).
struct RobotContext {
  RobotModel robot;
  double resolution = 0.0;
  /// Map units the planner adds to the robot's radius (PlannerStage::padding cells), and the
  /// clearance rule clears with it, so the planner's starts and goals on the path are free.
  double padding = 0.0;
  const Trajectory* path = nullptr;
};

/// What a stage may use besides its input cloud.
struct StageContext {
  const Trajectory* keyframes = nullptr;  ///< in the map's frame; null or empty: none
  Parallel parallel;
  const RobotContext* robot = nullptr;  ///< the pipeline's robot (process); null elsewhere
  /// An upsampler's target spacing (units; 0: none), resolved by run_stage from the stage's
  /// target_spacing before its runner: a runner makes no candidates finer than it.
  double target_spacing = 0.0;
};

/// The clearance that keeps every occupied cell of a `resolution` octree off the robot's body,
/// its radius grown by `padding` (map units), along the path: a point goes exactly when the
/// octree cell holding it would touch that body somewhere on the path
/// (TrajectoryClearanceParams::cell_size = resolution, measured as cube_touches_body measures;
/// ground: the cell's footprint in the ground plane and its height range against (step,
/// height] above the ground).
filters::TrajectoryClearanceParams robot_clearance(const RobotModel& robot, double resolution,
                                                   double padding = 0.0);

/// What a stage did.
struct StageResult {
  std::string name;  ///< as reported: the type, or "upsample:<method>" for an upsampler
  StageRole role = StageRole::Filter;
  bool skipped = false;          ///< e.g. trajectory-clearance without keyframes
  filters::FilterResult filter;  ///< Filter: kept / removed / merged indices of the input
  upsample::MlsResult mls;       ///< Upsampler: the output cloud and the fit counts
  /// Upsampler: the surface its output was sampled from, when it made one (the mesh stage);
  /// null otherwise. Its vertices and faces, in the input's frame.
  std::shared_ptr<const TriangleMesh> mesh;
  double median_spacing = 0;  ///< the base of the "Nx" lengths (0: none was relative)
  /// Resolved parameters (lengths in map units) and derived values such as the statistical
  /// filter's threshold, as `process` reports them.
  std::vector<std::pair<std::string, double>> parameters;
  /// Statistics of the run (the statistical filter's mean / std / threshold, the farthest point
  /// of trajectory-distance).
  std::vector<std::pair<std::string, double>> statistics;
  /// What the stage did that its parameters may not have meant, in words: a filter that removed
  /// more than kWarnRemovedShare of its input, a statistical k at least the number of other
  /// points. The commands print them ("warning: ...") and put them in --json; `process` adds
  /// them to Result::warnings.
  std::vector<std::string> warnings;
  double seconds = 0;
};

/// The share of a filter stage's input above which it is warned about (StageResult::warnings).
inline constexpr double kWarnRemovedShare = 0.5;

/// Runs one stage on `cloud`. Validates the stage first; a stage that needs keyframes and gets
/// none is a ParameterError naming stage.where (trajectory-clearance with skip_without_keyframes
/// is skipped instead: every point kept, `skipped` set).
StageResult run_stage(const Stage& stage, const PointCloud& cloud, const StageContext& context);

/// What a stage did, as JSON: name, role ("filter" / "upsampler"), skipped; a filter's kept,
/// removed and merged counts, an upsampler's output_points and its MLS figures under "mls"
/// (upsample::to_json); median_spacing (the base of its Nx lengths, 0 when none was relative);
/// the resolved parameters and the statistics as objects; seconds. Index lists and the cloud are
/// left out.
void to_json(nlohmann::ordered_json& j, const StageResult& r);

/// The MLS parameters of an upsampler stage, every length resolved through `base`.
upsample::MlsParams mls_params(const Stage& stage, LengthBase& base, const Parallel& parallel);

}  // namespace slampost::pipeline
