#include "slampost/pipeline/sweep.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <set>
#include <sstream>
#include <unordered_map>

#include "slampost/core/error.hpp"
#include "slampost/filters/labels.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/sim/simulator.hpp"
#include "mls_params.hpp"
#include "stage_detail.hpp"
#include "yaml_util.hpp"

namespace slampost::pipeline {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}
std::string len_text(const search::Length& l) {
  return num(l.value) + (l.relative ? "x" : "");
}

constexpr std::uint64_t kFnvBasis = 1469598103934665603ull, kFnvPrime = 1099511628211ull;
std::uint64_t fnv(std::uint64_t h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * kFnvPrime;
  return h;
}
std::string hex64(std::uint64_t h) {
  char b[32];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

}  // namespace

// ---------------------------------------------------------------- primitives

std::vector<std::uint32_t> StatisticalSweep::kept(double h) const {
  // The same expression and comparison as filters::statistical_outlier_removal.
  const double t = threshold(h);
  std::vector<std::uint32_t> k;
  k.reserve(mean_distances.size());
  for (std::size_t i = 0; i < mean_distances.size(); ++i)
    if (mean_distances[i] <= t) k.push_back(static_cast<std::uint32_t>(i));
  return k;
}

StatisticalSweep statistical_sweep(const PointCloud& cloud, const StatisticalSweepParams& p) {
  const auto t0 = Clock::now();
  filters::StatisticalParams sp;
  sp.k = p.k;
  sp.std_mul = 0.0;
  sp.parallel = p.parallel;
  // One k-NN pass: the mean distances, their mean and standard deviation do not depend on h.
  filters::StatisticalResult r = filters::statistical_outlier_removal(cloud, sp);
  StatisticalSweep s;
  s.k = p.k;
  s.mean_distances = std::move(r.mean_distances);
  s.mean = r.mean;
  s.stddev = r.stddev;
  s.seconds = since(t0);
  return s;
}

std::size_t RadiusSweep::neighbors(std::size_t i, double r) const {
  const double r2 = r * r;  // as filters::radius_outlier_removal
  const auto b = sq_dists.begin() + static_cast<std::ptrdiff_t>(offsets[i]);
  const auto e = sq_dists.begin() + static_cast<std::ptrdiff_t>(offsets[i + 1]);
  const auto within = static_cast<std::size_t>(std::upper_bound(b, e, r2) - b);
  return within > 0 ? within - 1 : 0;  // the point itself is the first entry, at 0
}

std::vector<std::uint32_t> RadiusSweep::kept(double r, int b) const {
  if (!(r > 0) || r > max_radius)
    throw ParameterError("radius sweep: radius " + num(r) + " outside (0, " + num(max_radius) +
                         "]");
  if (b < 0 || b > max_neighbors)
    throw ParameterError("radius sweep: min neighbours " + std::to_string(b) + " outside [0, " +
                         std::to_string(max_neighbors) + "]");
  std::vector<std::uint32_t> k;
  const std::size_t n = offsets.empty() ? 0 : offsets.size() - 1;
  k.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    if (neighbors(i, r) >= static_cast<std::size_t>(b)) k.push_back(static_cast<std::uint32_t>(i));
  return k;
}

RadiusSweep radius_sweep(const PointCloud& cloud, const RadiusSweepParams& p) {
  cloud.validate();
  if (!(p.max_radius > 0.0) || !std::isfinite(p.max_radius))
    throw ParameterError("radius sweep: max radius must be a finite number > 0");
  if (p.max_neighbors < 0) throw ParameterError("radius sweep: max neighbours must be >= 0");
  const auto t0 = Clock::now();
  RadiusSweep s;
  s.max_radius = p.max_radius;
  s.max_neighbors = p.max_neighbors;
  const std::size_t n = cloud.size();
  const std::size_t w = static_cast<std::size_t>(p.max_neighbors) + 1;
  s.offsets.assign(n + 1, 0);
  if (n == 0) return s;
  // The radius filter's grid scan (cells at least max_radius wide, the 27-cell block holds
  // every neighbour), keeping the w smallest squared distances of each point, sorted.
  std::vector<double> slots(n * w);
  std::vector<std::uint32_t> lens(n, 0);
  const auto [blo, bhi] = search::robust_bounds(cloud.positions, 0.001, p.parallel);
  const search::CellGrid g(cloud.positions, p.max_radius * (1.0 + 1e-6), 4 * n + 64, blo, bhi, p.parallel);
  const double r2 = p.max_radius * p.max_radius;
  p.parallel.for_range(g.cells(), 64, [&](std::size_t cb, std::size_t ce) {
    std::vector<double> cand;
    for (std::size_t cell = cb; cell < ce; ++cell) {
      for (std::uint32_t sl = g.start(cell); sl < g.start(cell + 1); ++sl) {
        const std::uint32_t i = g.order[sl];
        const Eigen::Vector3f& q = cloud.positions[i];
        const double qx = q.x(), qy = q.y(), qz = q.z();
        const auto c = g.cell_of(q);
        cand.clear();
        g.for_each_run(c[0], c[1], c[2], 1, [&](std::uint32_t b, std::uint32_t e) {
          for (std::uint32_t j = b; j < e; ++j) {
            const double dx = qx - static_cast<double>(g.xs[j]),
                         dy = qy - static_cast<double>(g.ys[j]),
                         dz = qz - static_cast<double>(g.zs[j]);
            const double d = dx * dx + dy * dy + dz * dz;
            if (d <= r2) cand.push_back(d);
          }
        });
        const std::size_t m = std::min(cand.size(), w);
        std::partial_sort(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(m), cand.end());
        std::copy(cand.begin(), cand.begin() + static_cast<std::ptrdiff_t>(m),
                  slots.begin() + static_cast<std::ptrdiff_t>(i * w));
        lens[i] = static_cast<std::uint32_t>(m);
      }
    }
  });
  for (std::size_t i = 0; i < n; ++i) s.offsets[i + 1] = s.offsets[i] + lens[i];
  s.sq_dists.resize(s.offsets[n]);
  for (std::size_t i = 0; i < n; ++i)
    std::copy(slots.begin() + static_cast<std::ptrdiff_t>(i * w),
              slots.begin() + static_cast<std::ptrdiff_t>(i * w + lens[i]),
              s.sq_dists.begin() + static_cast<std::ptrdiff_t>(s.offsets[i]));
  s.seconds = since(t0);
  return s;
}

std::uint64_t index_set_hash(const std::vector<std::uint32_t>& kept) {
  const std::uint64_t n = kept.size();
  std::uint64_t h = fnv(kFnvBasis, &n, sizeof n);
  return fnv(h, kept.data(), kept.size() * sizeof(std::uint32_t));
}

std::uint64_t cloud_hash(const PointCloud& cloud) {
  const std::uint64_t n = cloud.size();
  std::uint64_t h = fnv(kFnvBasis, &n, sizeof n);
  return fnv(h, cloud.positions.data(), cloud.positions.size() * sizeof(Eigen::Vector3f));
}

// ---------------------------------------------------------------- settings

std::string FilterSetting::method() const {
  switch (kind) {
    case Kind::Statistical:
      return "statistical";
    case Kind::Radius:
      return "radius";
    default:
      return "none";
  }
}
std::string FilterSetting::label() const {
  switch (kind) {
    case Kind::Statistical:
      return "k=" + std::to_string(k) + ";h=" + num(std_mul);
    case Kind::Radius:
      return "r=" + len_text(radius) + ";b=" + std::to_string(min_neighbors);
    default:
      return "-";
  }
}
std::string UpsampleSetting::method_name() const {
  return enabled ? std::string(upsample::to_string(method)) : "none";
}
std::string UpsampleSetting::label() const {
  if (!enabled) return "-";
  std::string s = "R=" + len_text(search_radius);
  switch (method) {
    case upsample::Method::SampleLocalPlane:
      s += ";u_r=" + len_text(upsampling_radius) + ";u_sz=" + len_text(step);
      break;
    case upsample::Method::RandomUniformDensity:
      s += ";d=" + std::to_string(density);
      break;
    case upsample::Method::VoxelGridDilation:
      s += ";s_vs=" + len_text(voxel_size) + ";d_i=" + std::to_string(iterations);
      break;
    default:
      break;
  }
  if (order != 2) s += ";o=" + std::to_string(order);
  if (projection != upsample::Projection::Simple)
    s += ";p=" + std::string(upsample::to_string(projection));
  if (method == upsample::Method::RandomUniformDensity && seed != 0)
    s += ";seed=" + std::to_string(seed);
  return s;
}

// ---------------------------------------------------------------- configuration parsing

namespace {

using namespace detail;

/// A value list: a scalar, a sequence of scalars, or {from, to, step}.
std::vector<YAML::Node> items(const Ctx& c, const YAML::Node& n, const std::string& key) {
  std::vector<YAML::Node> v;
  if (n.IsScalar()) {
    v.push_back(n);
  } else if (n.IsSequence()) {
    if (n.size() == 0) c.fail(n, key + ": empty list");
    for (const auto& x : n) {
      if (!x.IsScalar()) c.fail(x, key + ": expected a value");
      v.push_back(x);
    }
  } else {
    c.fail(n, key + ": expected a value, a list [a, b, ...] or {from: a, to: b, step: s}");
  }
  return v;
}

/// Numbers: a scalar, a list, or a range {from, to, step} (to inclusive, to 1e-9 of a step).
std::vector<double> numbers(const Ctx& c, const YAML::Node& n, const std::string& key, double lo,
                            double hi, bool integral) {
  std::vector<double> v;
  if (n.IsMap()) {
    keys(c, n, key, {"from", "to", "step"});
    for (const char* k : {"from", "to", "step"})
      if (!n[k]) c.fail(n, key + ": a range needs from, to and step");
    const double a = number(c, n["from"], key + ".from", lo, hi);
    const double b = number(c, n["to"], key + ".to", lo, hi);
    const double s = number(c, n["step"], key + ".step", 1e-12, 1e12);
    if (b < a) c.fail(n["to"], key + ": to must be >= from");
    const double count = std::floor((b - a) / s + 1e-9) + 1;
    if (!(count <= 1e6)) c.fail(n, key + ": more than 1,000,000 values");
    for (std::size_t i = 0; i < static_cast<std::size_t>(count); ++i) {
      const double x = a + static_cast<double>(i) * s;
      v.push_back(integral ? std::round(x) : std::round(x * 1e10) / 1e10);
    }
  } else {
    for (const auto& x : items(c, n, key)) {
      const double d = integral ? integer(c, x, key, static_cast<int>(lo), static_cast<int>(hi))
                                : number(c, x, key, lo, hi);
      v.push_back(d);
    }
  }
  return v;
}

/// Lengths: "3x" or 0.05, a list of them, or {from: 2x, to: 6x, step: 0.5x} (all relative or
/// all absolute). Every length > 0.
std::vector<search::Length> lengths(const Ctx& c, const YAML::Node& n, const std::string& key) {
  std::vector<search::Length> v;
  if (n.IsMap()) {
    keys(c, n, key, {"from", "to", "step"});
    for (const char* k : {"from", "to", "step"})
      if (!n[k]) c.fail(n, key + ": a range needs from, to and step");
    const auto a = length(c, n["from"], key + ".from"), b = length(c, n["to"], key + ".to"),
               s = length(c, n["step"], key + ".step");
    if (a.relative != b.relative || a.relative != s.relative)
      c.fail(n,
             key + ": from, to and step must all be multiples of the spacing (Nx) or all lengths");
    if (!(s.value > 0)) c.fail(n["step"], key + ".step must be > 0");
    if (b.value < a.value) c.fail(n["to"], key + ": to must be >= from");
    const double count = std::floor((b.value - a.value) / s.value + 1e-9) + 1;
    if (!(count <= 1e6)) c.fail(n, key + ": more than 1,000,000 values");
    for (std::size_t i = 0; i < static_cast<std::size_t>(count); ++i)
      v.push_back(
          {std::round((a.value + static_cast<double>(i) * s.value) * 1e10) / 1e10, a.relative});
  } else {
    for (const auto& x : items(c, n, key)) v.push_back(length(c, x, key));
  }
  for (std::size_t i = 0; i < v.size(); ++i)
    if (!(v[i].value > 0)) c.fail(n, key + ": every length must be > 0");
  return v;
}

std::vector<std::uint64_t> segment_list(const Ctx& c, const YAML::Node& n, const std::string& key) {
  std::vector<std::uint64_t> v;
  for (double d : numbers(c, n, key, 0, 1e6, true)) v.push_back(static_cast<std::uint64_t>(d));
  return v;
}

DatasetSpec parse_dataset(const Ctx& c, const YAML::Node& d) {
  DatasetSpec s;
  s.where = c.where(d);
  if (!d.IsMap()) c.fail(d, "datasets: each entry is a mapping (preset: ... or map: ...)");
  keys(c, d, "datasets[]", {"preset", "seed", "segments", "map", "keyframes", "gt", "reference"});
  if (d["preset"]) {
    std::vector<std::string> names = sim::preset_names();
    s.preset = choice(c, d["preset"], "datasets.preset", names);
    if (d["seed"])
      s.seed = static_cast<std::uint64_t>(number(c, d["seed"], "datasets.seed", 0, 9e15));
    if (d["segments"]) s.segments = segment_list(c, d["segments"], "datasets.segments");
    for (const char* k : {"map", "keyframes", "gt", "reference"})
      if (d[k]) c.fail(d[k], std::string("datasets: '") + k + "' cannot be used with 'preset'");
  } else if (d["map"]) {
    s.map = scalar(c, d["map"], "datasets.map");
    if (d["keyframes"]) s.keyframes = scalar(c, d["keyframes"], "datasets.keyframes");
    if (d["gt"]) s.groundtruth = scalar(c, d["gt"], "datasets.gt");
    if (d["reference"]) s.reference = scalar(c, d["reference"], "datasets.reference");
    if (!s.groundtruth.empty() && s.keyframes.empty())
      c.fail(d["gt"], "datasets: 'gt' needs 'keyframes' (the alignment uses them)");
    for (const char* k : {"seed", "segments"})
      if (d[k]) c.fail(d[k], std::string("datasets: '") + k + "' needs 'preset'");
  } else {
    c.fail(d, "datasets: each entry needs 'preset' or 'map'");
  }
  return s;
}

void parse_filters(const Ctx& c, const YAML::Node& f, SweepConfig& cfg) {
  keys(c, f, "filters", {"statistical", "radius"});
  if (const YAML::Node s = f["statistical"]) {
    keys(c, s, "filters.statistical", {"k", "std"});
    if (!s["std"]) c.fail(s, "filters.statistical: needs 'std' (the values of h)");
    const std::vector<double> ks =
        s["k"] ? numbers(c, s["k"], "filters.statistical.k", 1, 100000, true)
               : std::vector<double>{50};
    const std::vector<double> hs =
        numbers(c, s["std"], "filters.statistical.std", -1e6, 1e6, false);
    if (static_cast<double>(ks.size()) * static_cast<double>(hs.size()) > 1e7)
      c.fail(s, "filters.statistical: more than 10,000,000 settings");
    for (double k : ks)
      for (double h : hs) {
        FilterSetting x;
        x.kind = FilterSetting::Kind::Statistical;
        x.k = static_cast<int>(k);
        x.std_mul = h;
        cfg.filters.push_back(x);
      }
  }
  if (const YAML::Node r = f["radius"]) {
    keys(c, r, "filters.radius", {"radius", "min_neighbors"});
    for (const char* k : {"radius", "min_neighbors"})
      if (!r[k]) c.fail(r, std::string("filters.radius: needs '") + k + "'");
    const auto rs = lengths(c, r["radius"], "filters.radius.radius");
    const auto bs = numbers(c, r["min_neighbors"], "filters.radius.min_neighbors", 0, 1000, true);
    if (static_cast<double>(rs.size()) * static_cast<double>(bs.size()) > 1e7)
      c.fail(r, "filters.radius: more than 10,000,000 settings");
    bool rel = rs[0].relative;
    for (const auto& x : rs)
      if (x.relative != rel)
        c.fail(r["radius"],
               "filters.radius.radius: all multiples of the spacing (Nx) or all lengths");
    for (const auto& rr : rs)
      for (double b : bs) {
        FilterSetting x;
        x.kind = FilterSetting::Kind::Radius;
        x.radius = rr;
        x.min_neighbors = static_cast<int>(b);
        cfg.filters.push_back(x);
      }
  }
}

void parse_upsamplers(const Ctx& c, const YAML::Node& u, SweepConfig& cfg) {
  keys(c, u, "upsample",
       {"sample-local-plane", "random-uniform-density", "voxel-grid-dilation", "max_points"});
  if (u["max_points"])
    cfg.max_points =
        static_cast<std::size_t>(number(c, u["max_points"], "upsample.max_points", 1, 1e12));
  const std::vector<std::string> common = {"search_radius", "order", "projection", "seed"};
  for (const char* mname :
       {"sample-local-plane", "random-uniform-density", "voxel-grid-dilation"}) {
    const YAML::Node m = u[mname];
    if (!m) continue;
    const std::string key = std::string("upsample.") + mname;
    std::vector<std::string> allowed = common;
    const upsample::Method method = upsample::method_from_string(mname);
    if (method == upsample::Method::SampleLocalPlane)
      allowed.insert(allowed.end(), {"upsampling_radius", "step"});
    if (method == upsample::Method::RandomUniformDensity) allowed.push_back("density");
    if (method == upsample::Method::VoxelGridDilation)
      allowed.insert(allowed.end(), {"voxel_size", "iterations"});
    keys(c, m, key, allowed);
    UpsampleSetting base;
    base.enabled = true;
    base.method = method;
    if (m["order"]) base.order = integer(c, m["order"], key + ".order", 0, 3);
    if (m["projection"])
      base.projection = upsample::projection_from_string(
          choice(c, m["projection"], key + ".projection", {"none", "simple", "orthogonal"}));
    if (m["seed"])
      base.seed = static_cast<std::uint64_t>(number(c, m["seed"], key + ".seed", 0, 9e15));
    const auto rs = m["search_radius"] ? lengths(c, m["search_radius"], key + ".search_radius")
                                       : std::vector<search::Length>{{8.0, true}};
    std::vector<UpsampleSetting> out;
    for (const auto& r : rs) {
      UpsampleSetting s = base;
      s.search_radius = r;
      if (method == upsample::Method::SampleLocalPlane) {
        const auto ur = m["upsampling_radius"]
                            ? lengths(c, m["upsampling_radius"], key + ".upsampling_radius")
                            : std::vector<search::Length>{{1.5, true}};
        const auto st = m["step"] ? lengths(c, m["step"], key + ".step")
                                  : std::vector<search::Length>{{0.5, true}};
        for (const auto& a : ur)
          for (const auto& b : st) {
            s.upsampling_radius = a;
            s.step = b;
            if (out.size() >= 10'000'000) c.fail(m, key + ": more than 10,000,000 settings");
            out.push_back(s);
          }
      } else if (method == upsample::Method::RandomUniformDensity) {
        const auto ds = m["density"] ? numbers(c, m["density"], key + ".density", 1, 1e8, true)
                                     : std::vector<double>{100};
        for (double d : ds) {
          s.density = static_cast<int>(d);
          if (out.size() >= 10'000'000) c.fail(m, key + ": more than 10,000,000 settings");
          out.push_back(s);
        }
      } else {
        const auto vs = m["voxel_size"] ? lengths(c, m["voxel_size"], key + ".voxel_size")
                                        : std::vector<search::Length>{{1.0, true}};
        const auto is = m["iterations"]
                            ? numbers(c, m["iterations"], key + ".iterations", 0, 100, true)
                            : std::vector<double>{3};
        for (const auto& v : vs)
          for (double i : is) {
            s.voxel_size = v;
            s.iterations = static_cast<int>(i);
            if (out.size() >= 10'000'000) c.fail(m, key + ": more than 10,000,000 settings");
            out.push_back(s);
          }
      }
    }
    cfg.upsamplers.insert(cfg.upsamplers.end(), out.begin(), out.end());
  }
}

}  // namespace

SweepConfig parse_sweep_config(std::string_view yaml, std::string_view source) {
  Ctx c{std::string(source)};
  const YAML::Node root = load(c, yaml);
  SweepConfig cfg;
  cfg.source = c.source;
  cfg.filters.push_back(FilterSetting{});       // none
  cfg.upsamplers.push_back(UpsampleSetting{});  // none
  if (!root.IsMap())
    c.fail(root, "sweep: expected a mapping with 'datasets', 'filters', 'upsample'");
  keys(c, root, "sweep", {"datasets", "filters", "upsample", "evaluate", "align", "objective"});
  const YAML::Node ds = root["datasets"];
  if (!ds || !ds.IsSequence() || ds.size() == 0)
    c.fail(ds ? ds : root, "sweep: 'datasets' must be a non-empty list");
  for (const auto& d : ds) cfg.datasets.push_back(parse_dataset(c, d));
  if (const YAML::Node f = root["filters"]) parse_filters(c, f, cfg);
  if (const YAML::Node u = root["upsample"]) parse_upsamplers(c, u, cfg);
  if (const YAML::Node e = root["evaluate"]) {
    keys(c, e, "evaluate", {"tau", "crop", "crop_margin"});
    if (e["tau"]) {
      cfg.evaluate.taus.clear();
      for (double t : numbers(c, e["tau"], "evaluate.tau", 1e-12, 1e12, false))
        cfg.evaluate.taus.push_back(t);
    }
    if (e["crop"])
      cfg.evaluate.crop = choice(c, e["crop"], "evaluate.crop", {"none", "box"}) == "box"
                              ? metrics::Crop::MapBox
                              : metrics::Crop::None;
    if (e["crop_margin"])
      cfg.evaluate.crop_margin = number(c, e["crop_margin"], "evaluate.crop_margin", 0, 1e12);
  }
  if (const YAML::Node a = root["align"]) parse_align(c, a, cfg.align);  // as the pipeline's
  if (const YAML::Node o = root["objective"]) {
    const std::string s = choice(c, o, "objective", {"fscore", "deviation", "chamfer"});
    cfg.objective = s == "fscore"      ? Objective::FScore
                    : s == "deviation" ? Objective::Deviation
                                       : Objective::Chamfer;
  }
  std::size_t total = 0;
  for (const auto& d : cfg.datasets) total += d.segments.size();
  if (static_cast<double>(total) * static_cast<double>(cfg.filters.size()) *
          static_cast<double>(cfg.upsamplers.size()) >
      1e8)
    c.fail(root, "sweep: more than 100,000,000 combinations");
  return cfg;
}

SweepConfig read_sweep_config(const std::filesystem::path& path) {
  return parse_sweep_config(io::read_file(path), path.string());
}

std::string config_fingerprint(const SweepConfig& cfg) {
  std::ostringstream s;
  s << "slampost-sweep-1\n";
  for (const auto& d : cfg.datasets) {
    s << "dataset " << d.preset << ' ' << d.seed << ' ' << d.map << ' ' << d.keyframes << ' '
      << d.groundtruth << ' ' << d.reference << " :";
    for (auto g : d.segments) s << ' ' << g;
    s << '\n';
  }
  for (const auto& f : cfg.filters) s << "filter " << f.method() << ' ' << f.label() << '\n';
  for (const auto& u : cfg.upsamplers)
    s << "upsample " << u.method_name() << ' ' << u.label() << '\n';
  s << "evaluate";
  for (double t : cfg.evaluate.taus) s << ' ' << num(t);
  s << " crop " << static_cast<int>(cfg.evaluate.crop) << ' ' << num(cfg.evaluate.crop_margin)
    << '\n';
  s << "align " << align::to_string(cfg.align.method) << ' ' << num(cfg.align.t_max_diff) << ' '
    << num(cfg.align.t_offset) << '\n';
  s << "max_points " << cfg.max_points << '\n';
  return s.str();
}

// ---------------------------------------------------------------- plan

std::size_t SweepPlan::dataset_of(std::size_t c) const {
  return c / (config.filters.size() * config.upsamplers.size());
}
std::size_t SweepPlan::filter_of(std::size_t c) const {
  return (c / config.upsamplers.size()) % config.filters.size();
}
std::size_t SweepPlan::upsampler_of(std::size_t c) const {
  return c % config.upsamplers.size();
}
std::string SweepPlan::id(std::size_t c) const {
  const auto& f = config.filters[filter_of(c)];
  const auto& u = config.upsamplers[upsampler_of(c)];
  return datasets[dataset_of(c)].name + "|" + f.method() + "(" + f.label() + ")|" +
         u.method_name() + "(" + u.label() + ")";
}

SweepPlan make_plan(const SweepConfig& config) {
  SweepPlan p;
  p.config = config;
  for (const auto& d : p.config.datasets) {
    if (d.preset.empty()) {
      p.datasets.push_back({d.map, &d, 0});
    } else {
      for (auto s : d.segments)
        p.datasets.push_back(
            {d.preset + "/seed" + std::to_string(d.seed) + "/seg" + std::to_string(s), &d, s});
    }
  }
  std::set<std::string> names;
  for (const auto& d : p.datasets)
    if (!names.insert(d.name).second)
      throw ParameterError(config.source + ": dataset '" + d.name + "' is listed twice");
  return p;
}

namespace {
/// Rough relative cost of one upsampling setting (output size drives upsampling and evaluation).
double upsample_cost(const UpsampleSetting& u) {
  if (!u.enabled) return 1.0;
  switch (u.method) {
    case upsample::Method::SampleLocalPlane:
      if (u.upsampling_radius.relative == u.step.relative)
        return 2.0 + static_cast<double>(upsample::sample_local_plane_count(
                         u.upsampling_radius.value, u.step.value));
      return 30.0;
    case upsample::Method::RandomUniformDensity:
      return 2.0 + u.density / 10.0;
    case upsample::Method::VoxelGridDilation: {
      const double v = u.voxel_size.relative ? std::max(u.voxel_size.value, 0.2) : 1.0;
      return 2.0 + 8.0 * (1.0 + u.iterations) * (1.0 + u.iterations) / (v * v);
    }
    default:
      return 2.0;
  }
}
}  // namespace

std::vector<WorkUnit> work_units(const SweepPlan& plan, int processes) {
  std::vector<WorkUnit> units;
  const std::size_t D = plan.datasets.size(), U = plan.config.upsamplers.size();
  const bool per_dataset = D >= 4 * static_cast<std::size_t>(std::max(processes, 1));
  for (std::size_t d = 0; d < D; ++d) {
    if (per_dataset) {
      WorkUnit w;
      w.dataset = d;
      w.cost = 50.0;  // preparing the dataset
      for (std::size_t u = 0; u < U; ++u) {
        w.upsamplers.push_back(u);
        w.cost += upsample_cost(plan.config.upsamplers[u]);
      }
      units.push_back(std::move(w));
    } else {
      for (std::size_t u = 0; u < U; ++u)
        units.push_back({d, {u}, upsample_cost(plan.config.upsamplers[u])});
    }
  }
  return units;
}

std::vector<std::vector<std::size_t>> assign_units(const std::vector<WorkUnit>& units,
                                                   int processes) {
  const std::size_t P = static_cast<std::size_t>(std::max(processes, 1));
  std::vector<std::size_t> order(units.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return units[a].cost > units[b].cost; });
  std::vector<double> load(P, 0.0);
  std::vector<std::vector<std::size_t>> out(P);
  for (std::size_t i : order) {
    const std::size_t p =
        static_cast<std::size_t>(std::min_element(load.begin(), load.end()) - load.begin());
    load[p] += units[i].cost;
    out[p].push_back(i);
  }
  for (auto& v : out) std::sort(v.begin(), v.end());
  return out;
}

// ---------------------------------------------------------------- running

PreparedDataset prepare_dataset(const SweepPlan& plan, std::size_t dataset, const Parallel& par) {
  const auto t0 = Clock::now();
  const DatasetInstance& di = plan.datasets.at(dataset);
  const DatasetSpec& spec = *di.spec;
  Inputs in;
  if (!spec.preset.empty()) {
    sim::SimParams p = sim::preset(spec.preset);
    p.seed = spec.seed;
    p.segment = di.segment;
    sim::SimResult r = sim::simulate(p, par);
    in.map = std::move(r.map);
    in.keyframes = std::move(r.keyframes);
    in.groundtruth = std::move(r.groundtruth);
    TriangleMesh ref;
    ref.vertices = std::move(r.reference);
    in.reference = std::move(ref);
  } else {
    in.map = io::read_cloud(spec.map).cloud;
    if (!spec.keyframes.empty()) in.keyframes = io::read_trajectory(spec.keyframes).trajectory;
    if (!spec.groundtruth.empty())
      in.groundtruth = io::read_trajectory(spec.groundtruth).trajectory;
    if (!spec.reference.empty()) in.reference = io::read_mesh(spec.reference).mesh;
  }
  PreparedDataset out;
  out.name = di.name;
  // The pipeline's alignment (no filters, no upsampling, no evaluation, no OctoMap).
  Config c;
  c.align = plan.config.align;
  c.octomap.enabled = false;
  std::optional<TriangleMesh> ref = std::move(in.reference);
  in.reference.reset();
  Result r = run(in, c, par);
  out.map = std::move(r.map);
  out.reference = std::move(ref);
  out.labelled_outliers = r.labelled_outliers;
  out.seconds = since(t0);
  return out;
}

SweepCounts& SweepCounts::operator+=(const SweepCounts& o) {
  combinations += o.combinations;
  knn_passes += o.knn_passes;
  radius_passes += o.radius_passes;
  filter_settings += o.filter_settings;
  distinct_filter_sets += o.distinct_filter_sets;
  upsample_runs += o.upsample_runs;
  upsample_naive += o.upsample_naive;
  evaluations += o.evaluations;
  evaluation_naive += o.evaluation_naive;
  seconds_filter += o.seconds_filter;
  seconds_upsample += o.seconds_upsample;
  seconds_eval += o.seconds_eval;
  seconds_prepare += o.seconds_prepare;
  return *this;
}

namespace {
struct EvalSummary {
  bool evaluated = false;
  double deviation_pct = 0, accuracy_mean = 0, completeness_mean = 0, chamfer = 0;
  std::vector<metrics::TauScores> per_tau;
  double seconds = 0;
};
}  // namespace

struct SweepRunner::DatasetState {
  std::size_t dataset = SIZE_MAX;
  PreparedDataset data;
  std::vector<std::size_t> set_of;                ///< per filter setting: distinct set
  std::vector<double> filter_seconds;             ///< per filter setting
  std::vector<std::vector<std::uint32_t>> sets;   ///< distinct kept index sets
  std::vector<std::size_t> set_labelled_removed;  ///< labelled outliers removed
  std::vector<double> set_spacing;                ///< median spacing (NaN until needed)
  std::map<std::pair<std::uint64_t, std::size_t>, EvalSummary> evals;  ///< by output cloud
  std::optional<metrics::Reference> reference;  ///< the reference's search structure, once
};

SweepRunner::SweepRunner(const SweepPlan& plan, const Parallel& parallel)
    : plan_(plan), par_(parallel) {}
SweepRunner::~SweepRunner() = default;

void SweepRunner::run_unit(const WorkUnit& unit, const std::function<bool(std::size_t)>& skip,
                           const std::function<void(std::vector<Row>&&)>& on_rows) {
  const SweepConfig& cfg = plan_.config;
  const std::size_t F = cfg.filters.size(), U = cfg.upsamplers.size();
  auto combo = [&](std::size_t f, std::size_t u) { return (unit.dataset * F + f) * U + u; };
  bool any = false;
  for (std::size_t u : unit.upsamplers)
    for (std::size_t f = 0; f < F && !any; ++f) any = !skip(combo(f, u));
  if (!any) return;

  // The dataset and its shared filter passes, once per dataset.
  if (!state_ || state_->dataset != unit.dataset) {
    state_ = std::make_unique<DatasetState>();
    DatasetState& S = *state_;
    S.dataset = unit.dataset;
    S.data = prepare_dataset(plan_, unit.dataset, par_);
    counts_.seconds_prepare += S.data.seconds;
    const PointCloud& map = S.data.map;
    const auto tf = Clock::now();
    std::map<int, StatisticalSweep> stat;
    std::optional<RadiusSweep> rad;
    double spacing = std::numeric_limits<double>::quiet_NaN();
    double rmax = 0;
    int bmax = 0;
    std::vector<double> radius_of(F, 0.0);
    for (std::size_t f = 0; f < F; ++f) {
      const FilterSetting& s = cfg.filters[f];
      if (s.kind == FilterSetting::Kind::Statistical && !stat.count(s.k)) {
        StatisticalSweepParams sp;
        sp.k = s.k;
        sp.parallel = par_;
        stat.emplace(s.k, statistical_sweep(map, sp));
        ++counts_.knn_passes;
      }
      if (s.kind == FilterSetting::Kind::Radius) {
        if (s.radius.relative && std::isnan(spacing))
          spacing = search::compute_spacing(map, par_).median;
        radius_of[f] = s.radius.resolve(spacing);
        if (!(radius_of[f] > 0) || !std::isfinite(radius_of[f]))
          throw InputError(
              S.data.name +
              ": the median spacing is 0 (duplicate points): give the radius as a length");
        rmax = std::max(rmax, radius_of[f]);
        bmax = std::max(bmax, s.min_neighbors);
      }
    }
    if (rmax > 0) {
      RadiusSweepParams rp;
      rp.max_radius = rmax;
      rp.max_neighbors = bmax;
      rp.parallel = par_;
      rad = radius_sweep(map, rp);
      ++counts_.radius_passes;
    }
    // Every setting's kept set; equal sets share one id (hash, then a full comparison).
    std::unordered_map<std::uint64_t, std::vector<std::size_t>> by_hash;
    const std::size_t labelled = filters::count_labelled(map);
    S.set_of.resize(F);
    S.filter_seconds.resize(F, 0.0);
    for (std::size_t f = 0; f < F; ++f) {
      const auto ts = Clock::now();
      const FilterSetting& s = cfg.filters[f];
      std::vector<std::uint32_t> kept;
      double shared = 0;
      if (s.kind == FilterSetting::Kind::Statistical) {
        const auto& st = stat.at(s.k);
        kept = st.kept(s.std_mul);
        shared = st.seconds;
      } else if (s.kind == FilterSetting::Kind::Radius) {
        kept = rad->kept(radius_of[f], s.min_neighbors);
        shared = rad->seconds;
      } else {
        kept.resize(map.size());
        std::iota(kept.begin(), kept.end(), 0u);
      }
      const std::uint64_t h = index_set_hash(kept);
      std::size_t id = SIZE_MAX;
      for (std::size_t cand : by_hash[h])
        if (S.sets[cand] == kept) id = cand;
      if (id == SIZE_MAX) {
        id = S.sets.size();
        by_hash[h].push_back(id);
        const std::size_t removed_lab = labelled - filters::count_labelled(map, kept);
        S.sets.push_back(std::move(kept));
        S.set_labelled_removed.push_back(removed_lab);
      }
      S.set_of[f] = id;
      S.filter_seconds[f] = shared + since(ts);
    }
    S.set_spacing.assign(S.sets.size(), std::numeric_limits<double>::quiet_NaN());
    counts_.filter_settings += F;
    counts_.distinct_filter_sets += S.sets.size();
    counts_.seconds_filter += since(tf);
  }
  DatasetState& S = *state_;
  const PointCloud& map = S.data.map;

  auto evaluate = [&](const PointCloud& out) -> EvalSummary {
    ++counts_.evaluation_naive;
    if (!S.data.reference || out.empty()) return {};
    const auto key = std::make_pair(cloud_hash(out), out.size());
    if (auto it = S.evals.find(key); it != S.evals.end()) return it->second;
    const auto te = Clock::now();
    metrics::EvalParams ep;
    ep.taus = cfg.evaluate.taus;
    ep.crop = cfg.evaluate.crop;
    ep.crop_margin = cfg.evaluate.crop_margin;
    ep.parallel = par_;
    if (!S.reference) S.reference.emplace(*S.data.reference, ep);
    const metrics::EvalResult e = metrics::evaluate(out, *S.reference, ep);
    EvalSummary s;
    s.evaluated = true;
    s.deviation_pct = e.deviation_pct;
    s.accuracy_mean = e.accuracy_mean;
    s.completeness_mean = e.completeness_mean;
    s.chamfer = e.chamfer;
    s.per_tau = e.per_tau;
    s.seconds = since(te);
    ++counts_.evaluations;
    counts_.seconds_eval += s.seconds;
    S.evals.emplace(key, s);
    return s;
  };

  for (std::size_t u : unit.upsamplers) {
    const UpsampleSetting& us = cfg.upsamplers[u];
    // The distinct sets this upsampler still needs, each computed once.
    std::map<std::size_t, std::vector<std::size_t>> needed;  // set -> filter settings
    for (std::size_t f = 0; f < F; ++f)
      if (!skip(combo(f, u))) needed[S.set_of[f]].push_back(f);
    for (const auto& entry : needed) {
      const std::size_t set = entry.first;  // (a lambda below uses it: no structured binding)
      const std::vector<std::size_t>& fs = entry.second;
      std::vector<Row> rows;  // one batch per distinct kept set
      const PointCloud filtered = map.select(S.sets[set]);
      PointCloud out;
      double up_seconds = 0;
      if (!us.enabled || filtered.empty()) {
        out = filtered;
      } else {
        const auto tu = Clock::now();
        auto resolve = [&](const search::Length& l) {
          if (l.relative && std::isnan(S.set_spacing[set]))
            S.set_spacing[set] = search::compute_spacing(filtered, par_).median;
          return l.resolve(S.set_spacing[set]);
        };
        upsample::MlsParams p = detail::mls_params(us, resolve);
        p.max_output_points = cfg.max_points;
        p.output_limit = upsample::OutputLimit::Cap;
        p.parallel = par_;
        if (p.search_radius > 0) out = upsample::mls(filtered, p).cloud;
        up_seconds = since(tu);
        ++counts_.upsample_runs;
        counts_.seconds_upsample += up_seconds;
      }
      if (us.enabled) counts_.upsample_naive += fs.size();
      for (std::size_t i = 1; i < fs.size(); ++i) ++counts_.evaluation_naive;
      const EvalSummary e = evaluate(out);
      for (std::size_t f : fs) {
        const FilterSetting& fl = cfg.filters[f];
        Row r;
        r.combination = combo(f, u);
        r.id = plan_.id(r.combination);
        r.dataset = S.data.name;
        r.filter = fl.method();
        r.filter_params = fl.label();
        r.upsampler = us.method_name();
        r.upsample_params = us.label();
        r.input_points = map.size();
        r.filtered_points = filtered.size();
        r.points = out.size();
        r.evaluated = e.evaluated;
        r.deviation_pct = e.deviation_pct;
        r.accuracy_mean = e.accuracy_mean;
        r.completeness_mean = e.completeness_mean;
        r.chamfer = e.chamfer;
        r.per_tau = e.per_tau;
        r.removed_labelled_outliers = S.set_labelled_removed[set];
        r.seconds_filter = S.filter_seconds[f];
        r.seconds_upsample = up_seconds;
        r.seconds_eval = e.seconds;
        rows.push_back(std::move(r));
      }
      counts_.combinations += rows.size();
      on_rows(std::move(rows));
    }
  }
}

// ---------------------------------------------------------------- rows and the log

std::string row_to_json(const Row& r) {
  nlohmann::ordered_json j;
  j["combination"] = r.combination;
  j["id"] = r.id;
  j["dataset"] = r.dataset;
  j["filter"] = r.filter;
  j["filter_params"] = r.filter_params;
  j["upsampler"] = r.upsampler;
  j["upsample_params"] = r.upsample_params;
  j["input_points"] = r.input_points;
  j["filtered_points"] = r.filtered_points;
  j["points"] = r.points;
  j["evaluated"] = r.evaluated;
  j["deviation_pct"] = r.deviation_pct;
  j["accuracy_mean"] = r.accuracy_mean;
  j["completeness_mean"] = r.completeness_mean;
  j["chamfer"] = r.chamfer;
  j["per_tau"] = r.per_tau;
  j["removed_labelled_outliers"] = r.removed_labelled_outliers;
  j["seconds_filter"] = r.seconds_filter;
  j["seconds_upsample"] = r.seconds_upsample;
  j["seconds_eval"] = r.seconds_eval;
  return j.dump();
}

Row row_from_json(std::string_view line) {
  Row r;
  try {
    const auto j = nlohmann::json::parse(line);
    r.combination = j.at("combination").get<std::size_t>();
    r.id = j.at("id").get<std::string>();
    r.dataset = j.at("dataset").get<std::string>();
    r.filter = j.at("filter").get<std::string>();
    r.filter_params = j.at("filter_params").get<std::string>();
    r.upsampler = j.at("upsampler").get<std::string>();
    r.upsample_params = j.at("upsample_params").get<std::string>();
    r.input_points = j.at("input_points").get<std::size_t>();
    r.filtered_points = j.at("filtered_points").get<std::size_t>();
    r.points = j.at("points").get<std::size_t>();
    r.evaluated = j.at("evaluated").get<bool>();
    r.deviation_pct = j.at("deviation_pct").get<double>();
    r.accuracy_mean = j.at("accuracy_mean").get<double>();
    r.completeness_mean = j.at("completeness_mean").get<double>();
    r.chamfer = j.at("chamfer").get<double>();
    r.per_tau = j.at("per_tau").get<std::vector<metrics::TauScores>>();
    r.removed_labelled_outliers = j.at("removed_labelled_outliers").get<std::size_t>();
    r.seconds_filter = j.at("seconds_filter").get<double>();
    r.seconds_upsample = j.at("seconds_upsample").get<double>();
    r.seconds_eval = j.at("seconds_eval").get<double>();
  } catch (const std::exception& e) {
    throw InputError(std::string("not a sweep row: ") + e.what());
  }
  return r;
}

namespace {
std::string header_line(const std::string& fingerprint) {
  nlohmann::ordered_json j;
  j["slampost_sweep"] = 1;
  j["fingerprint"] = hex64(fnv(kFnvBasis, fingerprint.data(), fingerprint.size()));
  return j.dump() + "\n";
}

/// Parses a log's text: rows of its complete lines; `complete` = bytes up to the last newline.
std::vector<Row> parse_log(const std::string& text, const std::string& path,
                           const std::string& fingerprint, std::size_t& complete) {
  const std::size_t last = text.rfind('\n');
  complete = last == std::string::npos ? 0 : last + 1;
  std::vector<Row> rows;
  std::size_t pos = 0, line = 0;
  while (pos < complete) {
    const std::size_t e = text.find('\n', pos);
    const std::string_view l(text.data() + pos, e - pos);
    ++line;
    if (line == 1) {
      if (!fingerprint.empty() && std::string(l) + "\n" != header_line(fingerprint))
        throw ParameterError(path +
                             ": this log was written by another sweep configuration (remove it or "
                             "choose another --out)");
    } else {
      try {
        rows.push_back(row_from_json(l));
      } catch (const InputError& err) {
        throw InputError(path + ":" + std::to_string(line) + ": " + err.what());
      }
    }
    pos = e + 1;
  }
  if (line == 0 && complete == 0 && !text.empty() && !fingerprint.empty())
    return rows;  // only a partial header: treated as empty
  return rows;
}

void write_all(int fd, const std::string& s, const std::string& what) {
  std::size_t done = 0;
  while (done < s.size()) {
    const ssize_t w = ::write(fd, s.data() + done, s.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      throw InputError(what + ": write failed: " + std::strerror(errno));
    }
    done += static_cast<std::size_t>(w);
  }
  if (::fsync(fd) != 0) throw InputError(what + ": fsync failed: " + std::strerror(errno));
}
}  // namespace

RowLog::RowLog(const std::filesystem::path& path, const std::string& fingerprint, bool resume) {
  const std::string p = path.string();
  const bool exists = std::filesystem::exists(path);
  if (exists && !resume)
    throw ParameterError(p +
                         " already exists: use --resume to continue that sweep, or another --out");
  if (exists) {
    const std::string text = io::read_file(path);
    std::size_t complete = 0;
    existing_ = parse_log(text, p, fingerprint, complete);
    dropped_ = text.size() - complete;
    fd_ = ::open(p.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd_ < 0) throw InputError(p + ": cannot open for appending: " + std::strerror(errno));
    if (::ftruncate(fd_, static_cast<off_t>(complete)) != 0 || ::lseek(fd_, 0, SEEK_END) < 0)
      throw InputError(p + ": cannot cut the partial last line: " + std::strerror(errno));
    if (complete == 0) write_all(fd_, header_line(fingerprint), p);
  } else {
    fd_ = ::open(p.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0644);
    if (fd_ < 0) throw InputError(p + ": cannot create: " + std::strerror(errno));
    write_all(fd_, header_line(fingerprint), p);
  }
}

RowLog::~RowLog() {
  if (fd_ >= 0) ::close(fd_);
}

void RowLog::append(const std::vector<Row>& rows) {
  std::string s;
  for (const auto& r : rows) s += row_to_json(r) + "\n";
  write_all(fd_, s, "sweep log");
}

std::vector<Row> read_row_log(const std::filesystem::path& path, const std::string& fingerprint) {
  std::size_t complete = 0;
  return parse_log(io::read_file(path), path.string(), fingerprint, complete);
}

std::vector<Row> final_table(std::vector<Row> rows, std::size_t combinations) {
  std::stable_sort(rows.begin(), rows.end(),
                   [](const Row& a, const Row& b) { return a.combination < b.combination; });
  std::vector<Row> out;
  for (auto& r : rows) {
    if (r.combination >= combinations)
      throw InputError("sweep row " + std::to_string(r.combination) + " is not in this plan");
    if (!out.empty() && out.back().combination == r.combination) {
      if (out.back().id != r.id)
        throw InputError("two different rows for combination " + std::to_string(r.combination));
      continue;  // the same combination twice (cannot happen with --resume; keep the first)
    }
    out.push_back(std::move(r));
  }
  return out;
}

std::string rows_csv(const std::vector<Row>& rows, const std::vector<double>& taus) {
  std::string s =
      "combination,id,dataset,filter,filter_params,upsampler,upsample_params,input_points,"
      "filtered_points,points,deviation_pct,accuracy_mean,completeness_mean,chamfer";
  for (double t : taus) {
    const std::string n = num(t);
    s += ",precision@" + n + ",recall@" + n + ",fscore@" + n;
  }
  s += ",removed_labelled_outliers,seconds_filter,seconds_upsample,seconds_eval\n";
  char b[64];
  auto g = [&](double v) {
    std::snprintf(b, sizeof b, ",%.9g", v);
    s += b;
  };
  for (const auto& r : rows) {
    s += std::to_string(r.combination) + ",\"" + r.id + "\"," + r.dataset + "," + r.filter + "," +
         r.filter_params + "," + r.upsampler + "," + r.upsample_params + "," +
         std::to_string(r.input_points) + "," + std::to_string(r.filtered_points) + "," +
         std::to_string(r.points);
    if (r.evaluated) {
      for (double v : {r.deviation_pct, r.accuracy_mean, r.completeness_mean, r.chamfer}) g(v);
      for (std::size_t i = 0; i < taus.size(); ++i) {
        if (i < r.per_tau.size()) {
          g(r.per_tau[i].precision);
          g(r.per_tau[i].recall);
          g(r.per_tau[i].fscore);
        } else {
          s += ",,,";
        }
      }
    } else {
      s += ",,,,";
      for (std::size_t i = 0; i < taus.size(); ++i) s += ",,,";
    }
    s += ',';
    s += std::to_string(r.removed_labelled_outliers);
    for (double v : {r.seconds_filter, r.seconds_upsample, r.seconds_eval}) g(v);
    s += "\n";
  }
  return s;
}

std::string rows_json(const std::vector<Row>& rows) {
  std::string s = "[\n";
  for (std::size_t i = 0; i < rows.size(); ++i)
    s += "  " + row_to_json(rows[i]) + (i + 1 < rows.size() ? ",\n" : "\n");
  return s + "]\n";
}

// ---------------------------------------------------------------- summary

namespace {
struct Agg {
  std::size_t f = 0, u = 0, n = 0;
  double dev = 0, fs = 0, ch = 0, sec = 0, pts = 0;
};
}  // namespace

SweepSummary summarize(const std::vector<Row>& table, const SweepPlan& plan,
                       const SweepCounts& counts) {
  const SweepConfig& cfg = plan.config;
  const std::size_t F = cfg.filters.size(), U = cfg.upsamplers.size();
  SweepSummary s;
  s.counts = counts;
  s.tau = cfg.evaluate.taus.empty() ? 0 : cfg.evaluate.taus[0];
  s.objective = cfg.objective == Objective::FScore ? "highest mean F-score at tau " + num(s.tau)
                : cfg.objective == Objective::Deviation ? "lowest mean deviation %"
                                                        : "lowest mean Chamfer distance";
  std::vector<Agg> agg(F * U);
  for (std::size_t f = 0; f < F; ++f)
    for (std::size_t u = 0; u < U; ++u) agg[f * U + u].f = f, agg[f * U + u].u = u;
  for (const Row& r : table) {
    if (!r.evaluated) continue;
    Agg& a = agg[plan.filter_of(r.combination) * U + plan.upsampler_of(r.combination)];
    ++a.n;
    a.dev += r.deviation_pct;
    a.fs += r.per_tau.empty() ? 0 : r.per_tau[0].fscore;
    a.ch += r.chamfer;
    a.sec += r.seconds_filter + r.seconds_upsample;
    a.pts += static_cast<double>(r.points);
  }
  auto objective = [&](const Agg& a) {
    const double n = static_cast<double>(a.n);
    return cfg.objective == Objective::FScore      ? a.fs / n
           : cfg.objective == Objective::Deviation ? -a.dev / n
                                                   : -a.ch / n;
  };
  auto entry = [&](const std::string& method, const Agg& a) {
    SummaryEntry e;
    e.method = method;
    const auto& fl = cfg.filters[a.f];
    const auto& up = cfg.upsamplers[a.u];
    e.filter = fl.method();
    e.filter_params = fl.label();
    e.upsampler = up.method_name();
    e.upsample_params = up.label();
    const double n = static_cast<double>(a.n);
    e.objective = objective(a);
    if (cfg.objective != Objective::FScore) e.objective = -e.objective;
    e.deviation_pct = a.dev / n;
    e.fscore = a.fs / n;
    e.chamfer = a.ch / n;
    e.seconds = a.sec / n;
    e.points = a.pts / n;
    e.datasets = a.n;
    return e;
  };
  auto best_of = [&](auto pred) -> const Agg* {
    const Agg* b = nullptr;
    for (const Agg& a : agg)
      if (a.n > 0 && pred(a) && (!b || objective(a) > objective(*b))) b = &a;
    return b;
  };
  if (agg[0].n) s.best.push_back(entry("raw map", agg[0]));
  for (auto kind : {FilterSetting::Kind::Statistical, FilterSetting::Kind::Radius}) {
    const Agg* b = best_of([&](const Agg& a) { return cfg.filters[a.f].kind == kind && a.u == 0; });
    if (b) s.best.push_back(entry(cfg.filters[b->f].method() + " filter", *b));
  }
  for (auto m : {upsample::Method::SampleLocalPlane, upsample::Method::RandomUniformDensity,
                 upsample::Method::VoxelGridDilation}) {
    const Agg* b = best_of([&](const Agg& a) {
      return cfg.upsamplers[a.u].enabled && cfg.upsamplers[a.u].method == m;
    });
    if (b) s.best.push_back(entry(std::string(upsample::to_string(m)), *b));
  }
  const Agg* best = best_of([](const Agg&) { return true; });
  if (best) s.best.push_back(entry("best combination", *best));
  // Pareto front: no other combination has lower-or-equal deviation and more-or-equal points
  // (one strictly).
  std::vector<const Agg*> v;
  for (const Agg& a : agg)
    if (a.n) v.push_back(&a);
  std::stable_sort(v.begin(), v.end(), [](const Agg* a, const Agg* b) {
    const double pa = a->pts / static_cast<double>(a->n), pb = b->pts / static_cast<double>(b->n);
    if (pa != pb) return pa > pb;
    return a->dev / static_cast<double>(a->n) < b->dev / static_cast<double>(b->n);
  });
  double best_dev = std::numeric_limits<double>::infinity();
  for (const Agg* a : v) {
    const double d = a->dev / static_cast<double>(a->n);
    if (d < best_dev) {
      s.pareto.push_back(entry("pareto", *a));
      best_dev = d;
    }
  }
  std::reverse(s.pareto.begin(), s.pareto.end());  // by points, ascending
  if (best) {
    for (std::size_t d = 0; d < plan.datasets.size(); ++d) {
      const Row* raw = nullptr;
      const Row* bst = nullptr;
      const std::size_t c0 = (d * F + 0) * U + 0, cb = (d * F + best->f) * U + best->u;
      for (const Row& r : table) {
        if (r.combination == c0) raw = &r;
        if (r.combination == cb) bst = &r;
      }
      if (!raw || !bst || !raw->evaluated || !bst->evaluated) continue;
      SweepSummary::PerDataset p;
      p.dataset = plan.datasets[d].name;
      p.raw_deviation = raw->deviation_pct;
      p.best_deviation = bst->deviation_pct;
      p.raw_fscore = raw->per_tau.empty() ? 0 : raw->per_tau[0].fscore;
      p.best_fscore = bst->per_tau.empty() ? 0 : bst->per_tau[0].fscore;
      p.raw_points = raw->points;
      p.best_points = bst->points;
      s.per_dataset.push_back(p);
    }
  }
  return s;
}

std::string summary_markdown(const SweepSummary& s) {
  std::string t;
  char b[512];
  auto params = [](const SummaryEntry& e) {
    std::string p;
    if (e.filter != "none") p += e.filter + " " + e.filter_params;
    if (e.upsampler != "none")
      p += (p.empty() ? "" : " + ") + e.upsampler + " " + e.upsample_params;
    return p.empty() ? std::string("-") : p;
  };
  t += "Objective: " + s.objective + ".\n\n";
  t += "| algorithm | parameters | deviation % | time s | map points | F-score@" + num(s.tau) +
       " |\n";
  t += "|---|---|---|---|---|---|\n";
  for (const auto& e : s.best) {
    std::snprintf(b, sizeof b, "| %s | %s | %.3f | %.2f | %.0f | %.3f |\n", e.method.c_str(),
                  params(e).c_str(), e.deviation_pct, e.seconds, e.points, e.fscore);
    t += b;
  }
  t += "\nPareto front (deviation % vs map points):\n\n| map points | deviation % | F-score | "
       "parameters |\n|---|---|---|---|\n";
  for (const auto& e : s.pareto) {
    std::snprintf(b, sizeof b, "| %.0f | %.3f | %.3f | %s |\n", e.points, e.deviation_pct, e.fscore,
                  params(e).c_str());
    t += b;
  }
  if (s.per_dataset.size() > 1) {
    t += "\nPer dataset, raw map vs the best combination:\n\n| dataset | points raw -> processed | "
         "deviation % raw -> processed | F-score raw -> processed |\n|---|---|---|---|\n";
    for (const auto& p : s.per_dataset) {
      std::snprintf(b, sizeof b, "| %s | %zu -> %zu | %.3f -> %.3f | %.3f -> %.3f |\n",
                    p.dataset.c_str(), p.raw_points, p.best_points, p.raw_deviation,
                    p.best_deviation, p.raw_fscore, p.best_fscore);
      t += b;
    }
  }
  const auto& c = s.counts;
  std::snprintf(b, sizeof b,
                "\nComputations (this run): %zu combinations; filters: %zu settings -> %zu k-NN "
                "passes + %zu radius passes, %zu distinct kept sets; upsampling: %zu runs (naive "
                "%zu); evaluations: %zu (naive %zu).\n",
                c.combinations, c.filter_settings, c.knn_passes, c.radius_passes,
                c.distinct_filter_sets, c.upsample_runs, c.upsample_naive, c.evaluations,
                c.evaluation_naive);
  t += b;
  return t;
}

std::string summary_json(const SweepSummary& s) {
  nlohmann::ordered_json j;
  j["objective"] = s.objective;
  j["tau"] = s.tau;
  auto e = [](const SummaryEntry& x) {
    return nlohmann::ordered_json{{"method", x.method},
                                  {"filter", x.filter},
                                  {"filter_params", x.filter_params},
                                  {"upsampler", x.upsampler},
                                  {"upsample_params", x.upsample_params},
                                  {"objective", x.objective},
                                  {"deviation_pct", x.deviation_pct},
                                  {"fscore", x.fscore},
                                  {"chamfer", x.chamfer},
                                  {"seconds", x.seconds},
                                  {"points", x.points},
                                  {"datasets", x.datasets}};
  };
  j["best"] = nlohmann::ordered_json::array();
  for (const auto& x : s.best) j["best"].push_back(e(x));
  j["pareto"] = nlohmann::ordered_json::array();
  for (const auto& x : s.pareto) j["pareto"].push_back(e(x));
  j["per_dataset"] = nlohmann::ordered_json::array();
  for (const auto& p : s.per_dataset)
    j["per_dataset"].push_back({{"dataset", p.dataset},
                                {"raw_points", p.raw_points},
                                {"best_points", p.best_points},
                                {"raw_deviation_pct", p.raw_deviation},
                                {"best_deviation_pct", p.best_deviation},
                                {"raw_fscore", p.raw_fscore},
                                {"best_fscore", p.best_fscore}});
  const auto& c = s.counts;
  j["computations"] = {{"combinations", c.combinations},
                       {"filter_settings", c.filter_settings},
                       {"knn_passes", c.knn_passes},
                       {"radius_passes", c.radius_passes},
                       {"distinct_filter_sets", c.distinct_filter_sets},
                       {"upsample_runs", c.upsample_runs},
                       {"upsample_naive", c.upsample_naive},
                       {"evaluations", c.evaluations},
                       {"evaluation_naive", c.evaluation_naive},
                       {"seconds_prepare", c.seconds_prepare},
                       {"seconds_filter", c.seconds_filter},
                       {"seconds_upsample", c.seconds_upsample},
                       {"seconds_eval", c.seconds_eval}};
  return j.dump(2) + "\n";
}

}  // namespace slampost::pipeline
