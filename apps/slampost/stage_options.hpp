#pragma once
// The options of a stage's parameters, generated from the registry (pipeline/stage.hpp):
// `slampost filter NAME` and `slampost upsample --method NAME` take --PARAMETER (underscores as
// dashes) for every parameter a command line can set, with the registry's help, default, range
// and choices, and build the Stage with the same checks as the YAML and Python front ends.
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "cli_common.hpp"
#include "slampost/pipeline/stage.hpp"

namespace slampost::cli {

/// What the generated options hold after parsing: the text of every option given, by
/// parameter name.
struct StageOptions {
  std::map<std::string, std::string> text;  ///< options given (a flag: "true")
  std::map<std::string, bool> flags;        ///< storage of the flags
  std::map<std::string, CLI::Option*> options;
  std::map<std::string, std::vector<std::string>> owners;  ///< the types that have each
};

/// The upsampler words of `upsample --method` and `process --upsample`: "none" (PCL's NONE, the
/// stage mls-smoothing) and every upsampler stage of the registry.
std::vector<std::string> upsampler_methods();

/// "--min-neighbors" for "min_neighbors".
std::string option_name(std::string_view param);

/// Adds an option for every parameter of `type` that a command line can set and `o` does not
/// have yet (a parameter several types share gets one option, described by the first).
void add_stage_options(CLI::App* app, const pipeline::StageType& type, StageOptions& o);

/// After add_stage_options for several types: the help of every option that not all of them
/// have names the ones that do ("(sample-local-plane)").
void name_owners(StageOptions& o, std::size_t types);

/// The stage of type `type` with every option given set (each checked as Stage::set checks, a
/// problem named by its option: "--k: 0 is outside [1, 1000]"); an option given that `type`
/// does not have is a ParameterError ("--step does not apply to --method none").
pipeline::Stage stage_from_options(std::string_view type, const StageOptions& o,
                                   const std::string& what);

/// The value of a parameter from its command-line text (numbers as strict decimals, lengths
/// as a number or Nx, flags true / false, words as they are).
pipeline::ParamValue value_from_text(const pipeline::ParamSpec& p, const std::string& text,
                                     const std::string& flag);

/// Every parameter value of the stage as `filter` and `upsample` report it (--json's
/// "parameters"): lengths in map units as the stage resolved them, with their text under
/// NAME_arg; the pipeline-only ones left out.
json stage_parameters_json(const pipeline::Stage& s, const pipeline::StageResult& r);

}  // namespace slampost::cli
