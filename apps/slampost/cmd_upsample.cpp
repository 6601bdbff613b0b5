// slampost upsample: MLS smoothing and upsampling (argument handling and printing only).
#include <cmath>
#include <limits>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::cli {

namespace {

struct UpsampleArgs {
  std::string in, out;
  std::string method = "none", projection = "simple", unfitted = "drop";
  std::string search_radius, upsampling_radius, step, voxel_size, margin = "auto",
                                                                  max_height = "auto";
  int order = 2, density = 0, iterations = 0;
  std::uint64_t seed = 0;
  std::size_t max_points = 50'000'000;
  bool cap = false, normals = false, ascii = false;
};

/// A guard-rail length: "auto" (the search radius), "off" (disabled), a length or "Nx".
double guard_length(const std::string& text, const char* what, double median_spacing_or_nan,
                    bool& needs_spacing) {
  if (text == "auto") return upsample::kAuto;
  if (text == "off") return std::numeric_limits<double>::infinity();
  const search::Length l = search::parse_length(text, what);
  if (l.relative && std::isnan(median_spacing_or_nan)) needs_spacing = true;
  return l.resolve(median_spacing_or_nan);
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

  auto run = [a, &g]() -> int {
    const auto t0 = std::chrono::steady_clock::now();
    upsample::MlsParams p;
    p.method = upsample::method_from_string(a->method);
    p.projection = upsample::projection_from_string(a->projection);
    p.order = a->order;
    p.point_density = a->density;
    p.dilation_iterations = a->iterations;
    p.seed = a->seed;
    p.max_output_points = a->max_points;
    p.output_limit = a->cap ? upsample::OutputLimit::Cap : upsample::OutputLimit::Fail;
    p.unfitted = a->unfitted == "keep" ? upsample::Unfitted::Keep : upsample::Unfitted::Drop;
    p.compute_normals = a->normals;
    p.parallel = Parallel{g.threads};

    // Method-specific parameters are required for their method, refused for the others.
    auto check = [&](bool applies, bool given, const char* flag) {
      if (applies && !given)
        throw ParameterError(std::string("--method ") + a->method + " needs " + flag);
      if (!applies && given)
        throw ParameterError(std::string(flag) + " does not apply to --method " + a->method);
    };
    const bool slp = p.method == upsample::Method::SampleLocalPlane,
               rud = p.method == upsample::Method::RandomUniformDensity,
               vgd = p.method == upsample::Method::VoxelGridDilation;
    check(slp, !a->upsampling_radius.empty(), "--upsampling-radius");
    check(slp, !a->step.empty(), "--step");
    check(rud, a->density > 0, "--density");
    check(vgd, !a->voxel_size.empty(), "--voxel-size");

    const search::Length R = search::parse_length(a->search_radius, "--search-radius");
    std::vector<search::Length> lens{R};
    search::Length A{}, S{}, V{};
    if (slp) lens.push_back(A = search::parse_length(a->upsampling_radius, "--upsampling-radius"));
    if (slp) lens.push_back(S = search::parse_length(a->step, "--step"));
    if (vgd) lens.push_back(V = search::parse_length(a->voxel_size, "--voxel-size"));
    bool need_spacing = false;
    for (const auto& l : lens) need_spacing |= l.relative;
    for (const std::string* t : {&a->margin, &a->max_height})
      need_spacing |= !t->empty() && t->back() == 'x';

    const std::vector<std::filesystem::path> inputs{a->in};
    io::ensure_not_input(a->out, inputs);
    io::CloudData d = load(g, a->in);
    const double t_load = since(t0);
    double median = std::numeric_limits<double>::quiet_NaN();
    if (need_spacing) median = search::compute_spacing(d.cloud, p.parallel).median;
    if (need_spacing && !(median > 0))
      throw InputError(
          a->in +
          ": the median point spacing is 0 (too few or coincident points): give absolute lengths");
    p.search_radius = R.resolve(median);
    if (slp) {
      p.upsampling_radius = A.resolve(median);
      p.upsampling_step = S.resolve(median);
    }
    if (vgd) p.voxel_size = V.resolve(median);
    bool unused = false;
    p.bounds_margin = guard_length(a->margin, "--margin", median, unused);
    p.max_height = guard_length(a->max_height, "--max-height", median, unused);

    const upsample::MlsResult r = upsample::mls(d.cloud, p);
    const auto t1 = std::chrono::steady_clock::now();
    io::WriteOptions wo;
    wo.inputs = {a->in};
    if (a->ascii) wo.encoding = io::Encoding::Ascii;
    io::write_cloud(a->out, r.cloud, wo);

    json j;
    j["command"] = "upsample";
    j["input"] = a->in;
    j["output"] = a->out;
    j["input_points"] = r.input_points;
    j["output_points"] = r.cloud.size();
    j["unfitted_points"] = r.unfitted + r.degenerate;
    j["fits"] = {{"fitted", r.fitted},
                 {"polynomial", r.polynomial_fits},
                 {"unfitted", r.unfitted},
                 {"degenerate", r.degenerate},
                 {"failed_polynomials", r.failed_polynomials},
                 {"kept_unfitted", r.kept_unfitted}};
    json pj;
    pj["method"] = a->method;
    pj["search_radius"] = p.search_radius;
    pj["search_radius_arg"] = a->search_radius;
    pj["order"] = p.order;
    pj["projection"] = a->projection;
    if (slp) pj["upsampling_radius"] = p.upsampling_radius, pj["step"] = p.upsampling_step;
    if (rud) pj["density"] = p.point_density, pj["seed"] = p.seed;
    if (vgd) pj["voxel_size"] = p.voxel_size, pj["iterations"] = p.dilation_iterations;
    pj["unfitted"] = a->unfitted;
    pj["normals"] = p.compute_normals;
    if (need_spacing) pj["median_spacing"] = median;
    j["parameters"] = pj;
    json gj;
    gj["max_points"] = p.max_output_points;
    gj["cap"] = a->cap;
    gj["capped"] = r.capped;
    gj["bounds_margin"] = std::isfinite(r.bounds_margin) ? json(r.bounds_margin) : json("off");
    gj["dropped_outside_bounds"] = r.dropped_outside_bounds;
    gj["max_height"] = std::isfinite(r.max_height) ? json(r.max_height) : json("off");
    gj["height_limited"] = r.height_limited;
    if (vgd) gj["voxels"] = r.voxels, gj["iterations_done"] = r.dilation_iterations_done;
    j["guard_rails"] = gj;
    j["seconds"] = {{"load", t_load},
                    {"fit", r.seconds.fit},
                    {"upsample", r.seconds.upsample},
                    {"write", since(t1)},
                    {"total", since(t0)}};
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "upsample %s: %zu points -> %zu (%zu unfitted, %zu dropped outside the bounds, "
                  "%zu heights limited%s) in %.3f s\n",
                  a->method.c_str(), r.input_points, r.cloud.size(), r.unfitted + r.degenerate,
                  r.dropped_outside_bounds, r.height_limited,
                  r.capped ? (", " + std::to_string(r.capped) + " capped").c_str() : "",
                  r.seconds.total);
    emit(g, j, buf);
    return 0;
  };
  return Command{c, run};
}

}  // namespace slampost::cli
