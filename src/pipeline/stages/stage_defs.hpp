#pragma once
// Internal to src/pipeline: what a stage's file (src/pipeline/stages/<name>.cpp) uses to define
// its stage type: the parameter builders, the helpers its runner shares, and the list of
// stages (list.hpp) that stage.cpp makes the registry of.
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include "slampost/pipeline/stage.hpp"

namespace slampost::pipeline::stages {

inline constexpr double kHuge = 1e12;

ParamSpec integer(std::string name, double fallback, double lo, double hi, std::string help);
ParamSpec number(std::string name, double fallback, double lo, double hi, std::string help);
/// A length; `positive`: > 0, else >= 0.
ParamSpec length(std::string name, search::Length fallback, bool positive, std::string help);
ParamSpec flag(std::string name, bool fallback, std::string help);
ParamSpec choice(std::string name, std::string fallback, std::vector<std::string> choices,
                 std::string help);
ParamSpec text(std::string name, std::string fallback, std::string help);
/// A stage type with these fields, the hooks empty (set them after).
StageType stage_type_of(std::string name, StageRole role, std::string summary,
                        std::vector<ParamSpec> params, bool needs_keyframes);
/// `p` with pipeline_only set (process and the sweep only; no command-line option).
ParamSpec pipeline_only(ParamSpec p);

/// The duplicates choice of the PCL filters (keep | merge) and its value.
ParamSpec duplicates();
filters::Duplicates duplicates_of(const Stage& s);

/// The statistical and radius filters with PCL's semantics (duplicates kept, not negated) are
/// answered from the sweep's shared pass `pass`; other settings run.
SharedPass pcl_shared_pass(const Stage& s, SharedPass pass);

/// skip_without_keyframes of a filter that needs keyframes.
ParamSpec skip_without_keyframes(const char* help);
/// The keyframes of a stage that needs them: a ParameterError naming the stage without.
const Trajectory& keyframes_of(const Stage& s, const StageContext& ctx);
/// A filter with skip_without_keyframes and no keyframes: every point kept, the warning `what`
/// stays. Returns whether it was skipped.
bool skipped_without_keyframes(const Stage& s, const PointCloud& cloud, const StageContext& ctx,
                               const std::string& what, StageResult& r);

/// The length parameter `name` of `s` in map units (through `base`).
double resolved(const Stage& s, const char* name, LengthBase& base);

/// The parameters every upsampler has after its own (edge trim, free space, keep_input,
/// smooth_radius; run by stage_run.cpp for every upsampler).
std::vector<ParamSpec> free_space_params();

/// printf into a std::string (the warnings' wording).
template <class... A>
std::string format(const char* f, A... a) {
  char b[320];
  std::snprintf(b, sizeof b, f, a...);
  return b;
}

// One function per stage, each in its own file (list.hpp).
#define SLAMPOST_STAGE(function) StageType function();
#include "list.hpp"
#undef SLAMPOST_STAGE

}  // namespace slampost::pipeline::stages
