// The simulator's presets, parameter checks and names.
#include <cstdlib>
#include <string>

#include "sim_detail.hpp"
#include "slampost/core/error.hpp"
#include "slampost/sim/simulator.hpp"

namespace slampost::sim {

using namespace detail;

namespace {

void check(bool ok, const std::string& what) {
  if (!ok) throw ParameterError(what);
}

}  // namespace

std::string_view to_string(Sensor s) {
  switch (s) {
    case Sensor::Monocular:
      return "monocular";
    case Sensor::Stereo:
      return "stereo";
    case Sensor::RGBD:
      return "rgbd";
  }
  return "?";
}

std::uint64_t segment_seed(std::uint64_t seed, std::uint64_t segment) {
  return segment == 0 ? seed : stream_seed(seed, 0x5E6u, segment);
}

std::vector<std::string> preset_names() {
  return {"fr2-desk",    "tum-indoor-10m", "malaga-10m", "lab-flight",
          "scan-office", "scan-table",     "scan-milk",  "scan-bunny"};
}

std::filesystem::path scan_data_dir() {
  if (const char* e = std::getenv("SLAMPOST_DATA"); e && *e) return e;
  return std::filesystem::path("..") / "shared" / "data";
}

namespace {

/// A scan preset: a shared real scan, its path and sensor; every length is scaled to the scan
/// (scale_to_scene), the rest as fr2-desk.
SimParams scan_preset(SimParams p, const char* file, ScanPath path, Sensor sensor) {
  p.scene_file = scan_data_dir() / "scans" / file;
  p.path = path;
  p.sensor = sensor;
  if (sensor == Sensor::Monocular) {
    p.min_observations = 3;
  } else if (sensor == Sensor::Stereo) {
    p.baseline = 0.12;
    p.disparity_sigma = 0.5;
  }
  return p;
}

}  // namespace

SimParams preset(std::string_view name) {
  SimParams p;
  p.preset = std::string(name);
  if (name == "fr2-desk") {  // TUM RGB-D freiburg2_desk, ORB-SLAM2 RGB-D
    p.scene = SceneKind::Office;
    p.sensor = Sensor::RGBD;
    p.min_observations = 2;
    p.disparity_sigma = 0.06;  // Kinect: sigma_z = 1.425e-3 z^2 (Khoshelham & Elberink 2012)
    p.max_depth = 6.0;
    p.keyframe_translation = 0.08;
    p.keyframe_rotation = 0.15;
  } else if (name == "tum-indoor-10m") {  // TUMindoor-like corridor, monocular
    p.scene = SceneKind::Corridor;
    p.sensor = Sensor::Monocular;
    p.min_observations = 3;
    p.max_depth = 12.0;
    p.keyframe_translation = 0.15;
    p.keyframe_rotation = 0.2;
  } else if (name == "malaga-10m") {  // Malaga urban, stereo (Bumblebee, 12 cm baseline)
    p.scene = SceneKind::Street;
    p.sensor = Sensor::Stereo;
    p.min_observations = 2;
    p.baseline = 0.12;
    p.disparity_sigma = 0.5;
    p.frame_rate = 20.0;
    p.max_depth = 40.0;
    p.keyframe_translation = 0.25;
    p.keyframe_rotation = 0.2;
    p.reference_spacing = 0.05;
    p.candidate_density = 60;
    p.edge_density = 25;
  } else if (name.starts_with("scan-")) {
    p = preset("fr2-desk");
    p.preset = std::string(name);
    if (name == "scan-office")  // a Kinect scan of an office, seen from in front as it was taken
      return scan_preset(p, "office1.pcd", ScanPath::Front, Sensor::RGBD);
    if (name == "scan-table")  // a stereo scan of a table top with a mug
      return scan_preset(p, "table_scene_mug_stereo_textured.pcd", ScanPath::Front, Sensor::Stereo);
    if (name == "scan-milk")  // a carton, one side scanned
      return scan_preset(p, "milk.pcd", ScanPath::Front, Sensor::Monocular);
    if (name == "scan-bunny")  // the Stanford bunny (397 points with normals), all round
      return scan_preset(p, "bun0.pcd", ScanPath::Ring, Sensor::Monocular);
    throw ParameterError("unknown preset '" + std::string(name) +
                         "' (scan presets: scan-office, scan-table, scan-milk, scan-bunny)");
  } else if (name == "lab-flight") {  // quadrotor flight in a lab (EuRoC-like), monocular
    p.scene = SceneKind::Lab;
    p.sensor = Sensor::Monocular;
    p.min_observations = 3;
    p.max_depth = 10.0;
    p.keyframe_translation = 0.25;
    p.keyframe_rotation = 0.3;
  } else {
    std::string names;
    for (const auto& n : preset_names()) names += (names.empty() ? "" : ", ") + n;
    throw ParameterError("unknown preset '" + std::string(name) + "' (allowed: " + names + ")");
  }
  return p;
}

void validate(const SimParams& p) {
  check(!p.obstacles || p.scene_file.empty(),
        "obstacles: only the built-in scenes have them (not a scene file)");
  const std::string camera = camera_problem(p.camera);
  check(camera.empty(), camera.c_str());
  check(p.frame_rate > 0 && p.frame_rate <= 1000, "frame rate must be in (0, 1000] Hz");
  check(p.duration >= 0 && p.duration <= 3600, "duration must be in [0, 3600] s");
  check(p.min_depth > 0 && p.max_depth > p.min_depth && std::isfinite(p.max_depth),
        "need 0 < min depth < max depth");
  check(p.keyframe_translation > 0 && p.keyframe_rotation > 0, "keyframe thresholds must be > 0");
  check(p.features >= 1 && p.features <= 100000, "features must be 1..100000");
  check(p.grid_cols >= 1 && p.grid_rows >= 1 && p.grid_cols <= 64 && p.grid_rows <= 64,
        "grid must be 1..64 cells per side");
  check(p.match_rate > 0 && p.match_rate <= 1, "match rate must be in (0, 1]");
  check(p.candidate_density >= 0 && p.candidate_density <= 1e6 && p.edge_density >= 0 &&
            p.edge_density <= 1e5,
        "candidate densities out of range");
  check(p.edge_weight > 0 && p.score_jitter >= 0 && p.score_jitter <= 10,
        "edge weight must be > 0, score jitter in [0, 10]");
  check(p.min_observations >= 1 && p.min_observations <= 100, "min observations must be 1..100");
  check(p.baseline > 0 && p.pixel_sigma >= 0 && p.disparity_sigma >= 0,
        "baseline must be > 0, sigmas >= 0");
  check(p.min_parallax >= 0 && p.min_parallax < 90, "min parallax must be in [0, 90) degrees");
  check(p.outlier_rate >= 0 && p.outlier_rate <= 0.9, "outlier rate must be in [0, 0.9]");
  check(p.gross_outlier_rate >= 0 && p.gross_outlier_rate <= 0.5,
        "gross outlier rate must be in [0, 0.5]");
  check(p.outlier_depth_scale > 0 && p.outlier_dof >= 1 && p.outlier_dof <= 100,
        "outlier depth scale must be > 0, dof >= 1");
  check(p.gross_distance >= 1.5 && p.gross_distance < 1000,
        "gross distance must be in [1.5, 1000)");
  // Bounded so that map coordinates stay finite and float keeps sub-spacing precision.
  check(p.scale == 0 || (p.scale >= kMinScale && p.scale <= kMaxScale),
        "scale must be 0 (random for monocular) or within [1e-4, 1e4]");
  check(p.scale_min >= kMinScale && p.scale_max <= kMaxScale && p.scale_max >= p.scale_min,
        "need 1e-4 <= scale min <= scale max <= 1e4");
  check(p.translation_range >= 0 && p.drift_translation >= 0 && p.drift_rotation >= 0 &&
            p.frame_noise >= 0,
        "drift and noise must be >= 0");
  check(p.reference_spacing > 0, "reference spacing must be > 0");
}

}  // namespace slampost::sim
