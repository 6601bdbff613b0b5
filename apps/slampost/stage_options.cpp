// The generated stage options (stage_options.hpp).
#include "stage_options.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <type_traits>
#include <variant>

#include "slampost/core/error.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::cli {

using pipeline::ParamSpec;
using pipeline::ParamType;
using pipeline::ParamValue;

std::vector<std::string> upsampler_methods() {
  std::vector<std::string> v{"none"};
  for (const auto& t : pipeline::stage_types())
    if (t.role == pipeline::StageRole::Upsampler) v.push_back(t.name);
  return v;
}

std::string option_name(std::string_view param) {
  std::string s = "--" + std::string(param);
  std::replace(s.begin(), s.end(), '_', '-');
  return s;
}

namespace {

std::string default_text(const ParamSpec& p) {
  const std::string v = pipeline::value_yaml(p, p.fallback);
  return v == "\"\"" ? "" : " (default " + v + ")";
}

double strict_number(const std::string& t, bool integral, const std::string& flag) {
  // Decimal digits only: no hex, no inf / nan, no 2^64 (README, "The tool").
  const bool ok =
      !t.empty() &&
      t.find_first_not_of(integral ? "+-0123456789" : "+-0123456789.eE") == std::string::npos;
  char* end = nullptr;
  const double x = ok ? std::strtod(t.c_str(), &end) : 0.0;
  if (!ok || end != t.c_str() + t.size() || !std::isfinite(x))
    throw ParameterError(flag + ": expected " + (integral ? "an integer" : "a number") + ", got '" +
                         t + "'");
  return x;
}

}  // namespace

ParamValue value_from_text(const ParamSpec& p, const std::string& t, const std::string& flag) {
  switch (p.type) {
    case ParamType::Integer:
      return strict_number(t, true, flag);
    case ParamType::Number:
      return strict_number(t, false, flag);
    case ParamType::Length:
      return search::parse_length(t, flag.c_str());
    case ParamType::Flag:
      if (t == "true") return true;
      if (t == "false") return false;
      throw ParameterError(flag + ": expected true or false, got '" + t + "'");
    case ParamType::Choice:
    case ParamType::Text:
      return t;
  }
  return t;
}

void add_stage_options(CLI::App* app, const pipeline::StageType& type, StageOptions& o) {
  for (const ParamSpec& p : type.params) {
    if (p.pipeline_only) continue;
    o.owners[p.name].push_back(type.name);
    if (o.options.count(p.name)) continue;
    const std::string flag = option_name(p.name);
    std::string help = p.help;
    if (!help.empty())
      help[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(help[0])));
    CLI::Option* opt = nullptr;
    if (p.type == ParamType::Flag && !std::get<bool>(p.fallback)) {
      opt = app->add_flag(flag, o.flags[p.name], help);
    } else {
      auto* text = &o.text;
      const std::string name = p.name;
      opt = app->add_option_function<std::string>(
          flag, [text, name](const std::string& v) { (*text)[name] = v; },
          help + default_text(p) +
              (p.type == ParamType::Length ? "; a length or Nx (N x the median spacing)" : ""));
      if (p.type == ParamType::Choice) opt->check(CLI::IsMember(p.choices));
    }
    o.options[p.name] = opt;
  }
}

void name_owners(StageOptions& o, std::size_t types) {
  for (auto& [name, opt] : o.options) {
    const std::vector<std::string>& own = o.owners[name];
    if (own.size() == types) continue;
    std::string list;
    for (const auto& t : own) list += (list.empty() ? "" : ", ") + t;
    opt->description(opt->get_description() + " (" + list + ")");
  }
}

pipeline::Stage stage_from_options(std::string_view type, const StageOptions& o,
                                   const std::string& what) {
  pipeline::Stage s = pipeline::make_stage(type, "command line");
  const pipeline::StageType& t = s.spec();
  for (const auto& entry : o.options) {
    const std::string& name = entry.first;  // not a structured binding: clang 14 cannot capture one
    const auto& opt = entry.second;
    if (opt->count() == 0) continue;
    const auto it = std::find_if(t.params.begin(), t.params.end(),
                                 [&](const ParamSpec& p) { return p.name == name; });
    const std::string flag = option_name(name);
    if (it == t.params.end() || it->pipeline_only)
      throw ParameterError(flag + " does not apply to " + what);
    const auto f = o.flags.find(name);
    const ParamValue v = f != o.flags.end() && it->type == ParamType::Flag
                             ? ParamValue(f->second)
                             : value_from_text(*it, o.text.at(name), flag);
    set_stage_option(s, name.c_str(), flag.c_str(), v);
  }
  pipeline::validate(s);
  return s;
}

/// Every parameter value of the stage as the command reports it: lengths in map units, with the
/// text given (or the default's) under NAME_arg.
json stage_parameters_json(const pipeline::Stage& s, const pipeline::StageResult& r) {
  json j;
  const auto& params = s.spec().params;
  for (std::size_t i = 0; i < params.size(); ++i) {
    const std::string& n = params[i].name;
    if (params[i].pipeline_only || n == "skip_without_keyframes") continue;
    std::visit(
        [&](const auto& v) {
          using T = std::decay_t<decltype(v)>;
          if constexpr (std::is_same_v<T, search::Length>) {
            for (const auto& [k, x] : r.parameters)
              if (k == n) j[n] = x;
            j[n + "_arg"] = pipeline::value_yaml(params[i], v);
          } else if constexpr (std::is_same_v<T, double>) {
            if (params[i].type == pipeline::ParamType::Integer)
              j[n] = static_cast<long long>(v);
            else
              j[n] = v;
          } else {
            j[n] = v;
          }
        },
        s.values[i]);
  }
  if (r.median_spacing > 0) j["median_spacing"] = r.median_spacing;
  return j;
}

}  // namespace slampost::cli
