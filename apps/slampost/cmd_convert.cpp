// slampost convert: between cloud and mesh formats (argument handling and printing only).
#include "cli_common.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/pipeline.hpp"

namespace slampost::cli {

namespace {

struct ConvertArgs {
  std::string in, out, keyframes_out, keyframes, camera;
  bool ascii = false, binary = false, compressed = false, big_endian = false;
};

enum class Output { Cloud, Colmap, Stella };

/// A .msg file is a stella_vslam map; a folder (existing, ending in '/', or a name without an
/// extension) a COLMAP model; anything else a cloud or mesh file.
Output output_kind(const std::string& out) {
  const fs::path p(out);
  if (p.extension() == ".msg") return Output::Stella;
  std::error_code ec;
  if (out.back() == '/' || fs::is_directory(p, ec) || p.extension().empty()) return Output::Colmap;
  return Output::Cloud;
}

/// Writes a sparse model (COLMAP folder or stella_vslam map) from IN: a model as it is, or a
/// cloud with the keyframes of --keyframes (line k is keyframe k of its `keyframes` lists).
int write_model(const Globals& g, const ConvertArgs& a, Output kind) {
  const auto t0 = std::chrono::steady_clock::now();
  if (a.compressed || a.big_endian || (kind == Output::Stella && (a.ascii || a.binary)))
    throw ParameterError(
        a.out + ": " +
        (kind == Output::Stella
             ? "a stella_vslam map has one encoding (msgpack): no encoding flag"
             : "a COLMAP model is --binary (.bin, the default) or --ascii (.txt)"));
  if (!a.keyframes_out.empty())
    throw ParameterError("--keyframes-out: the model written holds the keyframes");
  std::vector<fs::path> inputs{a.in};
  if (!a.keyframes.empty()) inputs.emplace_back(a.keyframes);
  if (!a.camera.empty()) inputs.emplace_back(a.camera);
  if (kind == Output::Colmap) {
    const char* ext = a.ascii ? ".txt" : ".bin";
    std::vector<std::string> names;
    for (const char* f : {"cameras", "images", "points3D"}) names.push_back(f + std::string(ext));
    io::check_output_folder(a.out, names, inputs);
  } else {
    io::check_outputs(std::vector<fs::path>{a.out}, inputs);
  }
  io::SparseModel m;
  if (io::is_sparse_model(a.in)) {
    if (!a.keyframes.empty())
      throw ParameterError("--keyframes: " + a.in +
                           " is a sparse model, with keyframes of its own");
    m = io::read_sparse_model(a.in);
  } else {
    io::CloudData c =
        io::read_cloud(a.in, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}});
    m.points = std::move(c.cloud);
    m.report = std::move(c.report);
    if (!a.keyframes.empty()) {
      m.keyframes = io::read_trajectory(a.keyframes).trajectory;
    } else if (m.points.find_list("keyframes")) {
      throw ParameterError(a.in +
                           " lists the keyframes that observed each point: give them with "
                           "--keyframes FILE (line k is keyframe k)");
    }
  }
  if (!a.camera.empty()) {
    if (!m.cameras.empty())
      throw ParameterError("--camera: " + a.in + " is a sparse model with cameras of its own");
    const PinholeCamera c = pipeline::read_camera(a.camera);
    m.cameras = {{1,
                  "1",
                  "PINHOLE",
                  static_cast<std::uint64_t>(c.width),
                  static_cast<std::uint64_t>(c.height),
                  {c.fx, c.fy, c.cx, c.cy}}};
    m.keyframe_camera.assign(m.keyframes.size(), 0);
  } else if (m.cameras.empty()) {
    m.report.notes.push_back(
        "no camera given: the model gets one PINHOLE camera of 640 x 480 pixels, fx = fy = 640, "
        "centred (--camera FILE gives the real one)");
  }
  if (kind == Output::Colmap && !m.points.empty() && !m.points.find_list("keyframes") &&
      m.points.find_attribute("first_keyframe"))
    m.report.notes.push_back(
        "no lists of observing keyframes: each point's track is its first_keyframe alone");
  print_notes(g, a.in, m.report.notes);
  const double t_load = since(t0);
  const auto t1 = std::chrono::steady_clock::now();
  if (kind == Output::Colmap) {
    io::write_colmap_model(a.out, m, !a.ascii, inputs);
  } else {
    io::ensure_not_input(a.out, inputs);
    io::write_file_atomic(a.out, io::serialize_stella_msgpack(m));
  }
  json j;
  j["input"] = a.in;
  j["output"] = a.out;
  j["output_format"] = kind == Output::Stella ? "stella_vslam"
                       : a.ascii              ? "colmap-text"
                                              : "colmap-binary";
  j["keyframes"] = m.keyframes.size();
  if (m.cameras.empty()) {
    j["camera"] = "default";
  } else {
    j["camera"] = {{"model", m.cameras[0].model},
                   {"width", m.cameras[0].width},
                   {"height", m.cameras[0].height},
                   {"params", m.cameras[0].params}};
  }
  j["notes"] = m.report.notes;
  j["input_points"] = m.points.size();
  j["output_points"] = m.points.size();
  j["dropped_non_finite"] = m.report.dropped_non_finite;
  j["seconds"] = {{"load", t_load}, {"write", since(t1)}};
  emit(g, j,
       a.in + " -> " + a.out + ": " + std::to_string(m.points.size()) + " points, " +
           std::to_string(m.keyframes.size()) + " keyframes (" +
           j["output_format"].get<std::string>() + ")\n");
  return 0;
}

int run_convert(const Globals& g, const ConvertArgs& a) {
  if (a.out.empty()) throw ParameterError("OUT: an empty path");
  if (const Output kind = output_kind(a.out); kind != Output::Cloud) return write_model(g, a, kind);
  if (!a.keyframes.empty() || !a.camera.empty())
    throw ParameterError(std::string(a.camera.empty() ? "--keyframes" : "--camera") +
                         ": only for a sparse model as OUT (a COLMAP folder or a .msg)");
  const auto t0 = std::chrono::steady_clock::now();
  io::check_outputs(std::vector<fs::path>{a.out, a.keyframes_out}, std::vector<fs::path>{a.in});
  io::MeshData d;
  Trajectory keyframes;
  const bool model = io::is_sparse_model(a.in);
  if (model) {
    io::SparseModel m = io::read_sparse_model(a.in);
    d.mesh.vertices = std::move(m.points);
    d.report = std::move(m.report);
    keyframes = std::move(m.keyframes);
  } else {
    if (!a.keyframes_out.empty())
      throw ParameterError("--keyframes-out: " + a.in +
                           " is not a sparse model (a COLMAP folder or a stella_vslam map)");
    d = io::read_mesh(a.in, io::ReadOptions{io::CloudFormat::Auto, Parallel{g.threads}});
  }
  print_notes(g, a.in, d.report.notes);
  const double t_load = since(t0);
  io::WriteOptions wo;
  wo.parallel = Parallel{g.threads};
  wo.encoding = encoding_from_flags(a.ascii, a.binary, a.compressed, a.big_endian);
  wo.inputs = {a.in};
  const auto t1 = std::chrono::steady_clock::now();
  const io::CloudFormat f = io::format_from_extension(a.out);
  if (f == io::CloudFormat::Ply || f == io::CloudFormat::Off)
    io::write_mesh(a.out, d.mesh, wo);
  else
    io::write_cloud(a.out, d.mesh.vertices, wo);
  if (!a.keyframes_out.empty())
    io::write_trajectory(a.keyframes_out, keyframes, io::TrajectoryFormat::Tum, {a.in});
  std::vector<std::string> notes;
  if (!d.mesh.vertices.lists.empty() && f != io::CloudFormat::Ply)
    notes.push_back("the per-point lists (" + d.mesh.vertices.lists.front().name +
                    ") are not written: only PLY holds them");
  print_notes(g, a.out, notes);
  json j;
  j["input"] = a.in;
  j["output"] = a.out;
  if (model) j["keyframes"] = keyframes.size();
  if (!a.keyframes_out.empty()) j["keyframes_output"] = a.keyframes_out;
  j["notes"] = notes;
  j["input_points"] = d.mesh.vertices.size();
  j["output_points"] = d.mesh.vertices.size();
  j["dropped_non_finite"] = d.report.dropped_non_finite;
  j["seconds"] = {{"load", t_load}, {"write", since(t1)}};
  std::string t = a.in + " -> " + a.out + ": " + std::to_string(d.mesh.vertices.size()) + " points";
  if (!a.keyframes_out.empty()) {
    t += "; " + std::to_string(keyframes.size()) + " keyframes -> " + a.keyframes_out + " (TUM)";
  }
  emit(g, j, t + "\n");
  return 0;
}

}  // namespace

Command add_convert_command(CLI::App& app, Globals& g) {
  auto a = std::make_shared<ConvertArgs>();
  CLI::App* c = app.add_subcommand("convert", "Convert between cloud/mesh formats (by extension)");
  c->add_option("IN", a->in,
                "Input file (a cloud or mesh, a COLMAP model folder, a stella_vslam map .msg)")
      ->required();
  c->add_option("OUT", a->out,
                "Output file (.ply .pcd .xyz .txt .csv .off), a COLMAP model folder (an existing "
                "folder, a name ending in / or without an extension: cameras, images, points3D "
                ".bin, or .txt with --ascii) or a stella_vslam map (.msg)")
      ->required();
  auto* fa = c->add_flag("--ascii", a->ascii, "ASCII encoding");
  auto* fb = c->add_flag("--binary", a->binary, "Binary encoding (default for PLY/PCD)");
  auto* fc = c->add_flag("--compressed", a->compressed, "PCD binary_compressed (LZF)");
  auto* fe = c->add_flag("--big-endian", a->big_endian, "PLY binary_big_endian");
  fa->excludes(fb, fc, fe);
  fb->excludes(fc, fe);
  fc->excludes(fe);
  c->add_option("--keyframes-out", a->keyframes_out,
                "With a sparse model as IN: also write its keyframes (TUM format; line k is "
                "keyframe k of the PLY's `keyframes` lists)");
  c->add_option(
      "--keyframes", a->keyframes,
      "With a cloud as IN and a sparse model as OUT: the keyframes (TUM trajectory in the "
      "map's frame; line k is keyframe k of the cloud's `keyframes` lists)");
  c->add_option("--camera", a->camera,
                "With a cloud as IN and a sparse model as OUT: the camera (a YAML/JSON file with "
                "width, height, fx, fy, cx, cy, the simulator's scenario.json or ORB-SLAM's "
                "settings; default: one PINHOLE 640 x 480, fx = fy = 640, centred, with a note)");
  c->footer(
      "Examples:\n  slampost convert office1.pcd office1.ply\n  slampost convert map.ply map.pcd "
      "--compressed\n  slampost convert colmap/sparse/0 map.ply --keyframes-out keyframes.txt\n"
      "  slampost convert map.ply colmap/ --keyframes KeyFrameTrajectory.txt\n"
      "  slampost convert colmap/sparse/0 map.msg");
  add_globals(c, g);
  return {c, [a, &g] { return run_convert(g, *a); }};
}

}  // namespace slampost::cli
