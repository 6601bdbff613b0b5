// The stage registry: the stage types of src/pipeline/stages/ (one file each, listed in
// stages/list.hpp), and the checks and accessors of a Stage. Running a stage is in
// stage_run.cpp.
#include "slampost/pipeline/stage.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "slampost/core/error.hpp"
#include "stage_detail.hpp"
#include "stages/stage_defs.hpp"

namespace slampost::pipeline {

namespace {

std::vector<StageType> make_registry() {
#define SLAMPOST_STAGE(function) stages::function(),
  return {
#include "stages/list.hpp"
  };
#undef SLAMPOST_STAGE
}

std::string names_of(const std::vector<StageType>& types) {
  std::string s;
  for (const auto& t : types) s += (s.empty() ? "" : ", ") + t.name;
  return s;
}

std::string number_text(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

}  // namespace

const std::vector<StageType>& stage_types() {
  static const std::vector<StageType> registry = make_registry();
  return registry;
}

std::string upsampler_type(std::string_view method) {
  return method == "none" ? std::string("mls-smoothing") : std::string(method);
}

upsample::Method upsampler_method(std::string_view type) {
  if (stage_type(type).role != StageRole::Upsampler)
    throw ParameterError(std::string(type) + " is not an upsampler");
  return type == "mls-smoothing" ? upsample::Method::None : upsample::method_from_string(type);
}

const StageType& stage_type(std::string_view name) {
  for (const auto& t : stage_types())
    if (t.name == name) return t;
  throw ParameterError("unknown stage '" + std::string(name) +
                       "' (allowed: " + names_of(stage_types()) + ")");
}

SharedPass shared_pass(const Stage& s) {
  const StageType& t = s.spec();
  return t.shared_pass ? t.shared_pass(s) : SharedPass::None;
}

bool repeats_after_upsampling(const Stage& s, const Trajectory& keyframes) {
  const StageType& t = s.spec();
  return t.repeats_after_upsampling && t.repeats_after_upsampling(s, keyframes);
}

namespace detail {

std::size_t param_index(const StageType& t, std::string_view name) {
  for (std::size_t i = 0; i < t.params.size(); ++i)
    if (t.params[i].name == name) return i;
  std::string allowed;
  for (const auto& p : t.params) allowed += (allowed.empty() ? "" : ", ") + p.name;
  throw ParameterError(t.name + ": unknown parameter '" + std::string(name) +
                       "' (allowed: " + allowed + ")");
}

}  // namespace detail

std::string check_value(const ParamSpec& p, const ParamValue& v) {
  auto range = [&](double x, const std::string& shown) -> std::string {
    if (!std::isfinite(x)) return "expected a finite number, got " + shown;
    if (p.above_min && !(x > p.min)) return "must be > " + number_text(p.min) + ", got " + shown;
    if (!(x >= p.min && x <= p.max))
      return shown + " is outside [" + number_text(p.min) + ", " + number_text(p.max) + "]";
    return "";
  };
  switch (p.type) {
    case ParamType::Integer:
    case ParamType::Number: {
      const double* x = std::get_if<double>(&v);
      if (!x) return "expected a number";
      if (p.type == ParamType::Integer && std::isfinite(*x) && *x != std::floor(*x))
        return "expected an integer, got " + number_text(*x);
      return range(*x, number_text(*x));
    }
    case ParamType::Length: {
      const search::Length* l = std::get_if<search::Length>(&v);
      if (!l) return "expected a length (a number or Nx)";
      return range(l->value, number_text(l->value) + (l->relative ? "x" : ""));
    }
    case ParamType::Flag:
      return std::holds_alternative<bool>(v) ? "" : "expected true or false";
    case ParamType::Choice: {
      const std::string* s = std::get_if<std::string>(&v);
      if (!s) return "expected one of the words listed";
      for (const auto& c : p.choices)
        if (*s == c) return "";
      std::string list;
      for (const auto& c : p.choices) list += (list.empty() ? "" : ", ") + c;
      return "'" + *s + "' is not one of: " + list;
    }
    case ParamType::Text: {
      const std::string* s = std::get_if<std::string>(&v);
      if (!s) return "expected a text";
      if (p.name == "margin" || p.name == "max_height" || p.name == "target_spacing") {
        if (*s == "auto" || *s == "off") return "";
        try {
          const search::Length l = search::parse_length(*s, p.name.c_str());
          if (p.name == "target_spacing" && !(l.value > 0)) return "must be > 0, got " + *s;
          if (!(l.value >= 0)) return "must be >= 0, got " + *s;
        } catch (const ParameterError&) {
          return "expected auto, off, a length or Nx, got '" + *s + "'";
        }
      }
      return "";
    }
  }
  return "";
}

const ParamValue& Stage::value(std::string_view name) const {
  const StageType& t = spec();
  const std::size_t i = detail::param_index(t, name);
  if (i >= values.size()) throw ParameterError(where + ": " + type + ": incomplete stage");
  return values[i];
}

double Stage::number(std::string_view name) const {
  if (const double* x = std::get_if<double>(&value(name))) return *x;
  throw ParameterError(type + "." + std::string(name) + " is not a number");
}
int Stage::integer(std::string_view name) const {
  return static_cast<int>(number(name));
}
search::Length Stage::length(std::string_view name) const {
  if (const auto* l = std::get_if<search::Length>(&value(name))) return *l;
  throw ParameterError(type + "." + std::string(name) + " is not a length");
}
bool Stage::flag(std::string_view name) const {
  if (const bool* b = std::get_if<bool>(&value(name))) return *b;
  throw ParameterError(type + "." + std::string(name) + " is not a flag");
}
const std::string& Stage::text(std::string_view name) const {
  if (const auto* s = std::get_if<std::string>(&value(name))) return *s;
  throw ParameterError(type + "." + std::string(name) + " is not a text");
}

void Stage::set(std::string_view name, ParamValue v) {
  const StageType& t = spec();
  const std::size_t i = detail::param_index(t, name);
  const std::string problem = check_value(t.params[i], v);
  if (!problem.empty())
    throw ParameterError(where + ": " + type + "." + std::string(name) + ": " + problem);
  if (values.size() < t.params.size()) values.resize(t.params.size());
  values[i] = std::move(v);
}

Stage make_stage(std::string_view type, std::string where) {
  const StageType& t = stage_type(type);
  Stage s;
  s.type = t.name;
  s.where = std::move(where);
  for (const auto& p : t.params) s.values.push_back(p.fallback);
  return s;
}

void validate(const Stage& s) {
  const StageType& t = s.spec();
  if (s.values.size() != t.params.size())
    throw ParameterError(s.where + ": " + s.type + ": expected " + std::to_string(t.params.size()) +
                         " parameter values, got " + std::to_string(s.values.size()));
  for (std::size_t i = 0; i < t.params.size(); ++i) {
    const std::string problem = check_value(t.params[i], s.values[i]);
    if (!problem.empty())
      throw ParameterError(s.where + ": " + s.type + "." + t.params[i].name + ": " + problem);
  }
}

std::string describe(const Stage& s) {
  const StageType& t = s.spec();
  std::string d = s.type;
  const char* sep = " ";
  for (std::size_t i = 0; i < t.params.size() && i < s.values.size(); ++i) {
    if (s.values[i] == t.params[i].fallback) continue;
    std::string v;
    if (const double* x = std::get_if<double>(&s.values[i])) v = number_text(*x);
    if (const auto* l = std::get_if<search::Length>(&s.values[i]))
      v = number_text(l->value) + (l->relative ? "x" : "");
    if (const bool* b = std::get_if<bool>(&s.values[i])) v = *b ? "true" : "false";
    if (const auto* w = std::get_if<std::string>(&s.values[i])) v = *w;
    d += sep + t.params[i].name + " " + v;
    sep = ", ";
  }
  return d;
}

namespace {
std::string shortest(double v) {
  char b[40];
  if (v == std::floor(v) && std::fabs(v) < 1e15) {
    std::snprintf(b, sizeof b, "%.0f", v);
    return b;
  }
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(b, sizeof b, "%.*g", digits, v);
    if (std::strtod(b, nullptr) == v) break;
  }
  return b;
}
}  // namespace

std::string value_yaml(const ParamSpec&, const ParamValue& v) {
  if (const double* x = std::get_if<double>(&v)) return shortest(*x);
  if (const auto* l = std::get_if<search::Length>(&v))
    return shortest(l->value) + (l->relative ? "x" : "");
  if (const bool* b = std::get_if<bool>(&v)) return *b ? "true" : "false";
  const std::string& w = std::get<std::string>(v);
  return w.empty() ? "\"\"" : w;
}

std::string stage_yaml(const Stage& s) {
  const StageType& t = s.spec();
  std::string params;
  for (std::size_t i = 0; i < t.params.size() && i < s.values.size(); ++i)
    if (!(s.values[i] == t.params[i].fallback))
      params += (params.empty() ? "" : ", ") + t.params[i].name + ": " +
                value_yaml(t.params[i], s.values[i]);
  return params.empty() ? s.type : s.type + ": {" + params + "}";
}

std::string chain_yaml(const std::vector<Stage>& chain) {
  if (chain.empty()) return "chain: []\n";
  std::string y = "chain:\n";
  for (const Stage& s : chain) y += "  - " + stage_yaml(s) + "\n";
  return y;
}

double LengthBase::spacing() {
  if (std::isnan(sp_)) sp_ = cloud_ ? search::compute_spacing(*cloud_, par_).median : 0.0;
  return sp_ > 0 ? sp_ : 0.0;
}

double LengthBase::resolve(const search::Length& l, std::string_view what) {
  if (!l.relative) return l.value;
  if (!(spacing() > 0))
    throw InputError(std::string(what) +
                     ": the median spacing of the input is 0 (too few or coincident points): "
                     "give the length in map units instead of Nx");
  return l.resolve(sp_);
}

}  // namespace slampost::pipeline
