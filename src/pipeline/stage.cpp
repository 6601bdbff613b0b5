// The stage registry: every stage type, its parameters with types, defaults and ranges, and the
// checks and accessors of a Stage. Running a stage is in stage_run.cpp.
#include "slampost/pipeline/stage.hpp"

#include <cmath>
#include <sstream>

#include "slampost/core/error.hpp"
#include "stage_detail.hpp"

namespace slampost::pipeline {

namespace {

constexpr double kHuge = 1e12;

ParamSpec integer(std::string name, double fallback, double lo, double hi, std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Integer;
  p.fallback = fallback;
  p.min = lo;
  p.max = hi;
  p.help = std::move(help);
  return p;
}
ParamSpec number(std::string name, double fallback, double lo, double hi, std::string help) {
  ParamSpec p = integer(std::move(name), fallback, lo, hi, std::move(help));
  p.type = ParamType::Number;
  return p;
}
/// A length; `positive`: > 0, else >= 0.
ParamSpec length(std::string name, search::Length fallback, bool positive, std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Length;
  p.fallback = fallback;
  p.min = 0;
  p.above_min = positive;
  p.max = kHuge;
  p.help = std::move(help);
  return p;
}
ParamSpec flag(std::string name, bool fallback, std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Flag;
  p.fallback = fallback;
  p.help = std::move(help);
  return p;
}
ParamSpec choice(std::string name, std::string fallback, std::vector<std::string> choices,
                 std::string help) {
  ParamSpec p;
  p.name = std::move(name);
  p.type = ParamType::Choice;
  p.fallback = std::move(fallback);
  p.choices = std::move(choices);
  p.help = std::move(help);
  return p;
}
ParamSpec text(std::string name, std::string fallback, std::string help) {
  ParamSpec p = choice(std::move(name), std::move(fallback), {}, std::move(help));
  p.type = ParamType::Text;
  return p;
}

ParamSpec duplicates() {
  return choice("duplicates", "keep", {"keep", "merge"},
                "exact duplicate positions: keep (PCL) or merge (collapse to the first copy)");
}

/// The edge-trim and free-space parameters every upsampler has (stage_run.cpp: drop_edges,
/// drop_free_space).
std::vector<ParamSpec> free_space_params() {
  return {length("smooth_radius", {0.0, true}, false,
                 "first move every input point onto its own MLS surface over this radius "
                 "(order 2; a point with too few neighbours stays): the upsampler, the edge trim, "
                 "free space and keep_input then use the smoothed points; 0: off"),
          flag("keep_input", false,
               "also output every input point unchanged (after the trim and free space), so "
               "that no map point the filters kept is lost"),
          flag("trim_edges", false,
               "drop outputs past the edge of the input's surface: fewer than 3 input points "
               "within edge_radius, or their centroid more than edge_offset x edge_radius away "
               "(extrapolation, not interpolation)"),
          length("edge_radius", {8.0, true}, true, "neighbourhood of the edge test"),
          number("edge_offset", 0.45, 0, 1,
                 "largest centroid offset kept, a share of edge_radius (0.42: a straight edge)"),
          flag("free_space", false,
               "drop outputs that the rays from the keyframes to the input's points pass through "
               "(space the camera looked through; needs the keyframes)"),
          length("free_space_tolerance", {0.5, true}, true,
                 "a ray passes through outputs within this of it"),
          length("free_space_margin", {4.0, true}, false,
                 "each ray stops this far before the input point it observed"),
          integer("free_space_min_rays", 1, 1, 1000000, "rays through an output that drop it"),
          flag("skip_without_keyframes", false,
               "without keyframes: no free_space (reported) instead of failing")};
}

/// The parameters every upsampler has, then the method's own.
std::vector<ParamSpec> mls_params_of(std::vector<ParamSpec> own) {
  std::vector<ParamSpec> v{
      length("search_radius", {8.0, true}, true, "R: neighbourhood and weight scale"),
      integer("order", 2, 0, 3, "polynomial order (0, 1: plane only)"),
      integer("min_neighbors", 3, 3, 1000000,
              "points within R (itself included) a fit needs; fewer: no outputs from it (PCL: 3)"),
      choice("projection", "simple", {"none", "simple", "orthogonal"}, "projection onto the fit")};
  v.insert(v.end(), own.begin(), own.end());
  const std::vector<ParamSpec> guards{
      number("max_points", 20'000'000, 1, 1e9, "refuse (or with cap, thin to) more outputs"),
      flag("cap", false, "thin the output evenly to max_points instead of failing"),
      choice("unfitted", "drop", {"drop", "keep"},
             "points with too few neighbours for a fit: drop (PCL) or keep unchanged"),
      text("margin", "auto",
           "drop outputs outside the input's box grown by this: auto (R), off, "
           "a length or Nx"),
      text("max_height", "auto",
           "heights above this fall back to the plane: auto (R), off, a length or Nx"),
      flag("normals", false, "output normals and a curvature attribute"),
      length("refine_radius", {0.0, true}, false,
             "then move every output onto the MLS surface of the input fitted at the output "
             "itself (order and min_neighbors as above, over this radius): a hole is "
             "interpolated from all its sides; 0: off"),
      integer("refine_iterations", 1, 1, 10, "refine projections in a row"),
      length("max_distance", {0.0, true}, false,
             "then drop outputs farther than this from every input point; 0: off")};
  v.insert(v.end(), guards.begin(), guards.end());
  const std::vector<ParamSpec> fs = free_space_params();
  v.insert(v.end(), fs.begin(), fs.end());
  return v;
}

std::vector<StageType> make_registry() {
  std::vector<StageType> t;
  t.push_back({"statistical",
               StageRole::Filter,
               "statistical outlier removal (PCL semantics): drop points whose mean distance to "
               "their k nearest neighbours exceeds mean + std * sigma",
               {integer("k", 50, 1, 1000, "neighbours per point, the point itself excluded"),
                number("std", 1.0, -1e6, 1e6, "std-dev multiplier h"), duplicates(),
                flag("negative", false, "keep the outliers instead")},
               false});
  t.push_back({"radius",
               StageRole::Filter,
               "radius outlier removal (PCL semantics): keep points with at least min_neighbors "
               "other points within radius",
               {length("radius", {3.0, true}, true, "search radius"),
                integer("min_neighbors", 4, 0, 1000000, "other points required within radius"),
                duplicates(), flag("negative", false, "keep the outliers instead")},
               false});
  t.push_back({"trajectory-distance",
               StageRole::Filter,
               "drop points farther than max_distance from every keyframe position",
               {length("max_distance", {50.0, true}, false, "D")},
               true});
  t.push_back({"observations",
               StageRole::Filter,
               "keep points observed at least min times (per-point observation attribute)",
               {number("min", 2, 0, 1e9, "minimum observation count"),
                text("attribute", "", "attribute holding the count (\"\": observations)")},
               false});
  t.push_back(
      {"viewing-distance",
       StageRole::Filter,
       "drop points farther than max_distance from the keyframe that observed them",
       {length("max_distance", {50.0, true}, false, "D"),
        text("attribute", "", "attribute holding the keyframe index (\"\": first_keyframe)")},
       true});
  t.push_back(
      {"visibility",
       StageRole::Filter,
       "drop points that the rays from the keyframes to other points pass through (space the "
       "camera looked through cannot be solid)",
       {length("tolerance", {0.5, true}, true, "a ray passes through points within this of it"),
        length("margin", {4.0, true}, false, "each ray stops this far before its own point"),
        integer("min_rays", 2, 1, 1000000, "rays through a point that remove it"),
        length("support_radius", {3.0, true}, true, "radius of a ray's support"),
        integer("support_neighbors", 4, 0, 1000000,
                "only points with this many others within support_radius cast carving rays"),
        text("attribute", "",
             "attribute holding the observing keyframe (\"\": first_keyframe; without it, the "
             "nearest keyframe)"),
        flag("skip_without_keyframes", false,
             "without keyframes: skip (and report) instead of failing")},
       true});
  t.push_back({"trajectory-clearance",
               StageRole::Filter,
               "drop points closer than clearance to the keyframe path (an empty tube), or, "
               "with robot, inside the robot's body along the path it flew",
               {length("clearance", {3.0, true}, false, "C"),
                flag("robot", false,
                     "clear the robot's body (the robot section, measured on the OctoMap's cells, "
                     "with the planner's padding) "
                     "along the flown path (the ground truth when given): clearance unused"),
                flag("after_upsampling", true,
                     "apply the same resolved clearance again after every later upsampler"),
                flag("skip_without_keyframes", false,
                     "without keyframes: skip (and report) instead of failing")},
               true});
  t.push_back({"mls-smoothing", StageRole::Upsampler,
               "MLS smoothing: every fitted point projected onto its surface (PCL method NONE)",
               mls_params_of({}), false});
  t.push_back({"sample-local-plane", StageRole::Upsampler,
               "MLS upsampling: a grid of samples on each point's local plane, projected",
               mls_params_of({length("upsampling_radius", {1.5, true}, true, "disc radius a"),
                              length("step", {0.5, true}, true, "grid step s")}),
               false});
  t.push_back({"random-uniform-density", StageRole::Upsampler,
               "MLS upsampling: random samples in each point's disc up to a density",
               mls_params_of({integer("density", 100, 1, 1e8, "desired points within R"),
                              integer("seed", 0, 0, 9e15, "seed of the samples")}),
               false});
  t.push_back({"voxel-grid-dilation", StageRole::Upsampler,
               "MLS upsampling: the voxels of the input dilated, each voxel's corner projected",
               mls_params_of({length("voxel_size", {1.0, true}, true, "voxel edge"),
                              integer("iterations", 3, 0, 1000, "dilation passes")}),
               false});
  std::vector<ParamSpec> surface{
      integer("depth", 9, 1, 16, "Poisson octree depth"),
      number("scale", 1.1, 1, 100, "reconstruction box / the input's bounding box"),
      integer("normal_neighbors", 20, 3, 1000, "points per normal fit"),
      number("density_quantile", 0.05, 0, 0.99, "trim vertices below this density quantile"),
      length("max_distance", {2.0, true}, true, "trim vertices farther from every input point"),
      length("spacing", {0.5, true}, true, "spacing of the output samples"),
      number("max_points", 20'000'000, 1, 1e9, "at most this many samples (the spacing grows)")};
  const std::vector<ParamSpec> fs = free_space_params();
  surface.insert(surface.end(), fs.begin(), fs.end());
  t.push_back({"surface", StageRole::Upsampler,
               "screened Poisson surface (Open3D) with normals toward the observing keyframes, "
               "trimmed by density and distance to the input, sampled uniformly",
               surface, false});
  return t;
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
      if (p.name == "margin" || p.name == "max_height") {
        if (*s == "auto" || *s == "off") return "";
        try {
          const search::Length l = search::parse_length(*s, p.name.c_str());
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

double LengthBase::resolve(const search::Length& l, std::string_view what) {
  if (!l.relative) return l.value;
  if (std::isnan(sp_)) sp_ = cloud_ ? search::compute_spacing(*cloud_, par_).median : 0.0;
  if (!(sp_ > 0))
    throw InputError(std::string(what) +
                     ": the median spacing of the input is 0 (too few or coincident points): "
                     "give the length in map units instead of Nx");
  return l.resolve(sp_);
}

}  // namespace slampost::pipeline
