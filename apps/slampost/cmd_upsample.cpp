// slampost upsample: one upsampler stage of the registry (argument handling and printing only).
// --method and every option are generated from the registry (stage_options.hpp).
#include <algorithm>
#include <cmath>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/stage.hpp"
#include "stage_options.hpp"

namespace slampost::cli {

namespace {

struct UpsampleArgs {
  std::string in, out, keyframes, traj_format = "auto";
  std::string method = "none";
  bool ascii = false;
  StageOptions options;  ///< every upsampler's parameters
};

std::string upsample_text(const UpsampleArgs& a, const pipeline::StageResult& sr) {
  const upsample::MlsResult& r = sr.mls;
  double edge_trimmed = -1;
  for (const auto& [k, v] : sr.statistics)
    if (k == "edge_trimmed") edge_trimmed = v;
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "upsample %s: %zu points -> %zu (%zu unfitted, %zu dropped outside the bounds, "
                "%zu heights limited%s%s) in %.3f s\n",
                a.method.c_str(), r.input_points, r.cloud.size(), r.unfitted + r.degenerate,
                r.dropped_outside_bounds, r.height_limited,
                r.capped ? (", " + std::to_string(r.capped) + " capped").c_str() : "",
                edge_trimmed >= 0 ? (", " + std::to_string(static_cast<std::size_t>(edge_trimmed)) +
                                     " past the edge trimmed")
                                        .c_str()
                                  : "",
                sr.seconds);
  std::string human = buf;
  for (const auto& w : sr.warnings) human += "warning: " + w + "\n";
  return human;
}

int run_upsample(const Globals& g, const UpsampleArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const pipeline::Stage s =
      stage_from_options(pipeline::upsampler_type(a.method), a.options, "--method " + a.method);
  std::vector<std::filesystem::path> inputs{a.in};
  if (!a.keyframes.empty()) inputs.push_back(a.keyframes);
  io::check_outputs(std::vector<fs::path>{a.out}, inputs);
  io::CloudData d = load(g, a.in);
  Trajectory kf;
  if (!a.keyframes.empty()) {
    io::TrajectoryReadOptions o;
    o.format = io::trajectory_format_from_string(a.traj_format);
    const io::TrajectoryData td = io::read_trajectory(a.keyframes, o);
    print_notes(g, a.keyframes, td.report.notes);
    kf = td.trajectory;
  }
  const double t_load = since(t0);
  const Parallel par{g.threads};
  const pipeline::StageResult sr = pipeline::run_stage(s, d.cloud, {&kf, par});
  const upsample::MlsResult& r = sr.mls;
  const auto t1 = std::chrono::steady_clock::now();
  io::WriteOptions wo;
  wo.parallel = Parallel{g.threads};
  wo.inputs = inputs;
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
  pj.update(stage_parameters_json(s, sr));
  j["parameters"] = pj;
  for (const auto& [k, v] : sr.statistics)
    if (k == "edge_trimmed") j["edge_trimmed"] = static_cast<std::size_t>(v);
  json gj;
  gj["max_points"] = static_cast<std::size_t>(s.number("max_points"));
  if (pj.contains("cap")) gj["cap"] = pj["cap"];
  gj.update(m["guard_rails"]);
  j["guard_rails"] = gj;
  j["seconds"] = {{"load", t_load},
                  {"fit", r.seconds.fit},
                  {"upsample", r.seconds.upsample},
                  {"write", since(t1)},
                  {"total", since(t0)}};
  j["warnings"] = sr.warnings;
  emit(g, j, upsample_text(a, sr));
  return 0;
}

}  // namespace

Command add_upsample_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<UpsampleArgs>();
  CLI::App* c = app.add_subcommand(
      "upsample",
      "One upsampler stage of the registry: MLS smoothing and upsampling (PCL MovingLeastSquares "
      "semantics, deterministic) or the surface stage");
  c->add_option("IN", a->in, "Input cloud")->required();
  c->add_option("OUT", a->out, "Output cloud")->required();
  const std::vector<std::string> methods = upsampler_methods();
  std::string list;
  for (const auto& m : methods) list += (list.empty() ? "" : ", ") + m;
  c->add_option("--method", a->method,
                "The upsampler stage: " + list +
                    " (default none: no densifier, only the stage mls-smoothing, which moves the "
                    "points onto "
                    "their surface and drops those with too few neighbours: fewer points out "
                    "than in)")
      ->check(CLI::IsMember(methods));
  c->add_option("--keyframes", a->keyframes,
                "Keyframe trajectory in the map's frame (TUM, KITTI or EuRoC), for free_space, "
                "the surface's normals and the mesh's rays");
  c->add_option("--format", a->traj_format, "Trajectory format")
      ->check(CLI::IsMember(kTrajectoryFormats));
  std::size_t upsamplers = 0;
  for (const auto& t : pipeline::stage_types())
    if (t.role == pipeline::StageRole::Upsampler) add_stage_options(c, t, a->options), ++upsamplers;
  name_owners(a->options, upsamplers);
  c->add_flag("--ascii", a->ascii, "ASCII output encoding");
  std::string examples =
      "Examples (every option defaults to the stage's default, docs/PIPELINE.md):\n";
  for (const auto& t : pipeline::stage_types())
    if (t.role == pipeline::StageRole::Upsampler && !t.example.empty())
      examples += "  slampost upsample " + t.example + "\n";
  c->footer(examples);
  add_globals(c, g);

  return Command{c, [a, &g] { return run_upsample(g, *a); }};
}

}  // namespace slampost::cli
