// slampost simulate: a sparse vSLAM map with exact ground truth (parse, call, print).
#include <cstdio>
#include <memory>
#include <string>

#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/io/file.hpp"
#include "slampost/sim/simulator.hpp"

namespace slampost::cli {

namespace {

struct SimulateArgs {
  std::string preset = "fr2-desk", out, scene, trajectory, keyframes, path;
  std::uint64_t seed = 1;
  std::size_t segments = 0, features = 0;
  double outlier_rate = -1, gross_rate = -1, scale = -1, ref_spacing = -1;
  long long min_points = -1;
  bool force = false, no_scene_scaling = false, obstacles = false, observer_lists = false;
};

/// `v` in "%g": the preset's values in the help.
std::string help_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

json stats_json(const sim::SimResult& r) {
  const sim::SimStats& s = r.stats;
  json j;
  j["points"] = s.points;
  j["outliers"] = s.outliers;
  j["gross_outliers"] = s.gross_outliers;
  j["outlier_share"] = s.outlier_share;
  j["keyframes"] = s.keyframes;
  j["frames"] = s.frames;
  j["candidates"] = s.candidates;
  j["detections"] = s.detections;
  j["mean_observations"] = s.mean_observations;
  j["median_spacing"] = s.median_spacing;
  j["median_spacing_metric"] = s.median_spacing_metric;
  j["extent"] = {s.extent.x(), s.extent.y(), s.extent.z()};
  j["extent_metric"] = {s.extent_metric.x(), s.extent_metric.y(), s.extent_metric.z()};
  j["path_length"] = s.path_length;
  j["reference_points"] = s.reference_points;
  j["scale"] = r.transform.scale;
  j["seconds"] = s.seconds;
  j["seconds_reference"] = s.seconds_reference;
  return j;
}

std::string segment_name(std::size_t i) {
  char name[32];
  std::snprintf(name, sizeof name, "seg_%03zu", i);
  return name;
}

/// The simulator's parameters: the preset's, with the flags given.
sim::SimParams simulate_params(const SimulateArgs& a) {
  sim::SimParams p = sim::preset(a.preset);
  p.seed = a.seed;
  if (!a.scene.empty()) p.scene_file = a.scene;
  if (!a.trajectory.empty()) p.trajectory_file = a.trajectory;
  if (!a.path.empty()) {
    if (a.path == "ring" || a.path == "front" || a.path == "flythrough")
      p.path = sim::scan_path_from_string(a.path);
    else if (fs::is_regular_file(a.path))
      p.trajectory_file = a.path;  // a TUM trajectory file
    else
      throw ParameterError(
          "--path '" + a.path +
          "': expected ring, front, flythrough or an existing TUM trajectory file");
  }
  if (a.no_scene_scaling) p.scale_to_scene = false;
  if (a.obstacles) p.obstacles = true;
  if (a.min_points >= 0) p.min_map_points = static_cast<std::size_t>(a.min_points);
  if (a.outlier_rate >= 0) p.outlier_rate = a.outlier_rate;
  if (a.gross_rate >= 0) p.gross_outlier_rate = a.gross_rate;
  if (a.scale > 0) p.scale = a.scale;
  if (a.features > 0) p.features = a.features;
  if (a.ref_spacing > 0) p.reference_spacing = a.ref_spacing;
  if (!a.keyframes.empty()) {
    const std::string& k = a.keyframes;
    try {
      std::size_t used = 0;
      if (k.back() == 'm') {
        p.keyframe_translation = std::stod(k.substr(0, k.size() - 1), &used);
        if (used != k.size() - 1 || !(p.keyframe_translation > 0)) throw ParameterError("");
      } else {
        const long long n = std::stoll(k, &used);
        if (used != k.size() || n < 2) throw ParameterError("");
        p.keyframes = static_cast<std::size_t>(n);
      }
    } catch (const std::exception&) {
      throw ParameterError("--keyframes '" + k + "': expected a count >= 2 or a spacing like 0.1m");
    }
  }
  return p;
}

int run_simulate(const Globals& g, SimulateArgs& a) {
  const auto t0 = std::chrono::steady_clock::now();
  const sim::SimParams p = simulate_params(a);
  const Parallel par{g.threads};
  const fs::path out = a.out;
  if (fs::exists(out) && !fs::is_directory(out))
    throw ParameterError("--out " + out.string() +
                         ": is a file, expected a folder for the simulated map");
  const std::size_t nseg = a.segments;
  std::vector<fs::path> inputs;
  if (!p.scene_file.empty()) inputs.push_back(p.scene_file);
  if (!p.trajectory_file.empty()) inputs.push_back(p.trajectory_file);
  // Every output folder and file, before any work.
  auto guard = [&](const fs::path& dir) {
    io::check_output_folder(dir, sim::sim_output_names(), inputs);
    if (!a.force && fs::exists(dir / "map.ply"))
      throw ParameterError(dir.string() + " already holds a map.ply (use --force to overwrite)");
  };
  if (nseg == 0) {
    guard(out);
  } else {
    io::check_output_folder(out, std::vector<std::string>{"segments.json"}, inputs);
    for (std::size_t i = 0; i < nseg; ++i) guard(out / segment_name(i));
  }
  json j;
  j["command"] = "simulate";
  j["preset"] = a.preset;
  j["seed"] = a.seed;
  j["out"] = out.string();
  std::string human;
  char buf[512];
  auto one = [&](const fs::path& dir, std::uint64_t segment) {
    sim::SimParams q = p;
    q.segment = segment;
    const sim::SimResult r = sim::simulate(q, par);
    const auto files = sim::write_sim_outputs(dir, r, inputs, par, a.observer_lists);
    json s = stats_json(r);
    s["dir"] = dir.string();
    json f = json::array();
    for (const auto& x : files) f.push_back(x.string());
    s["files"] = f;
    std::snprintf(
        buf, sizeof buf,
        "%s: %zu points (%zu outliers, %.1f %%), %zu keyframes of %zu frames, median "
        "spacing %.4f m, extent %.2f x %.2f x %.2f m, scale %.3f (%.2f s)\n",
        dir.string().c_str(), r.stats.points, r.stats.outliers, 100.0 * r.stats.outlier_share,
        r.stats.keyframes, r.stats.frames, r.stats.median_spacing_metric, r.stats.extent_metric.x(),
        r.stats.extent_metric.y(), r.stats.extent_metric.z(), r.transform.scale, r.stats.seconds);
    if (!g.json_out && !g.quiet) std::cerr << buf;
    return s;
  };
  if (nseg == 0) {
    json s = one(out, 0);
    for (auto it = s.begin(); it != s.end(); ++it) j[it.key()] = it.value();
  } else {
    json segs = json::array();
    std::size_t total = 0, outl = 0;
    for (std::size_t i = 0; i < nseg; ++i) {
      const std::string name = segment_name(i);
      json s = one(out / name, i);
      total += s["points"].get<std::size_t>();
      outl += s["outliers"].get<std::size_t>();
      s["name"] = name;
      s["segment_seed"] = sim::segment_seed(a.seed, i);
      segs.push_back(s);
    }
    json list;
    list["preset"] = a.preset;
    list["seed"] = a.seed;
    json lst = json::array();
    for (const auto& s : segs)
      lst.push_back({{"name", s["name"]},
                     {"segment_seed", s["segment_seed"]},
                     {"points", s["points"]},
                     {"outliers", s["outliers"]},
                     {"keyframes", s["keyframes"]}});
    list["segments"] = lst;
    io::write_file_atomic(out / "segments.json", list.dump(2) + "\n");
    j["segments"] = segs;
    j["points"] = total;
    j["outliers"] = outl;
    std::snprintf(buf, sizeof buf, "%zu segments, %zu points in all; list in %s\n", nseg, total,
                  (out / "segments.json").string().c_str());
    human += buf;
  }
  j["seconds_total"] = since(t0);
  emit(g, j, human);
  return 0;
}

}  // namespace

Command add_simulate_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<SimulateArgs>();
  CLI::App* sub = app.add_subcommand(
      "simulate",
      "Generate a sparse vSLAM map with exact ground truth (labels, trajectories, surface)");
  std::string names;
  for (const auto& n : sim::preset_names()) names += (names.empty() ? "" : ", ") + n;
  sub->add_option("--preset", a->preset, "Preset: " + names)->default_val("fr2-desk");
  sub->add_option("--seed", a->seed, "Random seed (same seed: byte-identical files)");
  sub->add_option("--out", a->out, "Output folder")->required();
  sub->add_option("--segments", a->segments,
                  "Write N distinct segments DIR/seg_000 ... and DIR/segments.json")
      ->check(CLI::Range(1, 10000));
  sub->add_option("--scene", a->scene,
                  "External scene: mesh (PLY/OFF with faces) or dense cloud (PLY/PCD/XYZ), metres");
  sub->add_option("--trajectory", a->trajectory,
                  "Camera path (TUM, world frame, metres) replacing the built-in one");
  sub->add_option("--path", a->path,
                  "Path through a --scene: ring (orbit), front (past its largest face), "
                  "flythrough (through its middle), or a TUM trajectory FILE");
  sub->add_flag("--obstacles", a->obstacles,
                "Built-in scenes: plain obstacles in the way of straight lines between positions "
                "of the path, which the path goes round (for the planner's check, PLANNING.md)");
  sub->add_flag("--no-scene-scaling", a->no_scene_scaling,
                "Take a --scene's lengths as metres instead of scaling them to its diagonal / 4 m");
  sub->add_option("--min-points", a->min_points,
                  "Fail when the map has fewer inlier points than this (default 500; 0: never)")
      ->check(CLI::Range(0LL, 1000000000LL));
  // The preset's values are the defaults of the options below (the CLI's -1: "not given").
  const sim::SimParams d = sim::preset("fr2-desk");
  auto preset_default = [](const std::string& v) {
    return " (default: the preset's; fr2-desk: " + v + ")";
  };
  sub->add_option("--outlier-rate", a->outlier_rate,
                  "Share of false-match outliers" + preset_default(help_number(d.outlier_rate)))
      ->check(CLI::Range(0.0, 0.9));
  sub->add_option(
         "--gross-outlier-rate", a->gross_rate,
         "Share of far-away gross outliers" + preset_default(help_number(d.gross_outlier_rate)))
      ->check(CLI::Range(0.0, 0.5));
  sub->add_option("--scale", a->scale,
                  "Fix the map scale s (map = s R world + t) (default: drawn from the seed in [" +
                      help_number(d.scale_min) + ", " + help_number(d.scale_max) + "])")
      ->check(CLI::PositiveNumber);
  sub->add_option(
      "--keyframes", a->keyframes,
      "Keyframes: a count (e.g. 150: evenly spaced frames) or a spacing in metres (e.g. 0.1m) "
      "(default: the preset's rule, ORB-SLAM's: a keyframe after " +
          help_number(d.keyframe_translation) + " m or " + help_number(d.keyframe_rotation) +
          " rad of motion on fr2-desk)");
  sub->add_option("--features", a->features,
                  "ORB features per keyframe" + preset_default(std::to_string(d.features)))
      ->check(CLI::Range(1, 100000));
  sub->add_option("--reference-spacing", a->ref_spacing,
                  "Spacing of the dense reference samples (m)" +
                      preset_default(help_number(d.reference_spacing) + " m"))
      ->check(CLI::PositiveNumber);
  sub->add_flag("--force", a->force, "Write into a folder that already holds a map.ply");
  sub->add_flag("--observer-lists", a->observer_lists,
                "map.ply also lists every keyframe that observed each point (the PLY list "
                "property `keyframes`, as a COLMAP or stella_vslam model or docs/EXPORT.md's "
                "ORB-SLAM export gives): the rays of the visibility filter and the OctoMap start "
                "at each of them");
  sub->footer(
      "Examples:\n"
      "  slampost simulate --preset fr2-desk --seed 1 --out out/sim\n"
      "  slampost simulate --preset tum-indoor-10m --segments 65 --out out/indoor --json\n"
      "  slampost simulate --scene ../shared/data/scans/milk.pcd --path front --out out/milk\n"
      "  slampost simulate --preset scan-office --out out/office   (reads $SLAMPOST_DATA or\n"
      "    ../shared/data)\n"
      "Files: map.ply (is_outlier, observations, first_keyframe), keyframes.txt,\n"
      "  estimated_trajectory.txt (map frame), groundtruth_trajectory.txt (metric), reference.ply\n"
      "  (visible surface samples), reference_full.ply, scene.ply, scenario.json.");
  add_globals(sub, g);

  return Command{sub, [a, &g] { return run_simulate(g, *a); }};
}

}  // namespace slampost::cli
