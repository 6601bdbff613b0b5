// slampost process: the main job, end to end (argument handling and printing only).
#include <cmath>
#include <filesystem>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/report/process_folder.hpp"
#include "stage_options.hpp"

namespace slampost::cli {

namespace {

struct ProcessArgs {
  std::string map, keyframes, gt, reference, camera, out, config, format = "auto";
  std::string keyframes_format, gt_format, keyframes_times, gt_times;
  std::string upsample_method, resolution, robot_radius, robot_type, robot_height, camera_height,
      step, up, units, inflation_radius, target_spacing;
  double cost_scaling = -1;
  bool inflate_grid = false, no_grid = false, no_costmap = false, no_esdf = false,
       no_report = false;
  int plans = -1, plan_iterations = -1;
  double padding = -1;
  std::string unknown;
  std::vector<double> taus;
  bool no_filters = false, no_upsample = false, no_octomap = false, no_rays = false, stages = false;
};

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

/// A command-line flag that changes the configuration, as it was given ("--resolution 0x").
struct Flag {
  std::string text;
  std::function<void(pipeline::Config&)> set;
};

/// The flags given, in order.
std::vector<Flag> config_flags(const ProcessArgs& a) {
  using pipeline::Config;
  std::vector<Flag> f;
  const auto add = [&](bool given, std::string text, std::function<void(Config&)> set) {
    if (given) f.push_back({std::move(text), std::move(set)});
  };
  add(a.no_filters, "--no-filters",
      [](Config& c) { pipeline::remove_stages(c, pipeline::StageRole::Filter); });
  add(a.no_upsample, "--no-upsample",
      [](Config& c) { pipeline::remove_stages(c, pipeline::StageRole::Upsampler); });
  add(!a.upsample_method.empty(), "--upsample " + a.upsample_method,
      [&a](Config& c) { pipeline::replace_upsampler(c, a.upsample_method); });
  add(!a.target_spacing.empty(), "--target-spacing " + a.target_spacing, [&a](Config& c) {
    const std::string v = a.target_spacing;
    for (const auto& p : pipeline::stage_type("voxel-grid-dilation").params)
      if (p.name == "target_spacing")
        if (const std::string e = pipeline::check_value(p, v); !e.empty())
          throw ParameterError("--target-spacing " + v + ": target_spacing: " + e);
    for (auto& st : c.chain)
      if (st.role() == pipeline::StageRole::Upsampler) st.set("target_spacing", v);
  });
  add(a.no_octomap, "--no-octomap", [](Config& c) { c.octomap.enabled = false; });
  add(a.no_rays, "--no-rays", [](Config& c) { c.octomap.rays = false; });
  const auto len = [&](const char* name, const std::string& v, search::Length& (*field)(Config&)) {
    add(!v.empty(), std::string(name) + " " + v,
        [name, v, field](Config& c) { field(c) = search::parse_length(v, name); });
  };
  len("--resolution", a.resolution, [](Config& c) -> search::Length& {
    c.octomap.resolution_given = true;
    return c.octomap.resolution;
  });
  len("--robot-radius", a.robot_radius, [](Config& c) -> search::Length& {
    c.robot.radius_given = true;
    return c.robot.radius;
  });
  add(!a.robot_type.empty(), "--robot " + a.robot_type, [&a](Config& c) {
    c.robot.type = robot_type_from_string(a.robot_type);
    c.robot.type_given = true;
  });
  len("--robot-height", a.robot_height,
      [](Config& c) -> search::Length& { return c.robot.height; });
  len("--camera-height", a.camera_height,
      [](Config& c) -> search::Length& { return c.robot.camera_height; });
  len("--step", a.step, [](Config& c) -> search::Length& {
    c.robot.step_given = true;
    return c.robot.step;
  });
  add(!a.up.empty(), "--up " + a.up, [&a](Config& c) {
    c.robot.up = up_axis_from_string(a.up);
    c.robot.up_given = true;
  });
  add(!a.units.empty(), "--units " + a.units, [&a](Config& c) {
    if (a.units != "m" && a.units != "auto")
      throw ParameterError("--units: m or auto (got '" + a.units + "')");
    c.units = a.units == "m" ? pipeline::Units::Metres : pipeline::Units::Auto;
  });
  len("--inflation-radius", a.inflation_radius,
      [](Config& c) -> search::Length& { return c.robot.inflation_radius; });
  add(a.cost_scaling >= 0, "--cost-scaling-factor",
      [&a](Config& c) { c.robot.cost_scaling_factor = a.cost_scaling; });
  add(a.no_costmap, "--no-costmap", [](Config& c) { c.robot.costmap = false; });
  add(a.no_esdf, "--no-esdf", [](Config& c) { c.octomap.esdf = false; });
  add(a.inflate_grid, "--inflate-grid", [](Config& c) { c.robot.inflate = true; });
  add(a.no_grid, "--no-grid", [](Config& c) { c.robot.grid = false; });
  add(a.plans >= 0, "--plans",
      [&a](Config& c) { c.planner.pairs = static_cast<std::size_t>(a.plans); });
  add(a.plan_iterations > 0, "--plan-iterations",
      [&a](Config& c) { c.planner.max_iterations = static_cast<std::size_t>(a.plan_iterations); });
  add(!a.unknown.empty(), "--unknown " + a.unknown,
      [&a](Config& c) { c.planner.unknown = planning::unknown_space_from_string(a.unknown); });
  add(a.padding >= 0, "--padding", [&a](Config& c) { c.planner.padding = a.padding; });
  add(!a.taus.empty(), "--tau", [&a](Config& c) { c.evaluate.taus = a.taus; });
  add(a.stages, "--stages", [](Config& c) { c.write_stages = true; });
  return f;
}

/// The configuration: the file's (or the defaults) with the flags. An error of the result names
/// the flag that alone makes it ("--resolution 0x: octomap.resolution must be > 0"), else the
/// file, not the file when the value came from a flag.
pipeline::Config config_of(const ProcessArgs& a) {
  const pipeline::Config file =
      a.config.empty() ? pipeline::default_config() : pipeline::read_config(a.config);
  const std::vector<Flag> flags = config_flags(a);
  pipeline::Config cfg = file;
  for (const Flag& f : flags) f.set(cfg);
  const std::string marker = "\x01flags";
  cfg.source = marker;
  try {
    pipeline::validate(cfg);
  } catch (const ParameterError& e) {
    const std::string what = e.what();
    if (what.rfind(marker + ": ", 0) != 0) throw;
    const std::string problem = what.substr(marker.size() + 2);
    for (const Flag& f : flags) {
      pipeline::Config one = file;
      f.set(one);
      one.source = f.text;
      try {
        pipeline::validate(one);
      } catch (const ParameterError& e1) {
        if (std::string(e1.what()).ends_with(problem)) throw;
      }
    }
    pipeline::validate(file);  // the file's own value, named by the file
    throw ParameterError("the flags together: " + problem);
  }
  cfg.source = file.source;
  return cfg;
}

/// The before/after table `process` prints, and the robot, grid, labels and alignment lines.
/// "note: ..." when the folder held an earlier run (its files replaced, the stale ones removed).
std::string replaced_note(const fs::path& out, const json& replaced) {
  std::string t = "note: " + out.string() +
                  (replaced["earlier_run"].get<bool>() ? " held an earlier run: replaced"
                                                       : " held files of an earlier run");
  const auto& removed = replaced["removed"];
  if (!removed.empty()) {
    t += "; removed what this run does not write:";
    for (const auto& n : removed) t += " " + n.get<std::string>();
  }
  return t + "\n";
}

std::string before_after_table(const pipeline::Result& r, const pipeline::Config& cfg) {
  std::string t = "\n                          raw map     processed\n";
  auto row = [&](const char* label, const std::string& x, const std::string& y) {
    char b[160];
    std::snprintf(b, sizeof b, "  %-22s %12s  %12s\n", label, x.c_str(), y.c_str());
    t += b;
  };
  row("points", std::to_string(r.raw.points), std::to_string(r.final.points));
  if (r.raw.eval && r.final.eval) {
    row("deviation %", fmt("%.3f", r.raw.eval->deviation_pct),
        fmt("%.3f", r.final.eval->deviation_pct));
    for (std::size_t k = 0; k < r.final.eval->per_tau.size(); ++k) {
      const std::string label = "F-score @ " + fmt("%g", r.final.eval->per_tau[k].tau);
      row(label.c_str(), fmt("%.3f", r.raw.eval->per_tau[k].fscore),
          fmt("%.3f", r.final.eval->per_tau[k].fscore));
    }
    row("completeness (mean)", fmt("%.4f", r.raw.eval->completeness_mean),
        fmt("%.4f", r.final.eval->completeness_mean));
  }
  if (r.raw.projective && r.final.projective)
    row("study deviation %", fmt("%.3f", r.raw.projective->deviation_pct[3]),
        fmt("%.3f", r.final.projective->deviation_pct[3]));
  if (cfg.octomap.enabled) {
    row("occupied voxels", std::to_string(r.raw.planning.occupied_cells),
        std::to_string(r.final.planning.occupied_cells));
    if (r.final.planning.positions > 0)  // no path (no trajectory given): nothing to count
      row("false obstacles on path",
          std::to_string(r.raw.planning.blocked_positions) + "/" +
              std::to_string(r.raw.planning.positions),
          std::to_string(r.final.planning.blocked_positions) + "/" +
              std::to_string(r.final.planning.positions));
    if (r.final.planning.precision >= 0) {
      row("occupancy precision", fmt("%.3f", r.raw.planning.precision),
          fmt("%.3f", r.final.planning.precision));
      row("occupancy recall", fmt("%.3f", r.raw.planning.recall),
          fmt("%.3f", r.final.planning.recall));
      row("occupancy IoU vs ref", fmt("%.3f", r.raw.planning.iou),
          fmt("%.3f", r.final.planning.iou));
    }
  }
  if (r.raw.plans && r.final.plans) {
    const planning::PlanReport &x = *r.raw.plans, &y = *r.final.plans;
    const auto of = [](std::size_t k, std::size_t n) {
      return std::to_string(k) + "/" + std::to_string(n);
    };
    row("plans found", of(x.found, x.plans.size()), of(y.found, y.plans.size()));
    if (x.colliding >= 0)
      row("plans hitting truth", of(static_cast<std::size_t>(x.colliding), x.found),
          of(static_cast<std::size_t>(y.colliding), y.found));
    const auto closest = [&](double v) { return v >= 0 ? fmt("%.3f", v) : std::string("-"); };
    if (x.colliding >= 0)
      row("closest plan to truth", closest(x.closest_to_truth), closest(y.closest_to_truth));
    row("plan / flown length", fmt("%.3f", x.mean_length_ratio), fmt("%.3f", y.mean_length_ratio));
    const auto nearest = [&](const std::vector<double>& v) {
      double m = -1;
      for (const double d : v)
        if (d >= 0 && (m < 0 || d < m)) m = d;
      return m >= 0 ? fmt("%.3f", m) : std::string("-");
    };
    if (!r.final.plan_esdf_distance.empty())
      row("closest plan to obstacle", nearest(r.raw.plan_esdf_distance),
          nearest(r.final.plan_esdf_distance));
  }
  if (cfg.octomap.enabled) {
    const RobotModel& rb = r.final.planning.robot;
    t += "  robot: " + std::string(to_string(rb.type)) + ", radius " + fmt("%.3g", rb.radius);
    if (rb.type == RobotType::Ground)
      t += ", height " + fmt("%.3g", rb.height) + ", camera " + fmt("%.3g", rb.camera_height) +
           " above the ground, step " + fmt("%.3g", rb.step);
    t += r.robot_setup.metric ? " (m)\n" : " (map units)\n";
    for (const std::string& n : r.robot_setup.notes) t += "  " + n + "\n";
  }
  if (r.grid)
    t += "  2D grid: " + std::to_string(r.grid->width) + " x " + std::to_string(r.grid->height) +
         " cells, " + std::to_string(r.grid->occupied) + " occupied, " +
         std::to_string(r.grid->free) + " free, " + std::to_string(r.grid->unknown) +
         " unknown (map.pgm, map.yaml)\n";
  if (r.costmap)
    t += "  Nav2 costmap: " + std::to_string(r.costmap->lethal) + " lethal, " +
         std::to_string(r.costmap->inscribed) + " inscribed, " +
         std::to_string(r.costmap->inflated) + " inflated cells; inflation radius " +
         fmt("%.3g", r.costmap->params.inflation_radius) + ", cost scaling " +
         fmt("%.3g", r.costmap->params.cost_scaling_factor) + " (costmap.pgm, costmap.yaml)\n";
  if (cfg.octomap.enabled && r.final.flown_body_cells > 0)
    t += "  flown body known free: " + std::to_string(r.final.flown_body.set_free) +
         " cells set free, " + std::to_string(r.final.flown_body.occupied) +
         " occupied inside it (raw map: " + std::to_string(r.raw.flown_body.occupied) + ")\n";
  if (r.labelled_outliers) {
    std::size_t removed = 0;
    for (const auto& s : r.stages) removed += s.removed_labelled_outliers;
    t += "  labelled outliers removed: " + std::to_string(removed) + " of " +
         std::to_string(r.labelled_outliers) + "\n";
  }
  if (r.alignment)
    t += "  alignment: " + std::string(align::to_string(r.alignment->alignment.method)) + ", " +
         std::to_string(r.alignment->ape.pairs) + " pairs, APE RMSE " +
         fmt("%.4g", r.alignment->ape.rmse) + ", scale " +
         fmt("%.4g", r.alignment->alignment.scale) + "\n";
  return t;
}

/// summary.json's "input": the files as absolute paths with their formats.
json input_json(const ProcessArgs& a, const pipeline::Inputs& in, bool keyframes_from_model) {
  auto abs = [](const std::string& p) { return fs::absolute(p).lexically_normal().string(); };
  json j = {{"map", abs(a.map)}, {"points", in.map.size()}, {"keyframes", in.keyframes.size()}};
  auto trajectory_input = [&](const char* key, const std::string& file, const std::string& format,
                              const std::string& times) {
    if (file.empty()) return;
    j[key] = abs(file);
    j[std::string(key) + "_format"] = format.empty() ? a.format : format;
    if (!times.empty()) j[std::string(key) + "_times"] = abs(times);
  };
  trajectory_input("keyframes_file", a.keyframes, a.keyframes_format, a.keyframes_times);
  if (keyframes_from_model) trajectory_input("keyframes_file", a.map, "model", "");
  if (in.groundtruth) trajectory_input("groundtruth", a.gt, a.gt_format, a.gt_times);
  if (in.reference) j["reference"] = abs(a.reference);
  if (in.camera) j["camera"] = abs(a.camera);
  return j;
}

int run_process(const Globals& g, ProcessArgs& a) {
  // Configuration first: every error in it is reported before any work.
  const pipeline::Config cfg = config_of(a);

  const fs::path out(a.out);
  std::vector<fs::path> inputs{a.map};
  for (const std::string* s :
       {&a.keyframes, &a.gt, &a.reference, &a.camera, &a.config, &a.keyframes_times, &a.gt_times})
    if (!s->empty()) inputs.emplace_back(*s);
  // Every output, before any work (it used to fail after the whole pipeline on a file as --out).
  io::check_output_folder(out, report::process_folder_files(cfg), inputs);

  const auto t0 = std::chrono::steady_clock::now();
  auto note = [&](const std::string& s) {
    if (!g.quiet) std::cerr << s << std::flush;
  };
  pipeline::Inputs in;
  note("[load] " + a.map + "\n");
  // A COLMAP model or a stella_vslam map brings its keyframes: they serve without --keyframes.
  io::MapData map = load_map(g, a.map);
  in.map = std::move(map.cloud);
  const bool keyframes_from_model = a.keyframes.empty() && map.keyframes.has_value();
  if (keyframes_from_model) in.keyframes = std::move(*map.keyframes);
  if (!a.keyframes.empty()) {
    io::TrajectoryData d =
        read_trajectory_arg(a.keyframes, a.keyframes_format, a.format, a.keyframes_times);
    print_notes(g, a.keyframes, d.report.notes);
    in.keyframes = std::move(d.trajectory);
  }
  if (!a.gt.empty()) {
    io::TrajectoryData d = read_trajectory_arg(a.gt, a.gt_format, a.format, a.gt_times);
    print_notes(g, a.gt, d.report.notes);
    in.groundtruth = std::move(d.trajectory);
  }
  if (!a.reference.empty())
    in.reference =
        io::read_mesh(a.reference, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}})
            .mesh;
  if (!a.camera.empty()) in.camera = pipeline::read_camera(a.camera);

  const std::vector<std::string> names = pipeline::stage_names(in, cfg);
  ProgressBar bar(g, names.size());
  std::size_t done = 0;
  const auto progress = [&](std::string_view stage, double f) {
    if (f >= 1.0) ++done;
    if (f <= 0.0) bar.update(done, std::string(stage));
  };
  const Parallel par{g.threads};
  pipeline::Result r = pipeline::run(in, cfg, par, progress);
  bar.finish("processed in " + std::to_string(since(t0)).substr(0, 5) + " s, writing " +
             out.string());

  // Inputs as absolute paths with their formats, so that `slampost report` finds and reads
  // them again from anywhere.
  report::ProcessFolderParams fp;
  fp.inputs = inputs;
  fp.report = !a.no_report;
  fp.started = t0;
  fp.parallel = par;
  fp.input = input_json(a, in, keyframes_from_model);
  json j;
  {
    const QuietStderr quiet;  // liboctomap reports on its own streams
    j = report::write_process_folder(out, in, r, cfg, fp);
  }

  std::string t = before_after_table(r, cfg);
  t += "  outputs in " + out.string() + " (" + fmt("%.2f", since(t0)) + " s)\n";
  if (!a.no_report) t += "  report: " + (out / "report.html").string() + "\n";
  for (const auto& w : r.warnings) t += "warning: " + w + "\n";
  if (j.contains("replaced")) t += replaced_note(out, j["replaced"]);
  emit(g, j, t);
  return 0;
}

}  // namespace

Command add_process_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<ProcessArgs>();
  CLI::App* c = app.add_subcommand(
      "process", "The main job: align, filter, upsample, evaluate and export an OctoMap");
  c->add_option("--map", a->map,
                "Map points (in the keyframes' frame): a cloud, a COLMAP model folder or a "
                "stella_vslam map database (.msg), whose keyframes serve without --keyframes")
      ->required();
  c->add_option("--keyframes", a->keyframes,
                "Keyframe trajectory in the map's frame (rays, alignment, trajectory filters); "
                "default: a model's own");
  c->add_option("--gt", a->gt,
                "Ground-truth trajectory: the map is aligned to it (Sim(3) by default)");
  c->add_option("--camera", a->camera,
                "Pinhole camera of the keyframes (YAML/JSON: width, height, fx, fy, cx, cy; the "
                "simulator's scenario.json; ORB-SLAM settings): the study's projective deviation");
  c->add_option("--reference", a->reference,
                "Dense reference surface (cloud or mesh) in the ground-truth frame: metrics");
  c->add_option("--out", a->out, "Output folder (created if missing)")->required();
  c->add_option(
      "--config", a->config,
      "Pipeline YAML (docs/PIPELINE.md); default: statistical and visibility filters, the "
      "robot's body cleared along its path, voxel-grid dilation with edge trim and free space");
  c->add_option("--format", a->format, "Trajectory format of --keyframes and --gt")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--keyframes-format", a->keyframes_format,
                "Trajectory format of --keyframes (default: --format)")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--gt-format", a->gt_format, "Trajectory format of --gt (default: --format)")
      ->check(CLI::IsMember(kTrajectoryFormats));
  c->add_option("--keyframes-times", a->keyframes_times,
                "KITTI times file for --keyframes (one time in seconds per pose)");
  c->add_option("--gt-times", a->gt_times,
                "KITTI times file for --gt (one time in seconds per pose)");
  c->add_flag("--no-filters", a->no_filters, "Skip the outlier filters");
  std::vector<std::string> upsamplers = upsampler_methods();
  std::string upsampler_list = "off";
  for (const auto& m : upsamplers) upsampler_list += ", " + m;
  upsamplers.insert(upsamplers.begin(), "off");
  c->add_option("--upsample", a->upsample_method,
                "Replace the chain's upsampler by this stage (keeping the values of the "
                "parameters both have): " +
                    upsampler_list)
      ->check(CLI::IsMember(upsamplers));
  c->add_option("--target-spacing", a->target_spacing,
                "Every upsampler's density target (docs/UPSAMPLING.md): auto (the stages' "
                "default), off, a length > 0 (map units) or Nx");
  c->add_flag("--no-upsample", a->no_upsample, "Skip upsampling");
  c->add_flag("--no-octomap", a->no_octomap, "Skip the OctoMap");
  c->add_flag("--no-rays", a->no_rays,
              "OctoMap: occupied cells only, no free space from keyframe rays");
  c->add_option("--resolution", a->resolution,
                "OctoMap resolution: a length or a multiple of the raw (aligned) map's spacing "
                "(2x)");
  c->add_option("--robot", a->robot_type,
                "Robot type: aerial (a ball about the camera) or ground (a cylinder on the "
                "ground under it; also writes map.pgm + map.yaml)")
      ->check(CLI::IsMember({"aerial", "ground"}));
  c->add_option("--robot-radius", a->robot_radius, "Robot radius (length or Nx; default 3x)");
  c->add_option("--robot-height", a->robot_height, "Ground robot: body height (length or Nx)");
  c->add_option("--camera-height", a->camera_height,
                "Ground robot: the camera above the ground (length or Nx; KITTI: 1.65)");
  c->add_option("--step", a->step,
                "Ground robot: obstacles lower than this are driven over (default 4x, at least "
                "the OctoMap resolution)");
  c->add_option("--up", a->up, "The world axis that points up: +z (default), -y (KITTI), ...")
      ->check(CLI::IsMember(kUpAxes));
  c->add_flag("--inflate-grid", a->inflate_grid, "Grow the 2D grid's obstacles by the radius");
  c->add_flag("--no-grid", a->no_grid, "Ground robot: no map.pgm / map.yaml");
  c->add_flag("--no-costmap", a->no_costmap, "Ground robot: no costmap.pgm / costmap.yaml");
  c->add_flag("--no-esdf", a->no_esdf, "No 3D distance field (esdf.bin) and no plan distances");
  c->add_option("--inflation-radius", a->inflation_radius,
                "Ground robot: the Nav2 costmap's inflation radius (default 2 x the radius)");
  c->add_option("--cost-scaling-factor", a->cost_scaling,
                "Ground robot: the Nav2 costmap's cost_scaling_factor (default 3 / radius)")
      ->check(CLI::PositiveNumber);
  c->add_option("--units", a->units,
                "m: the map is metric without --gt (metric robot defaults); auto (default): "
                "metres when aligned to --gt");
  c->add_option("--plans", a->plans,
                "Planner check: start/goal pairs on the flown path planned with OMPL in the raw "
                "and the processed map (default 10; 0: none)")
      ->check(CLI::Range(0, 100000));
  c->add_option("--plan-iterations", a->plan_iterations,
                "Planner check: RRTConnect iterations per plan (default 5000)")
      ->check(CLI::Range(1, 100000000));
  c->add_option("--unknown", a->unknown,
                "Planner check: unknown space is free (default) or occupied (the robot's centre "
                "stays in space the rays carved or its body flew through)")
      ->check(CLI::IsMember({"free", "occupied"}));
  c->add_option("--padding", a->padding,
                "Planner check: octree cells added to the robot's radius while planning; the "
                "clearance rule clears the padded body (default 0.5)")
      ->check(CLI::Range(0.0, 100.0));
  c->add_option("--tau", a->taus, "F-score threshold(s), ground-truth units (repeatable)");
  c->add_flag("--no-report", a->no_report, "Do not write report.html");
  c->add_flag("--stages", a->stages, "Also write every stage's cloud (stage_NN_name.ply)");
  c->footer(
      "Writes into --out: map.ply (final), removed.ply, mesh.ply (the mesh upsampler), map.bt,\n"
      "map.ot, summary.json, paths.json (the planner check's plans), report.html (one page,\n"
      "offline: renders, tables, plots, a 3D viewer), and for a ground robot map.pgm + map.yaml\n"
      "(ROS map_server / Nav2).\n"
      "Examples:\n"
      "  slampost process --map sim/map.ply --keyframes sim/keyframes.txt --gt "
      "sim/groundtruth_trajectory.txt "
      "--reference sim/reference.ply --out result\n"
      "  slampost process --map MapPoints.txt --keyframes KeyFrameTrajectory.txt --gt "
      "groundtruth.txt --out result --config pipeline.yaml --json\n"
      "  slampost process --map MapPoints.txt --keyframes KeyFrameTrajectory.txt --gt 00.txt "
      "--gt-format kitti --gt-times times.txt --out result");
  add_globals(c, g);

  return Command{c, [a, &g] { return run_process(g, *a); }};
}

}  // namespace slampost::cli
