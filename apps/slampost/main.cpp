// slampost command-line tool: parses arguments, calls the library, prints. No computation here.
#include "cli_common.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include "slampost/align/align.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/sim/shapes.hpp"

using namespace slampost;

using namespace slampost::cli;

int main(int argc, char** argv) {
  Globals g;
  CLI::App app{"slampost: post-processing of sparse visual-SLAM point-cloud maps", "slampost"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "slampost 0.1.0");
  app.add_flag("--json", g.json_out, "Print one JSON object on stdout (human text goes to stderr)");
  app.add_option("--threads", g.threads, "Worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
  app.add_flag("-q,--quiet", g.quiet, "No human-readable output on stderr");
  app.footer(
      "Examples:\n"
      "  slampost info scans/office1.pcd --json\n"
      "  slampost convert map.txt map.ply --binary\n"
      "  slampost generate sample.ply --shape planes --points 20000 --outliers 0.05\n"
      "  slampost filter statistical sample.ply clean.ply --k 50 --std 1.0\n"
      "  slampost upsample clean.ply dense.ply --method voxel-grid-dilation --search-radius 3x --voxel-size 0.5x --iterations 1\n"
      "  slampost align --est KeyFrameTrajectory.txt --gt groundtruth.txt --map MapPoints.txt -o map_gt.ply\n"
      "Exit codes: 0 success, 1 bad input or processing error, 2 usage error.");

  // Options are accepted before or after the subcommand.
  auto globals = [&](CLI::App* sub) { add_globals(sub, g); };

  // info
  std::string info_file, info_as = "cloud", info_times;
  std::string info_format = "auto";
  bool info_no_spacing = false;
  CLI::App* info = app.add_subcommand("info", "Describe a point cloud, mesh or trajectory file");
  info->add_option("FILE", info_file, "Input file (.ply .pcd .xyz .txt .csv .off, or a trajectory)")->required();
  info->add_option("--as", info_as, "Read as: cloud, mesh or trajectory")->check(CLI::IsMember({"cloud", "mesh", "trajectory"}));
  info->add_option("--format", info_format, "Trajectory format: auto, tum, kitti, euroc")->check(CLI::IsMember({"auto", "tum", "kitti", "euroc"}));
  info->add_option("--times", info_times, "KITTI times file (one time in seconds per pose)");
  info->add_flag("--no-spacing", info_no_spacing, "Skip the nearest-neighbour spacing statistics");
  info->footer("Examples:\n  slampost info map.ply --json\n  slampost info traj.txt --as trajectory --format tum");
  globals(info);

  // convert
  std::string conv_in, conv_out;
  bool c_ascii = false, c_binary = false, c_comp = false, c_be = false;
  CLI::App* conv = app.add_subcommand("convert", "Convert between cloud/mesh formats (by extension)");
  conv->add_option("IN", conv_in, "Input file")->required();
  conv->add_option("OUT", conv_out, "Output file (.ply .pcd .xyz .txt .csv .off)")->required();
  auto* fa = conv->add_flag("--ascii", c_ascii, "ASCII encoding");
  auto* fb = conv->add_flag("--binary", c_binary, "Binary encoding (default for PLY/PCD)");
  auto* fc = conv->add_flag("--compressed", c_comp, "PCD binary_compressed (LZF)");
  auto* fe = conv->add_flag("--big-endian", c_be, "PLY binary_big_endian");
  fa->excludes(fb, fc, fe);
  fb->excludes(fc, fe);
  fc->excludes(fe);
  conv->footer("Examples:\n  slampost convert office1.pcd office1.ply\n  slampost convert map.ply map.pcd --compressed");
  globals(conv);

  // generate
  std::string gen_out, gen_shape = "planes";
  sim::ShapeParams gp;
  gp.shape = sim::Shape::Planes;
  gp.points = 20000;
  gp.noise = 0.002;
  gp.outlier_fraction = 0.05;
  bool g_ascii = false;
  CLI::App* gen = app.add_subcommand("generate", "Write a deterministic sample of an analytic surface with labelled outliers");
  gen->add_option("OUT", gen_out, "Output cloud file")->required();
  gen->add_option("--shape", gen_shape, "sphere, plane, cube (volume) or planes (room corner)")->check(CLI::IsMember({"sphere", "plane", "cube", "planes"}));
  gen->add_option("--points", gp.points, "Surface points")->check(CLI::PositiveNumber);
  gen->add_option("--size", gp.size, "Radius or edge length (units)")->check(CLI::PositiveNumber);
  gen->add_option("--noise", gp.noise, "Gaussian noise std along the normal (units)")->check(CLI::NonNegativeNumber);
  gen->add_option("--outliers", gp.outlier_fraction, "Uniform outliers as a fraction of --points")->check(CLI::Range(0.0, 10.0));
  gen->add_option("--seed", gp.seed, "Random seed");
  gen->add_flag("--ascii", g_ascii, "ASCII encoding");
  gen->footer("Example:\n  slampost generate sample.ply --shape sphere --points 100000 --noise 0.001 --seed 7");
  globals(gen);

  // filter
  CLI::App* filt = app.add_subcommand("filter", "Outlier removal");
  filt->require_subcommand(1);
  std::string f_in, f_out, f_removed, f_radius;
  filters::StatisticalParams sp;
  filters::RadiusParams rp;
  double std_mul = 1.0;
  CLI::App* fst = filt->add_subcommand("statistical", "Statistical outlier removal (PCL semantics)");
  fst->add_option("IN", f_in, "Input cloud")->required();
  fst->add_option("OUT", f_out, "Output cloud (kept points)")->required();
  fst->add_option("--k", sp.k, "Neighbours per point, the point itself excluded")->default_val(50);
  fst->add_option("--std", std_mul, "Std-dev multiplier h: keep mean distance <= mean + h*std")->default_val(1.0);
  fst->add_flag("--negative", sp.negative, "Keep the outliers instead");
  fst->add_option("--removed", f_removed, "Also write the removed points here");
  fst->footer("Example:\n  slampost filter statistical map.ply clean.ply --k 50 --std 1.0 --removed outliers.ply --json");
  globals(fst);
  CLI::App* frad = filt->add_subcommand("radius", "Radius outlier removal (PCL semantics)");
  frad->add_option("IN", f_in, "Input cloud")->required();
  frad->add_option("OUT", f_out, "Output cloud (kept points)")->required();
  frad->add_option("--radius", f_radius, "Radius: a length (0.05) or a multiple of the median spacing (3x)")->required();
  frad->add_option("--min-neighbors", rp.min_neighbors, "Keep points with at least this many other points within the radius")->default_val(1);
  frad->add_flag("--negative", rp.negative, "Keep the outliers instead");
  frad->add_option("--removed", f_removed, "Also write the removed points here");
  frad->footer("Example:\n  slampost filter radius map.ply clean.ply --radius 3x --min-neighbors 4");
  globals(frad);
  std::string dup_mode = "keep";
  for (CLI::App* sub : {fst, frad})
    sub->add_option("--duplicates", dup_mode, "Exact duplicate positions: keep (PCL) or merge (collapse to the first copy before filtering)")
        ->check(CLI::IsMember({"keep", "merge"}));

  std::string f_traj, f_traj_format = "auto", f_maxdist, f_attr;
  double f_min_obs = 2;
  CLI::App* ftd = filt->add_subcommand("trajectory-distance", "Drop points farther than D from every camera/keyframe position");
  ftd->add_option("IN", f_in, "Input cloud")->required();
  ftd->add_option("OUT", f_out, "Output cloud (kept points)")->required();
  ftd->add_option("--trajectory", f_traj, "Trajectory in the map's frame (TUM, KITTI or EuRoC)")->required();
  ftd->add_option("--format", f_traj_format, "Trajectory format")->check(CLI::IsMember({"auto", "tum", "kitti", "euroc"}));
  ftd->add_option("--max-distance", f_maxdist, "D: a length, or a multiple of the map's median spacing (50x)")->required();
  ftd->add_option("--removed", f_removed, "Also write the removed points here");
  ftd->footer("Example:\n  slampost filter trajectory-distance MapPoints.txt near.ply --trajectory KeyFrameTrajectory.txt --max-distance 8");
  globals(ftd);
  std::string f_clear;
  CLI::App* ftc = filt->add_subcommand("trajectory-clearance", "Drop points closer than C to the camera path (the polyline through the poses)");
  ftc->add_option("IN", f_in, "Input cloud")->required();
  ftc->add_option("OUT", f_out, "Output cloud (kept points)")->required();
  ftc->add_option("--trajectory", f_traj, "Trajectory in the map's frame (TUM, KITTI or EuRoC)")->required();
  ftc->add_option("--format", f_traj_format, "Trajectory format")->check(CLI::IsMember({"auto", "tum", "kitti", "euroc"}));
  ftc->add_option("--clearance", f_clear, "C: a length, or a multiple of the map's median spacing (6.5x)")->required();
  ftc->add_option("--removed", f_removed, "Also write the removed points here");
  ftc->footer("Example:\n  slampost filter trajectory-clearance map.ply clear.ply --trajectory keyframes.txt --clearance 0.5");
  globals(ftc);
  CLI::App* fob = filt->add_subcommand("observations", "Keep points observed at least N times (needs a per-point observation attribute)");
  fob->add_option("IN", f_in, "Input cloud")->required();
  fob->add_option("OUT", f_out, "Output cloud (kept points)")->required();
  fob->add_option("--min", f_min_obs, "Minimum observation count")->required();
  fob->add_option("--attribute", f_attr, "Attribute holding the count (default: observations)");
  fob->add_option("--removed", f_removed, "Also write the removed points here");
  fob->footer("Example:\n  slampost filter observations map.ply clean.ply --min 3");
  globals(fob);
  CLI::App* fvd = filt->add_subcommand("viewing-distance", "Drop points farther than D from the keyframe that observed them");
  fvd->add_option("IN", f_in, "Input cloud with a per-point keyframe index")->required();
  fvd->add_option("OUT", f_out, "Output cloud (kept points)")->required();
  fvd->add_option("--keyframes", f_traj, "Keyframe trajectory the indices refer to")->required();
  fvd->add_option("--format", f_traj_format, "Trajectory format")->check(CLI::IsMember({"auto", "tum", "kitti", "euroc"}));
  fvd->add_option("--max-distance", f_maxdist, "D: a length, or a multiple of the map's median spacing")->required();
  fvd->add_option("--attribute", f_attr, "Attribute holding the keyframe index (default: first_keyframe)");
  fvd->add_option("--removed", f_removed, "Also write the removed points here");
  fvd->footer("Example:\n  slampost filter viewing-distance map.ply clean.ply --keyframes keyframes.txt --max-distance 5");
  globals(fvd);

  // align
  std::string al_est, al_gt, al_format = "auto", al_method = "sim3", al_map, al_map_out, al_traj_out, al_est_times, al_gt_times;
  align::AlignParams ap;
  CLI::App* alc = app.add_subcommand("align", "Align an estimated trajectory (and its map) to ground truth; APE statistics as evo_ape");
  alc->add_option("--est", al_est, "Estimated trajectory (the map's frame)")->required();
  alc->add_option("--gt", al_gt, "Ground-truth trajectory")->required();
  alc->add_option("--format", al_format, "Trajectory format of both files")->check(CLI::IsMember({"auto", "tum", "kitti", "euroc"}));
  alc->add_option("--method", al_method, "sim3 (evo -as), se3 (evo -a), per-axis (the study's Algorithm 2), origin, none")
      ->check(CLI::IsMember({"sim3", "se3", "per-axis", "origin", "none"}));
  alc->add_option("--t-max-diff", ap.association.t_max_diff, "Max. time difference for associating stamps (s)")->default_val(0.01);
  alc->add_option("--t-offset", ap.association.t_offset, "Time offset added to the estimate's stamps (s)")->default_val(0.0);
  alc->add_option("--n-to-align", ap.n_to_align, "Align on the first N pairs only (0 = all)")->default_val(0);
  alc->add_option("--map", al_map, "Map in the estimate's frame, brought into the ground-truth frame");
  alc->add_option("-o,--output", al_map_out, "Where to write the aligned map (needs --map)");
  alc->add_option("--aligned-trajectory", al_traj_out, "Write the aligned estimate here (TUM)");
  alc->add_option("--est-times", al_est_times, "KITTI times file for --est");
  alc->add_option("--gt-times", al_gt_times, "KITTI times file for --gt");
  alc->footer(
      "Examples:\n  slampost align --est KeyFrameTrajectory.txt --gt groundtruth.txt --map MapPoints.txt -o map_gt.ply --json\n"
      "  slampost align --est KITTI_00_ORB.txt --gt KITTI_00_gt.txt --method se3");
  globals(alc);

  // eval
  std::string ev_map, ev_ref, ev_crop = "none", ev_traj, ev_traj_format = "auto";
  std::vector<double> ev_taus;
  double ev_margin = 0.0, ev_crop_dist = 0.0;
  CLI::App* evc = app.add_subcommand("eval", "Score a map against a reference cloud or mesh (accuracy, completeness, F-score, ...)");
  evc->add_option("MAP", ev_map, "Map (in the reference's frame and units: align first)")->required();
  evc->add_option("--reference", ev_ref, "Dense reference cloud or triangle mesh (.ply/.off with faces)")->required();
  evc->add_option("--tau", ev_taus, "Distance threshold(s) for precision/recall/F-score (repeatable; default 0.05)");
  evc->add_option("--crop", ev_crop, "Crop the reference to what the map could see: none, box (map bbox + margin), trajectory")
      ->check(CLI::IsMember({"none", "box", "trajectory"}));
  evc->add_option("--crop-margin", ev_margin, "Margin for --crop box (units)");
  evc->add_option("--trajectory", ev_traj, "Trajectory for --crop trajectory (reference frame)");
  evc->add_option("--trajectory-format", ev_traj_format, "Its format")->check(CLI::IsMember({"auto", "tum", "kitti", "euroc"}));
  evc->add_option("--crop-distance", ev_crop_dist, "Keep reference points within this distance of the trajectory");
  evc->footer("Examples:\n  slampost eval map_gt.ply --reference reference.ply --tau 0.05 --tau 0.1 --json\n"
              "  slampost eval map_gt.ply --reference room.off --crop box --crop-margin 0.5");
  globals(evc);

  // Commands that live in their own files (cmd_*.cpp).
  std::vector<Command> commands;
  commands.push_back(add_upsample_command(app, g));
  commands.push_back(add_simulate_command(app, g));
  commands.push_back(add_process_command(app, g));
  commands.push_back(add_sweep_command(app, g));

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  const Parallel par{g.threads};
  try {
    for (const Command& c : commands)
      if (*c.app) return c.run();
    if (*info) {
      const auto t0 = std::chrono::steady_clock::now();
      json j;
      j["file"] = info_file;
      if (info_as == "trajectory") {
        io::TrajectoryReadOptions o;
        o.format = io::trajectory_format_from_string(info_format);
        o.kitti_times = info_times;
        const io::TrajectoryData d = io::read_trajectory(info_file, o);
        print_notes(g, info_file, d.report.notes);
        const Trajectory& t = d.trajectory;
        j["kind"] = "trajectory";
        j["format"] = d.report.format;
        j["poses"] = t.size();
        j["poses_in_file"] = d.report.poses_in_file;
        j["dropped_non_finite"] = d.report.dropped_non_finite;
        j["has_stamps"] = t.has_stamps();
        if (t.has_stamps()) {
          j["first_stamp"] = t.stamps.front();
          j["last_stamp"] = t.stamps.back();
          j["duration"] = t.stamps.back() - t.stamps.front();
        }
        j["path_length"] = t.path_length();
        j["notes"] = d.report.notes;
        j["seconds"] = {{"load", since(t0)}};
        char buf[256];
        std::snprintf(buf, sizeof buf, "%s: %s trajectory, %zu poses, path length %.3f%s\n", info_file.c_str(), d.report.format.c_str(), t.size(),
                      t.path_length(), t.has_stamps() ? "" : ", no timestamps");
        emit(g, j, buf);
        return 0;
      }
      const io::MeshData d = io::read_mesh(info_file);
      print_notes(g, info_file, d.report.notes);
      const double t_load = since(t0);
      const PointCloud& c = d.mesh.vertices;
      j["kind"] = d.mesh.triangles.empty() ? "cloud" : "mesh";
      j["points"] = c.size();
      const json rj = report_json(d.report);
      for (auto it = rj.begin(); it != rj.end(); ++it) j[it.key()] = it.value();
      json attrs = json::array();
      for (const auto& a : c.attributes) attrs.push_back({{"name", a.name}, {"type", std::string(to_string(a.type))}});
      j["has_colors"] = c.has_colors();
      j["has_normals"] = c.has_normals();
      j["attributes"] = attrs;
      const BoundingBox bb = bounding_box(c);
      j["bbox"] = {{"min", vec3(bb.min)}, {"max", vec3(bb.max)}, {"extent", vec3(bb.extent())}, {"diagonal", bb.diagonal()}};
      double t_sp = 0;
      search::SpacingStats s;
      if (!info_no_spacing) {
        const auto t1 = std::chrono::steady_clock::now();
        s = search::compute_spacing(c, par);
        t_sp = since(t1);
        j["spacing"] = {{"mean", s.mean}, {"median", s.median}, {"min", s.min}, {"max", s.max}, {"exact_duplicates", s.zero_distance}};
      }
      j["seconds"] = {{"load", t_load}, {"spacing", t_sp}};
      char buf[512];
      std::snprintf(buf, sizeof buf,
                    "%s: %s %s (%s), %zu points (%llu in file, %llu non-finite dropped)%s\n"
                    "  bbox [%.6g %.6g %.6g] .. [%.6g %.6g %.6g], diagonal %.6g\n",
                    info_file.c_str(), d.report.format.c_str(), d.mesh.triangles.empty() ? "cloud" : "mesh", d.report.encoding.c_str(), c.size(),
                    static_cast<unsigned long long>(d.report.points_in_file), static_cast<unsigned long long>(d.report.dropped_non_finite),
                    d.report.faces ? (", " + std::to_string(d.report.faces) + " triangles").c_str() : "", bb.min.x(), bb.min.y(), bb.min.z(),
                    bb.max.x(), bb.max.y(), bb.max.z(), bb.diagonal());
      std::string human = buf;
      if (!info_no_spacing) {
        std::snprintf(buf, sizeof buf, "  spacing: median %.6g, mean %.6g, max %.6g\n", s.median, s.mean, s.max);
        human += buf;
      }
      emit(g, j, human);
      return 0;
    }
    if (*conv) {
      const auto t0 = std::chrono::steady_clock::now();
      const io::MeshData d = io::read_mesh(conv_in);
      print_notes(g, conv_in, d.report.notes);
      const double t_load = since(t0);
      io::WriteOptions wo;
      wo.encoding = encoding_from_flags(c_ascii, c_binary, c_comp, c_be);
      wo.inputs = {conv_in};
      const auto t1 = std::chrono::steady_clock::now();
      if (io::format_from_extension(conv_out) == io::CloudFormat::Ply || io::format_from_extension(conv_out) == io::CloudFormat::Off)
        io::write_mesh(conv_out, d.mesh, wo);
      else
        io::write_cloud(conv_out, d.mesh.vertices, wo);
      json j;
      j["input"] = conv_in;
      j["output"] = conv_out;
      j["input_points"] = d.mesh.vertices.size();
      j["output_points"] = d.mesh.vertices.size();
      j["dropped_non_finite"] = d.report.dropped_non_finite;
      j["seconds"] = {{"load", t_load}, {"write", since(t1)}};
      emit(g, j, conv_in + " -> " + conv_out + ": " + std::to_string(d.mesh.vertices.size()) + " points\n");
      return 0;
    }
    if (*gen) {
      gp.shape = gen_shape == "sphere" ? sim::Shape::Sphere : gen_shape == "plane" ? sim::Shape::Plane : gen_shape == "cube" ? sim::Shape::Cube : sim::Shape::Planes;
      const auto t0 = std::chrono::steady_clock::now();
      const PointCloud c = sim::sample_shape(gp);
      io::WriteOptions wo;
      wo.encoding = g_ascii ? io::Encoding::Ascii : io::Encoding::Default;
      io::write_cloud(gen_out, c, wo);
      json j;
      j["output"] = gen_out;
      j["shape"] = gen_shape;
      j["output_points"] = c.size();
      j["surface_points"] = gp.points;
      j["outliers"] = c.size() - gp.points;
      j["noise"] = gp.noise;
      j["seed"] = gp.seed;
      j["seconds"] = since(t0);
      emit(g, j, gen_out + ": " + std::to_string(c.size()) + " points (" + std::to_string(c.size() - gp.points) + " labelled outliers)\n");
      return 0;
    }
    if (*alc) {
      const auto t0 = std::chrono::steady_clock::now();
      if (!al_map_out.empty() && al_map.empty()) throw ParameterError("-o/--output needs --map");
      if (!al_map.empty() && al_map_out.empty()) throw ParameterError("--map needs -o/--output for the aligned map");
      if (!std::isfinite(ap.association.t_max_diff) || ap.association.t_max_diff < 0) throw ParameterError("--t-max-diff must be >= 0");
      ap.method = align::method_from_string(al_method);
      io::TrajectoryReadOptions o;
      o.format = io::trajectory_format_from_string(al_format);
      o.kitti_times = al_est_times;
      const io::TrajectoryData est = io::read_trajectory(al_est, o);
      o.kitti_times = al_gt_times;
      const io::TrajectoryData gt = io::read_trajectory(al_gt, o);
      print_notes(g, al_est, est.report.notes);
      print_notes(g, al_gt, gt.report.notes);
      const align::AlignResult r = align::align_trajectories(gt.trajectory, est.trajectory, ap);
      json j;
      j["est"] = al_est;
      j["gt"] = al_gt;
      j["est_poses"] = est.trajectory.size();
      j["gt_poses"] = gt.trajectory.size();
      j["method"] = al_method;
      j["association"] = r.association.by_index ? "index" : "timestamps";
      j["t_max_diff"] = ap.association.t_max_diff;
      j["t_offset"] = ap.association.t_offset;
      j["pairs"] = r.ape.pairs;
      j["aligned_on"] = ap.n_to_align ? std::min(ap.n_to_align, r.ape.pairs) : r.ape.pairs;
      j["rmse"] = r.ape.rmse;
      j["mean"] = r.ape.mean;
      j["median"] = r.ape.median;
      j["std"] = r.ape.std;
      j["min"] = r.ape.min;
      j["max"] = r.ape.max;
      j["scale"] = r.alignment.scale;
      if (ap.method == align::Method::PerAxis) j["axis_scale"] = {r.alignment.axis_scale.x(), r.alignment.axis_scale.y(), r.alignment.axis_scale.z()};
      json R = json::array();
      for (int a = 0; a < 3; ++a) R.push_back({r.alignment.rotation(a, 0), r.alignment.rotation(a, 1), r.alignment.rotation(a, 2)});
      j["rotation"] = R;
      j["translation"] = {r.alignment.translation.x(), r.alignment.translation.y(), r.alignment.translation.z()};
      j["notes"] = est.report.notes;
      std::vector<fs::path> inputs{al_est, al_gt};
      for (const auto& t : {al_est_times, al_gt_times})
        if (!t.empty()) inputs.push_back(t);
      if (!al_map.empty()) {
        inputs.push_back(al_map);
        const io::CloudData m = load(g, al_map);
        const PointCloud aligned = align::apply(r.alignment, m.cloud);
        io::WriteOptions wo;
        wo.inputs = inputs;
        io::write_cloud(al_map_out, aligned, wo);
        const BoundingBox bb = bounding_box(aligned);
        j["map"] = {{"input", al_map}, {"output", al_map_out}, {"input_points", m.cloud.size()}, {"output_points", aligned.size()},
                    {"bbox", {{"min", vec3(bb.min)}, {"max", vec3(bb.max)}, {"diagonal", bb.diagonal()}}}};
      }
      if (!al_map_out.empty()) inputs.push_back(al_map_out);  // the trajectory must not replace the map just written
      if (!al_traj_out.empty()) io::write_trajectory(al_traj_out, align::apply(r.alignment, est.trajectory), io::TrajectoryFormat::Tum, inputs);
      j["seconds"] = since(t0);
      char buf[512];
      std::snprintf(buf, sizeof buf, "%s alignment on %zu pairs: APE rmse %.6f, mean %.6f, median %.6f, std %.6f, min %.6f, max %.6f, scale %.6f\n",
                    al_method.c_str(), r.ape.pairs, r.ape.rmse, r.ape.mean, r.ape.median, r.ape.std, r.ape.min, r.ape.max, r.alignment.scale);
      std::string human = buf;
      if (!al_map.empty()) human += "aligned map written to " + al_map_out + "\n";
      emit(g, j, human);
      return 0;
    }
    if (*evc) {
      const auto t0 = std::chrono::steady_clock::now();
      metrics::EvalParams ep;
      if (!ev_taus.empty()) ep.taus = ev_taus;
      for (double t : ep.taus)
        if (!(t > 0) || !std::isfinite(t)) throw ParameterError("--tau must be a finite number > 0");
      ep.crop = ev_crop == "box" ? metrics::Crop::MapBox : ev_crop == "trajectory" ? metrics::Crop::Trajectory : metrics::Crop::None;
      ep.crop_margin = ev_margin;
      ep.crop_distance = ev_crop_dist;
      ep.parallel = par;
      if (ep.crop == metrics::Crop::Trajectory && (ev_traj.empty() || !(ev_crop_dist > 0)))
        throw ParameterError("--crop trajectory needs --trajectory and --crop-distance > 0");
      Trajectory traj;
      if (!ev_traj.empty()) {
        io::TrajectoryReadOptions o;
        o.format = io::trajectory_format_from_string(ev_traj_format);
        traj = io::read_trajectory(ev_traj, o).trajectory;
        ep.trajectory = &traj;
      }
      const io::CloudData m = load(g, ev_map);
      const io::MeshData ref = io::read_mesh(ev_ref);
      print_notes(g, ev_ref, ref.report.notes);
      const metrics::EvalResult r = metrics::evaluate(m.cloud, ref.mesh, ep);
      json j;
      j["map"] = ev_map;
      j["reference"] = ev_ref;
      j["map_points"] = r.map_points;
      j["input_points"] = r.map_points;
      j["reference_points"] = r.reference_points;
      j["reference_triangles"] = r.reference_triangles;
      j["crop"] = r.crop;
      j["reference_diagonal"] = r.reference_diagonal;
      j["accuracy_mean"] = r.accuracy_mean;
      j["accuracy_median"] = r.accuracy_median;
      j["accuracy_rmse"] = r.accuracy_rmse;
      j["accuracy_max"] = r.accuracy_max;
      j["deviation_pct"] = r.deviation_pct;
      j["completeness_mean"] = r.completeness_mean;
      j["completeness_median"] = r.completeness_median;
      j["completeness_max"] = r.completeness_max;
      j["tau"] = r.per_tau[0].tau;
      j["precision"] = r.per_tau[0].precision;
      j["recall"] = r.per_tau[0].recall;
      j["fscore"] = r.per_tau[0].fscore;
      json pt = json::array();
      for (const auto& t : r.per_tau) pt.push_back({{"tau", t.tau}, {"precision", t.precision}, {"recall", t.recall}, {"fscore", t.fscore}});
      j["per_tau"] = pt;
      j["chamfer"] = r.chamfer;
      j["hausdorff"] = r.hausdorff;
      if (r.has_labels)
        j["labels"] = {{"labelled_outliers", r.labelled_outliers}, {"inlier_accuracy_mean", r.inlier_accuracy_mean}, {"outlier_accuracy_mean", r.outlier_accuracy_mean}};
      j["seconds"] = {{"evaluate", r.seconds}, {"total", since(t0)}};
      char buf[512];
      std::snprintf(buf, sizeof buf,
                    "%zu map points vs %zu reference points%s: accuracy mean %.6g (deviation %.4f %%), completeness mean %.6g,\n"
                    "  tau %.4g: precision %.4f recall %.4f F-score %.4f; Chamfer %.6g, Hausdorff %.6g\n",
                    r.map_points, r.reference_points, r.reference_triangles ? " (mesh samples)" : "", r.accuracy_mean, r.deviation_pct, r.completeness_mean,
                    r.per_tau[0].tau, r.per_tau[0].precision, r.per_tau[0].recall, r.per_tau[0].fscore, r.chamfer, r.hausdorff);
      emit(g, j, buf);
      return 0;
    }
    if (*filt) {
      const auto t0 = std::chrono::steady_clock::now();
      if (!f_removed.empty() && fs::exists(f_removed) && fs::exists(f_out) && fs::equivalent(f_removed, f_out))
        throw ParameterError("--removed and OUT name the same file");
      sp.parallel = par;
      rp.parallel = par;
      sp.std_mul = std_mul;
      sp.duplicates = rp.duplicates = dup_mode == "merge" ? filters::Duplicates::Merge : filters::Duplicates::Keep;
      // Validate every parameter before loading anything.
      if (*fst) {
        if (sp.k < 1) throw ParameterError("--k must be >= 1, got " + std::to_string(sp.k));
        if (!std::isfinite(sp.std_mul)) throw ParameterError("--std must be a finite number");
      }
      search::Length len;
      if (*frad) {
        len = search::parse_length(f_radius, "--radius");
        if (len.value <= 0) throw ParameterError("--radius must be > 0");
        if (rp.min_neighbors < 0) throw ParameterError("--min-neighbors must be >= 0");
      }
      if (*ftd || *fvd) len = search::parse_length(f_maxdist, "--max-distance");
      if (*ftc) {
        len = search::parse_length(f_clear, "--clearance");
        if (!(len.value >= 0)) throw ParameterError("--clearance must be >= 0, got " + f_clear);
      }
      if (*fob && !std::isfinite(f_min_obs)) throw ParameterError("--min must be a finite number");
      const io::CloudData d = load(g, f_in);
      const double t_load = since(t0);
      json j;
      j["input"] = f_in;
      j["output"] = f_out;
      j["input_points"] = d.cloud.size();
      j["dropped_non_finite"] = d.report.dropped_non_finite;
      double median = 0;
      if (len.relative) {
        median = search::compute_spacing(d.cloud, par).median;
        if (!(median > 0)) throw InputError(f_in + ": the median spacing is 0 (duplicate points): give the length as an absolute value");
      }
      Trajectory traj;
      if (*ftd || *fvd || *ftc) {
        io::TrajectoryReadOptions o;
        o.format = io::trajectory_format_from_string(f_traj_format);
        const io::TrajectoryData td = io::read_trajectory(f_traj, o);
        print_notes(g, f_traj, td.report.notes);
        traj = td.trajectory;
        j["trajectory"] = f_traj;
        j["trajectory_poses"] = traj.size();
      }
      filters::FilterResult res;
      if (*fst) {
        const filters::StatisticalResult r = filters::statistical_outlier_removal(d.cloud, sp);
        j["filter"] = "statistical";
        j["parameters"] = {{"k", sp.k}, {"std", sp.std_mul}, {"negative", sp.negative}, {"duplicates", dup_mode}};
        j["statistics"] = {{"mean", r.mean}, {"std", r.stddev}, {"threshold", r.threshold}};
        res = r;
      } else if (*frad) {
        rp.radius = len.resolve(median);
        const filters::RadiusResult r = filters::radius_outlier_removal(d.cloud, rp);
        j["filter"] = "radius";
        j["parameters"] = {{"radius", rp.radius}, {"radius_arg", f_radius}, {"min_neighbors", rp.min_neighbors}, {"negative", rp.negative}, {"duplicates", dup_mode}};
        res = r;
      } else if (*ftd) {
        filters::TrajectoryDistanceParams tp;
        tp.max_distance = len.resolve(median);
        tp.parallel = par;
        const filters::TrajectoryDistanceResult r = filters::trajectory_distance_filter(d.cloud, traj, tp);
        j["filter"] = "trajectory-distance";
        j["parameters"] = {{"max_distance", tp.max_distance}, {"max_distance_arg", f_maxdist}};
        double dmax = 0;
        for (double x : r.distances) dmax = std::max(dmax, x);
        j["statistics"] = {{"max_point_distance", dmax}};
        res = r;
      } else if (*ftc) {
        filters::TrajectoryClearanceParams tp;
        tp.clearance = len.resolve(median);
        tp.parallel = par;
        res = filters::trajectory_clearance_filter(d.cloud, traj, tp);
        j["filter"] = "trajectory-clearance";
        j["parameters"] = {{"clearance", tp.clearance}, {"clearance_arg", f_clear}};
      } else if (*fob) {
        filters::ObservationParams op;
        if (!f_attr.empty()) op.attribute = f_attr;
        op.min_observations = f_min_obs;
        res = filters::observation_filter(d.cloud, op);
        j["filter"] = "observations";
        j["parameters"] = {{"min", op.min_observations}, {"attribute", op.attribute}};
      } else {
        filters::ViewingDistanceParams vp;
        if (!f_attr.empty()) vp.attribute = f_attr;
        vp.max_distance = len.resolve(median);
        res = filters::viewing_distance_filter(d.cloud, traj, vp);
        j["filter"] = "viewing-distance";
        j["parameters"] = {{"max_distance", vp.max_distance}, {"max_distance_arg", f_maxdist}, {"attribute", vp.attribute}};
      }
      if (len.relative) j["parameters"]["median_spacing"] = median;
      j["kept"] = res.kept.size();
      j["removed"] = res.removed.size();
      if (!res.merged.empty()) j["merged_duplicates"] = res.merged.size();
      j["output_points"] = res.kept.size();
      if (auto ls = label_scores(d.cloud, res); !ls.is_null()) j["labels"] = ls;
      io::WriteOptions wo;
      wo.inputs = {f_in};
      if (!f_traj.empty()) wo.inputs.push_back(f_traj);
      const auto t1 = std::chrono::steady_clock::now();
      io::write_cloud(f_out, d.cloud.select(res.kept), wo);
      if (!f_removed.empty()) {
        wo.inputs.push_back(f_out);
        io::write_cloud(f_removed, d.cloud.select(res.removed), wo);
      }
      j["seconds"] = {{"load", t_load}, {"filter", res.seconds}, {"write", since(t1)}, {"total", since(t0)}};
      char buf[256];
      std::snprintf(buf, sizeof buf, "%s filter: %zu points -> %zu kept, %zu removed (%.3f s)\n", j["filter"].get<std::string>().c_str(), d.cloud.size(),
                    res.kept.size(), res.removed.size(), res.seconds);
      std::string human = buf;
      if (j.contains("labels")) {
        std::snprintf(buf, sizeof buf, "  labelled outliers: %zu of %zu removed (precision %.3f, recall %.3f)\n", j["labels"]["removed_labelled_outliers"].get<std::size_t>(),
                      j["labels"]["labelled_outliers"].get<std::size_t>(), j["labels"]["precision"].get<double>(), j["labels"]["recall"].get<double>());
        human += buf;
      }
      emit(g, j, human);
      return 0;
    }
  } catch (const ParameterError& e) {
    std::cerr << "slampost: error: " << e.what() << "\n";
    return 2;
  } catch (const Error& e) {
    std::cerr << "slampost: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "slampost: error: " << e.what() << "\n";
    return 1;
  }
  return 2;
}
