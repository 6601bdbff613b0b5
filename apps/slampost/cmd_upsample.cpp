// slampost upsample: MLS smoothing and upsampling (argument handling and printing only).
#include <algorithm>
#include <cmath>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::cli {

namespace {

struct UpsampleArgs {
  std::string in, out;
  std::string method = "none", projection = "simple", unfitted = "drop";
  std::string search_radius, upsampling_radius, step, voxel_size,
      margin = "auto", max_height = "auto", edge_radius = "8x", smooth_radius = "0",
      refine_radius = "0", max_distance = "0";
  double edge_offset = 0.45;
  int order = 2, density = 0, iterations = 0, min_neighbors = 3, refine_iterations = 1;
  std::uint64_t seed = 0;
  std::size_t max_points = 50'000'000;
  bool cap = false, normals = false, ascii = false, trim_edges = false;
};

/// The upsampler as a stage of the registry, every value checked before anything is loaded.
pipeline::Stage stage_of(const UpsampleArgs& a) {
  // Method-specific parameters are required for their method, refused for the others.
  auto check = [&](bool applies, bool given, const char* flag) {
    if (applies && !given)
      throw ParameterError(std::string("--method ") + a.method + " needs " + flag);
    if (!applies && given)
      throw ParameterError(std::string(flag) + " does not apply to --method " + a.method);
  };
  const bool slp = a.method == "sample-local-plane", rud = a.method == "random-uniform-density",
             vgd = a.method == "voxel-grid-dilation";
  check(slp, !a.upsampling_radius.empty(), "--upsampling-radius");
  check(slp, !a.step.empty(), "--step");
  check(rud, a.density > 0, "--density");
  check(vgd, !a.voxel_size.empty(), "--voxel-size");

  pipeline::Stage s = pipeline::make_stage(pipeline::upsampler_type(a.method), "command line");
  auto set = [&](const char* param, const char* flag, pipeline::ParamValue v) {
    set_stage_option(s, param, flag, std::move(v));
  };
  auto len = [&](const char* param, const char* flag, const std::string& text) {
    set(param, flag, search::parse_length(text, flag));
  };
  len("search_radius", "--search-radius", a.search_radius);
  set("order", "--order", static_cast<double>(a.order));
  set("min_neighbors", "--min-neighbors", static_cast<double>(a.min_neighbors));
  len("smooth_radius", "--smooth-radius", a.smooth_radius);
  set("projection", "--projection", a.projection);
  if (slp) len("upsampling_radius", "--upsampling-radius", a.upsampling_radius);
  if (slp) len("step", "--step", a.step);
  if (rud) set("density", "--density", static_cast<double>(a.density));
  if (rud) set("seed", "--seed", static_cast<double>(a.seed));
  if (vgd) len("voxel_size", "--voxel-size", a.voxel_size);
  if (vgd) set("iterations", "--iterations", static_cast<double>(a.iterations));
  set("max_points", "--max-points", static_cast<double>(a.max_points));
  set("cap", "--cap", a.cap);
  set("unfitted", "--unfitted", a.unfitted);
  set("margin", "--margin", a.margin);
  set("max_height", "--max-height", a.max_height);
  set("normals", "--normals", a.normals);
  len("refine_radius", "--refine-radius", a.refine_radius);
  set("refine_iterations", "--refine-iterations", static_cast<double>(a.refine_iterations));
  len("max_distance", "--max-distance", a.max_distance);
  set("trim_edges", "--trim-edges", a.trim_edges);
  len("edge_radius", "--edge-radius", a.edge_radius);
  set("edge_offset", "--edge-offset", a.edge_offset);
  pipeline::validate(s);

  return s;
}

int run_upsample(const Globals& g, const UpsampleArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const pipeline::Stage s = stage_of(a);
  const bool slp = a.method == "sample-local-plane", rud = a.method == "random-uniform-density",
             vgd = a.method == "voxel-grid-dilation";
  const std::vector<std::filesystem::path> inputs{a.in};
  io::check_outputs(std::vector<fs::path>{a.out}, inputs);
  io::CloudData d = load(g, a.in);
  const double t_load = since(t0);
  const Parallel par{g.threads};
  const pipeline::StageResult sr = pipeline::run_stage(s, d.cloud, {nullptr, par});
  const upsample::MlsResult& r = sr.mls;
  auto resolved = [&](const char* name) {
    for (const auto& [k, v] : sr.parameters)
      if (k == name) return v;
    return 0.0;
  };
  const auto t1 = std::chrono::steady_clock::now();
  io::WriteOptions wo;
  wo.parallel = Parallel{g.threads};
  wo.inputs = {a.in};
  if (a.ascii) wo.encoding = io::Encoding::Ascii;
  io::write_cloud(a.out, r.cloud, wo);

  json j;
  j["command"] = "upsample";
  j["input"] = a.in;
  j["output"] = a.out;
  const json m = r;  // the library's figures of the run
  for (const char* k : {"input_points", "output_points", "unfitted_points", "fits"}) j[k] = m[k];
  json pj;
  pj["method"] = a.method;
  pj["search_radius"] = resolved("search_radius");
  pj["search_radius_arg"] = a.search_radius;
  pj["order"] = a.order;
  pj["projection"] = a.projection;
  if (slp) pj["upsampling_radius"] = resolved("upsampling_radius"), pj["step"] = resolved("step");
  if (rud) pj["density"] = a.density, pj["seed"] = a.seed;
  if (vgd) pj["voxel_size"] = resolved("voxel_size"), pj["iterations"] = a.iterations;
  pj["unfitted"] = a.unfitted;
  pj["normals"] = a.normals;
  pj["trim_edges"] = a.trim_edges;
  if (a.trim_edges) pj["edge_radius"] = resolved("edge_radius"), pj["edge_offset"] = a.edge_offset;
  if (sr.median_spacing > 0) pj["median_spacing"] = sr.median_spacing;
  j["parameters"] = pj;
  double edge_trimmed = 0;
  for (const auto& [k, v] : sr.statistics)
    if (k == "edge_trimmed") edge_trimmed = v;
  if (a.trim_edges) j["edge_trimmed"] = static_cast<std::size_t>(edge_trimmed);
  for (const auto& [k, v] : sr.statistics)
    if (k == "refined" || k == "refine_unfitted" || k == "refine_too_far" || k == "far_from_input")
      j[k] = static_cast<std::size_t>(v);
  for (const char* k : {"refine_radius", "max_distance"})
    if (resolved(k) > 0) pj[k] = resolved(k);
  j["parameters"] = pj;
  json gj;
  gj["max_points"] = a.max_points;
  gj["cap"] = a.cap;
  gj.update(m["guard_rails"]);
  j["guard_rails"] = gj;
  j["seconds"] = {{"load", t_load},
                  {"fit", r.seconds.fit},
                  {"upsample", r.seconds.upsample},
                  {"write", since(t1)},
                  {"total", since(t0)}};
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "upsample %s: %zu points -> %zu (%zu unfitted, %zu dropped outside the bounds, "
                "%zu heights limited%s%s) in %.3f s\n",
                a.method.c_str(), r.input_points, r.cloud.size(), r.unfitted + r.degenerate,
                r.dropped_outside_bounds, r.height_limited,
                r.capped ? (", " + std::to_string(r.capped) + " capped").c_str() : "",
                a.trim_edges ? (", " + std::to_string(static_cast<std::size_t>(edge_trimmed)) +
                                " past the edge trimmed")
                                   .c_str()
                             : "",
                sr.seconds);
  std::string human = buf;
  j["warnings"] = sr.warnings;
  for (const auto& w : sr.warnings) human += "warning: " + w + "\n";
  emit(g, j, human);
  return 0;
}

}  // namespace

Command add_upsample_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<UpsampleArgs>();
  CLI::App* c = app.add_subcommand(
      "upsample", "MLS smoothing and upsampling (PCL MovingLeastSquares semantics, deterministic)");
  c->add_option("IN", a->in, "Input cloud")->required();
  c->add_option("OUT", a->out, "Output cloud")->required();
  c->add_option(
       "--method", a->method,
       "none (smoothing only), sample-local-plane, random-uniform-density, voxel-grid-dilation")
      ->check(CLI::IsMember(
          {"none", "sample-local-plane", "random-uniform-density", "voxel-grid-dilation"}));
  c->add_option("--search-radius", a->search_radius,
                "R: a length or a multiple of the median spacing (3x)")
      ->required();
  c->add_option("--order", a->order, "Polynomial order 0..3 (0, 1: plane only)")
      ->check(CLI::Range(0, 3));
  c->add_option("--min-neighbors", a->min_neighbors,
                "Points within R (the point itself included) a fit needs; fewer: no output from "
                "it (default 3, PCL's)")
      ->check(CLI::Range(3, 1000000));
  c->add_option("--smooth-radius", a->smooth_radius,
                "First move every input point onto its own MLS surface over this radius (length "
                "or Nx; a point with too few neighbours stays); default 0: off");
  c->add_option("--refine-radius", a->refine_radius,
                "Then move every output onto the input's MLS surface fitted at the output itself "
                "over this radius (length or Nx); default 0: off");
  c->add_option("--refine-iterations", a->refine_iterations,
                "Refine projections in a row (default 1)")
      ->check(CLI::Range(1, 10));
  c->add_option("--max-distance", a->max_distance,
                "Then drop outputs farther than this from every input point (length or Nx); "
                "default 0: off");
  c->add_option("--projection", a->projection, "none (onto the plane), simple, orthogonal")
      ->check(CLI::IsMember({"none", "simple", "orthogonal"}));
  c->add_option("--upsampling-radius", a->upsampling_radius,
                "sample-local-plane: disc radius a (length or Nx)");
  c->add_option("--step", a->step, "sample-local-plane: grid step s (length or Nx)");
  c->add_option("--density", a->density, "random-uniform-density: desired points within R")
      ->check(CLI::PositiveNumber);
  c->add_option("--voxel-size", a->voxel_size, "voxel-grid-dilation: voxel edge (length or Nx)");
  c->add_option("--iterations", a->iterations, "voxel-grid-dilation: dilation passes")
      ->check(CLI::Range(0, 1000));
  c->add_option("--seed", a->seed, "Seed of the random-uniform-density samples");
  c->add_option("--max-points", a->max_points,
                "Refuse (or with --cap, thin to) more output points than this")
      ->check(CLI::PositiveNumber);
  c->add_flag("--cap", a->cap, "Thin the output evenly to --max-points instead of failing");
  c->add_option("--unfitted", a->unfitted,
                "Points with too few neighbours for a fit: drop (PCL) or keep unchanged")
      ->check(CLI::IsMember({"drop", "keep"}));
  c->add_option("--margin", a->margin,
                "Drop outputs outside the input's bounding box grown by this: auto (= R), off, a "
                "length or Nx");
  c->add_option(
      "--max-height", a->max_height,
      "Polynomial heights above this fall back to the plane: auto (= R), off, a length or Nx");
  c->add_flag("--normals", a->normals, "Write normals and a curvature attribute");
  CLI::Option* trim = c->add_flag(
      "--trim-edges", a->trim_edges,
      "Drop outputs past the edge of the input's surface (fewer than 3 input points within "
      "--edge-radius, or their centroid more than --edge-offset x --edge-radius away)");
  c->add_option("--edge-radius", a->edge_radius,
                "--trim-edges: neighbourhood radius (length or Nx; default 8x)")
      ->needs(trim);
  c->add_option("--edge-offset", a->edge_offset,
                "--trim-edges: largest centroid offset kept, a share of --edge-radius (0.45)")
      ->check(CLI::Range(0.0, 1.0))
      ->needs(trim);
  c->add_flag("--ascii", a->ascii, "ASCII output encoding");
  c->footer(
      "Examples:\n"
      "  slampost upsample map.ply smooth.ply --search-radius 3x --normals\n"
      "  slampost upsample map.ply dense.ply --method voxel-grid-dilation --search-radius 3x "
      "--voxel-size 0.5x --iterations 1\n"
      "  slampost upsample map.ply dense.ply --method sample-local-plane --search-radius 0.03 "
      "--upsampling-radius 0.025 --step 0.01\n"
      "  slampost upsample map.ply dense.ply --method random-uniform-density --search-radius 3x "
      "--density 100 --seed 7 --json");
  add_globals(c, g);

  return Command{c, [a, &g] { return run_upsample(g, *a); }};
}

}  // namespace slampost::cli
