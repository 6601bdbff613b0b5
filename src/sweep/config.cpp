// The sweep file: datasets, the chain of slots (or the older filters + upsample form), evaluate,
// align, objective. Every problem is a ParameterError naming source:line:column before any work.
#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "../pipeline/stage_detail.hpp"
#include "../pipeline/yaml_util.hpp"
#include "common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/sim/simulator.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::pipeline {

using namespace detail;

// ---------------------------------------------------------------- labels

namespace {

std::string value_text(const ParamSpec& p, const ParamValue& v) {
  switch (p.type) {
    case ParamType::Integer:
      return std::to_string(static_cast<long long>(std::get<double>(v)));
    case ParamType::Number:
      return num(std::get<double>(v));
    case ParamType::Length:
      return len_text(std::get<search::Length>(v));
    case ParamType::Flag:
      return std::get<bool>(v) ? "true" : "false";
    default:
      return std::get<std::string>(v);
  }
}

bool same_value(const ParamValue& a, const ParamValue& b) {
  if (a.index() != b.index()) return false;
  if (const auto* x = std::get_if<search::Length>(&a)) return *x == std::get<search::Length>(b);
  return a == b;
}

/// The name a parameter shows under in labels (StageType::short_names), else its own.
std::string short_name(const StageType& t, const std::string& param) {
  for (const auto& [name, shown] : t.short_names)
    if (name == param) return shown;
  return param;
}

/// The parameters every label of the type shows (StageType::label_params, else the first).
std::vector<std::string> main_params(const StageType& t) {
  if (!t.label_params.empty()) return t.label_params;
  return {t.params.front().name};
}

}  // namespace

std::string sweep_label(const Stage& stage) {
  const StageType& t = stage.spec();
  const std::vector<std::string> main = main_params(t);
  std::string s;
  auto add = [&](std::size_t i) {
    s += (s.empty() ? "" : ";") + short_name(t, t.params[i].name) + "=" +
         value_text(t.params[i], stage.values[i]);
  };
  for (const auto& m : main) add(param_index(t, m));
  for (std::size_t i = 0; i < t.params.size(); ++i)
    if (std::find(main.begin(), main.end(), t.params[i].name) == main.end() &&
        !same_value(stage.values[i], t.params[i].fallback))
      add(i);
  return s;
}

std::string SweepChoice::method() const {
  return stage ? stage->type : "none";
}
std::string SweepChoice::label() const {
  return stage ? sweep_label(*stage) : "-";
}

// ---------------------------------------------------------------- value lists

namespace {

/// A range {from, to, step} of numbers (to inclusive, to 1e-9 of a step; values rounded to 1e-10,
/// or to integers for `integral`).
std::vector<double> number_range(const Ctx& c, const YAML::Node& n, const std::string& key,
                                 double lo, double hi, bool integral) {
  keys(c, n, key, {"from", "to", "step"});
  for (const char* k : {"from", "to", "step"})
    if (!n[k]) c.fail(n, key + ": a range needs from, to and step");
  const double a = number(c, n["from"], key + ".from", lo, hi);
  const double b = number(c, n["to"], key + ".to", lo, hi);
  const double s = number(c, n["step"], key + ".step", 1e-12, 1e12);
  if (b < a) c.fail(n["to"], key + ": to must be >= from");
  const double count = std::floor((b - a) / s + 1e-9) + 1;
  if (!(count <= 1e6)) c.fail(n, key + ": more than 1,000,000 values");
  std::vector<double> v;
  for (std::size_t i = 0; i < static_cast<std::size_t>(count); ++i) {
    const double x = a + static_cast<double>(i) * s;
    v.push_back(integral ? std::round(x) : std::round(x * 1e10) / 1e10);
  }
  return v;
}

/// A range {from: 2x, to: 6x, step: 0.5x} of lengths (all relative or all absolute).
std::vector<search::Length> length_range(const Ctx& c, const YAML::Node& n,
                                         const std::string& key) {
  keys(c, n, key, {"from", "to", "step"});
  for (const char* k : {"from", "to", "step"})
    if (!n[k]) c.fail(n, key + ": a range needs from, to and step");
  const auto a = length(c, n["from"], key + ".from"), b = length(c, n["to"], key + ".to"),
             s = length(c, n["step"], key + ".step");
  if (a.relative != b.relative || a.relative != s.relative)
    c.fail(n, key + ": from, to and step must all be multiples of the spacing (Nx) or all lengths");
  if (!(s.value > 0)) c.fail(n["step"], key + ".step must be > 0");
  if (b.value < a.value) c.fail(n["to"], key + ": to must be >= from");
  const double count = std::floor((b.value - a.value) / s.value + 1e-9) + 1;
  if (!(count <= 1e6)) c.fail(n, key + ": more than 1,000,000 values");
  std::vector<search::Length> v;
  for (std::size_t i = 0; i < static_cast<std::size_t>(count); ++i)
    v.push_back(
        {std::round((a.value + static_cast<double>(i) * s.value) * 1e10) / 1e10, a.relative});
  return v;
}

/// The values of one parameter: a value, a list [a, b, ...] or a range {from, to, step}.
std::vector<ParamValue> values_of(const Ctx& c, const YAML::Node& n, const ParamSpec& p,
                                  const std::string& key) {
  std::vector<ParamValue> v;
  if (n.IsMap()) {
    if (p.type == ParamType::Integer || p.type == ParamType::Number)
      for (double x : number_range(c, n, key, p.min, p.max, p.type == ParamType::Integer))
        v.emplace_back(x);
    else if (p.type == ParamType::Length)
      for (const auto& x : length_range(c, n, key)) v.emplace_back(x);
    else
      c.fail(n, key + ": a range {from, to, step} needs a number or a length");
    for (const auto& x : v)
      if (const std::string e = check_value(p, x); !e.empty()) c.fail(n, key + ": " + e);
  } else if (n.IsSequence()) {
    if (n.size() == 0) c.fail(n, key + ": empty list");
    for (const auto& x : n) {
      if (!x.IsScalar()) c.fail(x, key + ": expected a value");
      v.push_back(parse_value(c, x, p, key));
    }
  } else {
    v.push_back(parse_value(c, n, p, key));
  }
  return v;
}

/// Every stage of one YAML stage item whose parameters may be lists or ranges: the product of
/// the axes, the type's first parameter outermost (docs/SWEEP.md). `only` limits the role.
std::vector<Stage> expand_stage(const Ctx& c, const YAML::Node& item, const std::string& prefix,
                                const std::optional<StageRole>& only = std::nullopt) {
  const auto [name_node, params] = stage_item(c, item, prefix);
  const std::string name = name_node.Scalar();
  std::vector<std::string> names;
  for (const auto& t : stage_types())
    if (!only || t.role == *only) names.push_back(t.name);
  choice(c, name_node, prefix, names);
  const StageType& type = stage_type(name);
  const std::string key = prefix + "." + name;
  std::vector<std::string> allowed;
  for (const auto& p : type.params) allowed.push_back(p.name);
  keys(c, params, key, allowed);
  std::vector<std::vector<ParamValue>> axes(type.params.size());
  for (std::size_t i = 0; i < type.params.size(); ++i) axes[i] = {type.params[i].fallback};
  double total = 1;
  for (const auto& kv : params) {
    const std::string k = kv.first.Scalar();
    const std::size_t i = param_index(type, k);
    axes[i] = values_of(c, kv.second, type.params[i], key + "." + k);
    total *= static_cast<double>(axes[i].size());
  }
  if (total > c.max_combinations)
    c.fail(item, key + ": " + num(total) + " settings, more than max_combinations (" +
                     num(c.max_combinations) + ")");
  // The sweep has no robot section: its clearance stages are tubes of a given clearance.
  if (name == "trajectory-clearance" && params["robot"] && params["robot"].IsScalar() &&
      params["robot"].Scalar() != "false")
    c.fail(params["robot"], key +
                                ".robot: the sweep has no robot (that is `slampost process`'s "
                                "robot section): give a clearance");
  std::vector<Stage> out;
  std::vector<std::size_t> at(axes.size(), 0);
  for (;;) {
    Stage s = make_stage(name, c.where(name_node));
    for (std::size_t i = 0; i < axes.size(); ++i) s.values[i] = axes[i][at[i]];
    validate(s);  // the rules that involve several parameters (names the stage's file:line)
    out.push_back(std::move(s));
    std::size_t i = axes.size();
    while (i > 0 && ++at[i - 1] == axes[i - 1].size()) at[--i] = 0;
    if (i == 0) break;
  }
  return out;
}

void add_stages(SweepSlot& slot, std::vector<Stage> stages) {
  for (auto& s : stages) slot.choices.push_back({std::move(s)});
}

/// A chain slot: a stage item (its axes are the alternatives) or {one-of: [none, item, ...]}.
SweepSlot parse_slot(const Ctx& c, const YAML::Node& n, std::size_t index) {
  SweepSlot slot;
  slot.where = c.where(n);
  const std::string prefix = "chain[" + std::to_string(index + 1) + "]";
  if (n.IsMap() && n.size() == 1 && n.begin()->first.Scalar() == "one-of") {
    const YAML::Node alts = n.begin()->second;
    if (!alts.IsSequence() || alts.size() == 0)
      c.fail(alts, prefix + ".one-of: expected a non-empty list [none, {stage: {...}}, ...]");
    for (const auto& a : alts) {
      if (a.IsScalar() && a.Scalar() == "none")
        slot.choices.push_back({});
      else
        add_stages(slot, expand_stage(c, a, prefix + ".one-of"));
    }
  } else if (n.IsScalar() && n.Scalar() == "none") {
    slot.choices.push_back({});
  } else {
    add_stages(slot, expand_stage(c, n, prefix));
  }
  return slot;
}

/// The older form: `filters: {statistical: {...}, radius: {...}}` (none first, statistical, then
/// radius) and `upsample: {sample-local-plane, random-uniform-density, voxel-grid-dilation,
/// max_points}` (none first, in that order).
void parse_legacy(const Ctx& c, const YAML::Node& root, SweepConfig& cfg) {
  SweepSlot f, u;
  f.choices.push_back({});
  u.choices.push_back({});
  f.where = u.where = c.where(root);
  if (const YAML::Node fs = root["filters"]) {
    f.where = c.where(fs);
    keys(c, fs, "filters", {"statistical", "radius"});
    // (each must be a mapping: expand_stage says so for anything else)
    if (const YAML::Node s = fs["statistical"]; s && s.IsMap() && !s["std"])
      c.fail(s, "filters.statistical: needs 'std' (the values of h)");
    if (const YAML::Node r = fs["radius"]; r && r.IsMap())
      for (const char* k : {"radius", "min_neighbors"})
        if (!r[k]) c.fail(r, std::string("filters.radius: needs '") + k + "'");
    for (const char* name : {"statistical", "radius"})
      if (const YAML::Node s = fs[name]) {
        YAML::Node item(YAML::NodeType::Map);
        item[name] = s;
        add_stages(f, expand_stage(c, item, "filters", StageRole::Filter));
      }
  }
  if (const YAML::Node us = root["upsample"]) {
    u.where = c.where(us);
    keys(c, us, "upsample",
         {"sample-local-plane", "random-uniform-density", "voxel-grid-dilation", "max_points"});
    for (const char* name : {"sample-local-plane", "random-uniform-density", "voxel-grid-dilation"})
      if (const YAML::Node m = us[name]) {
        YAML::Node item(YAML::NodeType::Map);
        item[name] = m;
        add_stages(u, expand_stage(c, item, "upsample", StageRole::Upsampler));
      }
    if (us["max_points"]) {
      const double mp = number(c, us["max_points"], "upsample.max_points", 1, 1e12);
      for (auto& ch : u.choices)
        if (ch.stage) ch.stage->set("max_points", mp);
    }
  }
  cfg.chain = {std::move(f), std::move(u)};
}

/// Column names: by the slot's roles, numbered from the second use on.
void name_columns(std::vector<SweepSlot>& chain) {
  std::map<std::string, int> used;
  for (std::size_t i = 0; i < chain.size(); ++i) {
    bool filters = false, upsamplers = false;
    for (const auto& ch : chain[i].choices)
      if (ch.stage) (ch.stage->role() == StageRole::Filter ? filters : upsamplers) = true;
    std::string col = "filter", params = "filter";
    if (upsamplers) col = filters ? "stage" : "upsampler", params = filters ? "stage" : "upsample";
    const int n = ++used[col];
    const std::string suffix = n > 1 ? std::to_string(i + 1) : "";
    chain[i].column = col + suffix;
    chain[i].params_column = params + suffix + "_params";
  }
}

DatasetSpec parse_dataset(const Ctx& c, const YAML::Node& d) {
  DatasetSpec s;
  s.where = c.where(d);
  if (!d.IsMap()) c.fail(d, "datasets: each entry is a mapping (preset: ... or map: ...)");
  keys(
      c, d, "datasets[]",
      {"preset", "seed", "segments", "obstacles", "map", "keyframes", "gt", "reference", "camera"});
  if (d["preset"]) {
    std::vector<std::string> names = sim::preset_names();
    s.preset = choice(c, d["preset"], "datasets.preset", names);
    if (d["seed"])
      s.seed = static_cast<std::uint64_t>(number(c, d["seed"], "datasets.seed", 0, 9e15));
    if (d["obstacles"]) {
      s.obstacles = boolean(c, d["obstacles"], "datasets.obstacles");
      if (s.obstacles && s.preset.starts_with("scan-"))
        c.fail(d["obstacles"],
               "datasets.obstacles: only the built-in scenes have them (not " + s.preset + ")");
    }
    if (d["segments"]) {
      s.segments.clear();
      const YAML::Node g = d["segments"];
      if (g.IsMap()) {
        for (double x : number_range(c, g, "datasets.segments", 0, 1e6, true))
          s.segments.push_back(static_cast<std::uint64_t>(x));
      } else if (g.IsSequence() || g.IsScalar()) {
        if (g.IsSequence() && g.size() == 0) c.fail(g, "datasets.segments: empty list");
        std::vector<YAML::Node> list;
        if (g.IsScalar()) list.push_back(g);
        for (const auto& x : g)
          if (g.IsSequence()) list.push_back(x);
        for (const auto& x : list)
          s.segments.push_back(
              static_cast<std::uint64_t>(integer(c, x, "datasets.segments", 0, 1000000)));
      } else {
        c.fail(g, "datasets.segments: expected a value, a list or {from, to, step}");
      }
    }
    for (const char* k : {"map", "keyframes", "gt", "reference", "camera"})
      if (d[k])
        c.fail(d[k], std::string("datasets: '") + k + "' cannot be used with 'preset'" +
                         (std::string(k) == "camera" ? " (a preset knows its camera)" : ""));
  } else if (d["map"]) {
    s.map = scalar(c, d["map"], "datasets.map");
    if (d["keyframes"]) s.keyframes = scalar(c, d["keyframes"], "datasets.keyframes");
    if (d["gt"]) s.groundtruth = scalar(c, d["gt"], "datasets.gt");
    if (d["reference"]) s.reference = scalar(c, d["reference"], "datasets.reference");
    if (d["camera"]) s.camera = scalar(c, d["camera"], "datasets.camera");
    if (!s.groundtruth.empty() && s.keyframes.empty())
      c.fail(d["gt"], "datasets: 'gt' needs 'keyframes' (the alignment uses them)");
    for (const char* k : {"seed", "segments", "obstacles"})
      if (d[k]) c.fail(d[k], std::string("datasets: '") + k + "' needs 'preset'");
  } else {
    c.fail(d, "datasets: each entry needs 'preset' or 'map'");
  }
  return s;
}

/// The sweep's tau: a value list as a parameter's (its values are all evaluated).
std::vector<double> sweep_taus(const Ctx& c, const YAML::Node& t) {
  const ParamSpec tau = [] {
    ParamSpec p;
    p.name = "tau";
    p.min = 1e-12;
    p.max = 1e12;
    return p;
  }();
  std::vector<double> taus;
  for (const auto& v : values_of(c, t, tau, "evaluate.tau")) taus.push_back(std::get<double>(v));
  return taus;
}

}  // namespace

SweepConfig parse_sweep_config(std::string_view yaml, std::string_view source) {
  Ctx c{std::string(source)};
  const YAML::Node root = load(c, yaml);
  SweepConfig cfg;
  cfg.source = c.source;
  if (!root.IsMap()) c.fail(root, "sweep: expected a mapping with 'datasets' and 'chain'");
  keys(c, root, "sweep",
       {"datasets", "chain", "filters", "upsample", "evaluate", "align", "objective",
        "max_combinations"});
  // First: it bounds what the chain may expand to.
  if (const YAML::Node m = root["max_combinations"])
    c.max_combinations = integer(c, m, "max_combinations", 1, 100'000'000);
  cfg.max_combinations = static_cast<std::size_t>(c.max_combinations);
  const YAML::Node ds = root["datasets"];
  if (!ds || !ds.IsSequence() || ds.size() == 0)
    c.fail(ds ? ds : root, "sweep: 'datasets' must be a non-empty list");
  for (const auto& d : ds) cfg.datasets.push_back(parse_dataset(c, d));
  if (const YAML::Node ch = root["chain"]) {
    for (const char* k : {"filters", "upsample"})
      if (root[k])
        c.fail(root[k],
               std::string("sweep: '") + k + "' is the older form of 'chain': give one of them");
    if (!ch.IsSequence() || ch.size() == 0)
      c.fail(ch, "chain: expected a non-empty list of slots (a stage or {one-of: [...]})");
    for (std::size_t i = 0; i < ch.size(); ++i) cfg.chain.push_back(parse_slot(c, ch[i], i));
  } else {
    parse_legacy(c, root, cfg);
  }
  name_columns(cfg.chain);
  if (const YAML::Node e = root["evaluate"])
    parse_evaluate(c, e, cfg.evaluate, [&](const YAML::Node& t) { return sweep_taus(c, t); });
  if (const YAML::Node a = root["align"]) parse_align(c, a, cfg.align);  // as the pipeline's
  if (const YAML::Node o = root["objective"]) {
    const std::string s =
        choice(c, o, "objective", {"fscore", "deviation", "chamfer", "study-deviation"});
    cfg.objective = s == "fscore"      ? Objective::FScore
                    : s == "deviation" ? Objective::Deviation
                    : s == "chamfer"   ? Objective::Chamfer
                                       : Objective::StudyDeviation;
    if (cfg.objective == Objective::StudyDeviation &&
        cfg.evaluate.projective == ProjectiveMode::Off)
      c.fail(o, "objective: study-deviation needs evaluate.projective (it is false)");
  }
  double total = 0;
  for (const auto& d : cfg.datasets) total += static_cast<double>(d.segments.size());
  for (const auto& s : cfg.chain) total *= static_cast<double>(s.choices.size());
  if (total > c.max_combinations)
    c.fail(root, "sweep: " + num(total) + " combinations, more than max_combinations (" +
                     num(c.max_combinations) +
                     "; each is a filter run, an upsampling and an evaluation, and holds up to "
                     "about 10 KB until the sweep ends): raise max_combinations (at most 1e8) if "
                     "you mean it and have the memory");
  return cfg;
}

SweepConfig read_sweep_config(const std::filesystem::path& path) {
  SweepConfig cfg = parse_sweep_config(io::read_file(path), path.string());
  for (auto& d : cfg.datasets) d.folder = path.parent_path();
  return cfg;
}

std::vector<std::filesystem::path> sweep_input_files(const SweepConfig& cfg) {
  std::vector<std::filesystem::path> v;
  for (const auto& d : cfg.datasets)
    for (const std::string* s : {&d.map, &d.keyframes, &d.groundtruth, &d.reference, &d.camera}) {
      if (s->empty()) continue;
      // A missing file used to leave a rows.jsonl that refused the rerun.
      const std::filesystem::path p = d.path_of(*s);
      if (std::error_code ec; !std::filesystem::is_regular_file(p, ec) && !io::is_sparse_model(p))
        throw InputError(d.where + ": " + p.string() +
                         ": not found (or not a regular file or sparse model folder); relative "
                         "names resolve against the sweep file's folder");
      v.push_back(p);
    }
  return v;
}

std::string config_fingerprint(const SweepConfig& cfg) {
  std::ostringstream s;
  s << "slampost-sweep-2\n";
  for (const auto& d : cfg.datasets) {
    s << "dataset " << d.preset << ' ' << d.seed << ' ' << d.map << ' ' << d.keyframes << ' '
      << d.groundtruth << ' ' << d.reference << " :";
    for (auto g : d.segments) s << ' ' << g;
    if (d.obstacles) s << " obstacles";  // absent before: older logs keep their fingerprint
    if (!d.camera.empty()) s << " camera " << d.camera;
    s << '\n';
  }
  for (const auto& slot : cfg.chain) {
    s << "slot " << slot.column << '\n';
    for (const auto& ch : slot.choices) {
      s << "  " << ch.method();
      if (ch.stage) {
        const StageType& t = ch.stage->spec();
        for (std::size_t i = 0; i < t.params.size(); ++i) {
          // Parameters added after this fingerprint's format count only when set, so that the
          // logs of older sweeps keep their fingerprint and can be resumed.
          const std::string& n = t.params[i].name;
          const bool later = n == "trim_edges" || n == "edge_radius" || n == "edge_offset" ||
                             n == "keep_input" ||
                             (n == "skip_without_keyframes" && t.name != "trajectory-clearance");
          if (later && ch.stage->values[i] == t.params[i].fallback) continue;
          s << ' ' << n << '=' << value_text(t.params[i], ch.stage->values[i]);
        }
      }
      s << '\n';
    }
  }
  s << "evaluate";
  for (double t : cfg.evaluate.taus) s << ' ' << num(t);
  s << " crop " << static_cast<int>(cfg.evaluate.crop) << ' ' << num(cfg.evaluate.crop_margin);
  // The study's projective deviation (added later): logs written before it resume with
  // `projective: false`, which keeps their fingerprint.
  if (cfg.evaluate.projective != ProjectiveMode::Off)
    s << " projective " << static_cast<int>(cfg.evaluate.projective) << ' '
      << num(cfg.evaluate.depth_tolerance)
      << (cfg.evaluate.pixel_match == metrics::PixelMatch::Every ? " every" : "");
  s << '\n';
  s << "align " << align::to_string(cfg.align.method) << ' ' << num(cfg.align.t_max_diff) << ' '
    << num(cfg.align.t_offset) << '\n';
  return s.str();
}

}  // namespace slampost::pipeline
