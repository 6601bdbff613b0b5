#pragma once
// Internal to src/pipeline and src/sweep/config.cpp (the sweep area depends on pipeline): the
// YAML forms shared by the pipeline configuration and the sweep (a stage, the align section).
#include <functional>
#include <string>
#include <string_view>
#include <utility>

#include "slampost/pipeline/pipeline.hpp"
#include "slampost/pipeline/stage.hpp"
#include "yaml_util.hpp"

namespace slampost::pipeline::detail {

/// The index of parameter `name` in `t.params`; a ParameterError lists the allowed names.
std::size_t param_index(const StageType& t, std::string_view name);

/// The value of YAML scalar `n` for parameter `p`, checked; errors name source:line:column and
/// `key` (e.g. "filters.statistical.k").
ParamValue parse_value(const Ctx& c, const YAML::Node& n, const ParamSpec& p,
                       const std::string& key);

/// The name node and the parameter mapping of a stage's YAML form: `name: {parameter: value,
/// ...}` (a single-key mapping) or a bare name (no parameters). Anything else fails, naming
/// `prefix`.
std::pair<YAML::Node, YAML::Node> stage_item(const Ctx& c, const YAML::Node& item,
                                             const std::string& prefix);

/// A stage from its YAML form `name: {parameter: value, ...}` (a single-key mapping, or a bare
/// name for all defaults). `prefix` starts every key in messages ("filters", "chain").
Stage parse_stage(const Ctx& c, const YAML::Node& item, const std::string& prefix);

/// The `align:` section (method, t_max_diff, t_offset) into `a`.
void parse_align(const Ctx& c, const YAML::Node& n, AlignStage& a);

/// The evaluate keys that the pipeline and the sweep share beyond tau and crop: projective
/// (auto, true, false), depth_tolerance and pixel_match (nearest, every).
inline const std::vector<std::string> kProjectiveKeys = {"projective", "depth_tolerance",
                                                         "pixel_match"};
void parse_projective(const Ctx& c, const YAML::Node& e, EvaluateStage& ev);

/// The `evaluate:` section into `ev`: the projective keys, tau, crop (none, box) and crop_margin.
/// `taus` reads the tau node, which the pipeline and the sweep read their own ways.
void parse_evaluate(const Ctx& c, const YAML::Node& e, EvaluateStage& ev,
                    const std::function<std::vector<double>(const YAML::Node&)>& taus);

}  // namespace slampost::pipeline::detail
