#pragma once
/// @file simulator.hpp
/// A sparse feature-based visual-SLAM map simulator with exact ground truth (see
/// docs/SIMULATOR.md for the model and the source of every default).
///
/// Pipeline: scene (mesh) -> camera trajectory at `frame_rate` -> keyframes by motion ->
/// per keyframe, ORB-like feature detection on the visible (frustum + ray-cast occlusion)
/// candidate surface points, concentrated on textured surfaces and object outlines -> map
/// points = candidates observed by >= min_observations keyframes -> triangulation noise
/// (sigma_z = z^2 sigma_d / (f b)) -> false-match outliers along the viewing ray and gross
/// outliers -> trajectory drift -> a global similarity transform map = s R world + t.
/// Results are deterministic per seed and independent of the number of threads.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/camera.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/sim/scene.hpp"

namespace slampost::sim {

enum class Sensor { Monocular, Stereo, RGBD };
std::string_view to_string(Sensor s);

/// Pinhole camera (pixels, core/camera.hpp). Defaults: TUM RGB-D freiburg2 calibration, 640x480.
using Camera = PinholeCamera;

/// The map scales simulate() accepts: beyond them float map coordinates lose the precision of
/// the map spacing (or overflow).
inline constexpr double kMinScale = 1e-4, kMaxScale = 1e4;

/// The bounding-box diagonal (metres) of the scene that the presets' lengths are made for. A scene
/// file with another diagonal D has every length of its parameters multiplied by
/// D / kScanReferenceDiagonal (SimParams::scale_to_scene), so one preset serves a 20 cm object and
/// a 100 m facade alike.
inline constexpr double kScanReferenceDiagonal = 4.0;

/// The camera path through a scene file (docs/SIMULATOR.md, "Scan scenes"):
///  - Ring: an orbit around the bounding box, about its smallest extent, looking at the centre;
///  - Front: a sweep past the box's largest face (spanned by its two largest extents), on the side
///    the scan's normals face, at the distance where that face fills the image height, looking
///    at it (as a person walking past a facade);
///  - Flythrough: along the longest extent through the middle of the box, looking ahead and to
///    both sides (a room or a corridor scanned from inside).
enum class ScanPath { Ring, Front, Flythrough };
std::string_view to_string(ScanPath p);
/// "ring", "front", "flythrough"; throws ParameterError otherwise.
ScanPath scan_path_from_string(std::string_view s);

struct SimParams {
  std::string preset = "custom";
  std::uint64_t seed = 1;
  /// Segment index: with the seed, selects the scene layout and path variant.
  std::uint64_t segment = 0;

  // Scene and trajectory.
  SceneKind scene = SceneKind::Office;
  std::filesystem::path scene_file;       ///< external mesh/cloud; replaces `scene`
  double scene_texture = 0.5;             ///< texture weight of an external scene
  std::filesystem::path trajectory_file;  ///< TUM, world frame, metres; replaces the path
  ScanPath path = ScanPath::Ring;         ///< the path through a scene file (no trajectory_file)
  /// Built-in scenes: add plain obstacles (texture 0.15, as plain as the walls) where a straight
  /// line between two positions of the path meets them, and let the path go round them: a fabric
  /// divider between the office's desks, a stack of boxes in the corridor (the walker steps
  /// aside), a van double-parked in the street (the car overtakes it), two foam stacks inside the
  /// lab flight's loops. For the planner's check (PLANNING.md). ParameterError with a scene file.
  bool obstacles = false;
  /// A scene file: multiply every length below (depths, keyframe spacing, baseline, drift, noise,
  /// densities, reference spacing, map-frame translation) by the scene's bounding-box diagonal /
  /// kScanReferenceDiagonal before simulating. The resolved values are in SimResult::params and
  /// scenario.json. False: the lengths are taken as metres, as for the built-in scenes.
  bool scale_to_scene = true;
  /// Resolved by simulate(): the factor the lengths were multiplied by (1 for built-in scenes).
  /// Every fixed length inside the simulator (z-buffer tolerance, ray epsilon, outlier margins)
  /// is multiplied by it too, so a scene scaled by k gives the map scaled by k.
  double length_scale = 1.0;
  /// A map with fewer inlier points is an InputError that says why (nothing in the camera's
  /// depth range, no visible surface, too few features observed often enough). 0: no check.
  std::size_t min_map_points = 500;
  Camera camera;
  double frame_rate = 30.0;  ///< Hz, frames of the built-in path
  double duration =
      0.0;  ///< s of the built-in path; 0 = the scene's default (resolved in the result)
  double min_depth = 0.3;  ///< m, nearest feature depth
  double max_depth = 8.0;  ///< m, farthest feature depth

  // Keyframes.
  double keyframe_translation = 0.08;  ///< m of motion since the last keyframe
  double keyframe_rotation = 0.2;      ///< rad of rotation since the last keyframe
  std::size_t keyframes = 0;           ///< > 0: exactly this many, evenly spaced frames

  // Features and map points.
  std::size_t features = 1000;         ///< ORB features per keyframe (ORBextractor.nFeatures)
  int grid_cols = 8, grid_rows = 6;    ///< image cells the features are spread over
  double match_rate = 0.75;            ///< probability that a detected feature is matched
  double candidate_density = 300;      ///< candidate corners per m^2 on a texture-1 surface
  double edge_density = 60;            ///< candidate corners per m of object outline (texture 1)
  std::size_t min_candidates = 20000;  ///< small scenes: densities raised to reach this
  double edge_weight = 2.0;            ///< detection score multiplier of outline candidates
  double score_jitter = 0.5;           ///< log-normal sigma of the per-view detection score
  int min_observations = 3;            ///< keyframes observing a point (ORB-SLAM culling)

  // Triangulation.
  Sensor sensor = Sensor::Monocular;
  double baseline = 0.0768;      ///< m, stereo/RGB-D baseline (ORB-SLAM2 TUM bf 40 / fx)
  double pixel_sigma = 1.0;      ///< px, keypoint position noise (ORB level-0 sigma)
  double disparity_sigma = 0.5;  ///< px, stereo/RGB-D disparity noise
  double min_parallax = 1.15;    ///< degrees, triangulation parallax (ORB-SLAM2: cos < 0.9998)

  // Outliers.
  double outlier_rate = 0.07;         ///< share of map points from false matches
  double outlier_depth_scale = 0.15;  ///< scale of the Student-t depth error, times depth
  double outlier_dof = 2.0;           ///< Student-t degrees of freedom (integer part; heavy tail)
  double gross_outlier_rate = 0.002;  ///< share of far-away gross outliers
  /// A gross outlier lies on a random keyframe ray, 1.5 .. gross_distance times as far as the
  /// surface that ray meets (max_depth / 2 for cloud scenes or when it meets nothing).
  double gross_distance = 2.5;

  // Frames.
  double scale = 0.0;  ///< map scale s in [kMinScale, kMaxScale]; 0 = random in [scale_min,
                       ///< scale_max] for monocular, 1 else
  double scale_min = 0.2, scale_max = 5.0;
  bool random_pose = true;           ///< random rotation and translation of the map frame
  double translation_range = 5.0;    ///< m, map-frame translation uniform in +-range
  double drift_translation = 0.003;  ///< m per sqrt(m) of path, odometry random walk
  double drift_rotation = 0.001;     ///< rad per sqrt(m) of path
  double frame_noise = 0.002;        ///< m, per-frame (non-keyframe) pose jitter

  // Reference.
  double reference_spacing = 0.02;  ///< m, dense surface sample spacing
};

/// The presets: "fr2-desk", "tum-indoor-10m", "malaga-10m", "lab-flight" (built-in scenes), and
/// the scan presets over the shared real scans "scan-office", "scan-table", "scan-milk",
/// "scan-bunny" (scene_file under scan_data_dir()/scans; the file is read by simulate()). Throws
/// ParameterError naming the allowed presets otherwise.
SimParams preset(std::string_view name);
std::vector<std::string> preset_names();
/// The shared real data folder the scan presets read: $SLAMPOST_DATA, else ../shared/data from
/// the current directory.
std::filesystem::path scan_data_dir();

/// Checks ranges; throws ParameterError.
void validate(const SimParams& p);

/// map = scale * rotation * world + translation.
struct Similarity {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  Eigen::Vector3d apply(const Eigen::Vector3d& p) const {
    return scale * (rotation * p) + translation;
  }
};

struct SimStats {
  std::size_t frames = 0, keyframes = 0, candidates = 0, detections = 0;
  double candidate_density = 0.0;  ///< per m^2 at texture 1, as used (after min_candidates)
  /// Keyframe x candidate pairs inside the image and the depth range (what the too-few-points
  /// error explains itself with, beside `detections`: the visible ones of those detected).
  std::size_t in_view = 0;
  /// Candidates observed by >= min_observations keyframes, and of those the triangulated ones.
  std::size_t observed = 0, triangulated = 0;
  std::string scene_normals;  ///< a cloud scene's normals: "file", "viewpoint", "outward", ""
  std::size_t points = 0, outliers = 0, gross_outliers = 0;
  double outlier_share = 0.0;
  double mean_observations = 0.0;
  double median_spacing = 0.0;                              ///< map frame units
  double median_spacing_metric = 0.0;                       ///< metres
  Eigen::Vector3d extent = Eigen::Vector3d::Zero();         ///< map bbox, map units
  Eigen::Vector3d extent_metric = Eigen::Vector3d::Zero();  ///< inlier bbox in the world, m
  double path_length = 0.0;                                 ///< m, ground truth
  std::size_t reference_points = 0, reference_points_full = 0;
  double seconds = 0.0;            ///< wall time of simulate()
  double seconds_reference = 0.0;  ///< of which the dense visible reference
};

struct SimResult {
  SimParams params;  ///< as used (scale resolved)
  Scene scene;
  /// The map in the map frame: attributes is_outlier (uint8), observations (int32),
  /// first_keyframe (int32, index into `keyframes`).
  PointCloud map;
  /// The keyframes that observed each map point (indices into `keyframes`, ascending), as
  /// ORB-SLAM's MapPoint observations: point i's are observers[observer_offsets[i] ..
  /// observer_offsets[i + 1]). A gross outlier lists only the keyframe whose ray it lies on.
  std::vector<std::uint32_t> observer_offsets, observers;
  std::vector<Eigen::Vector3d> map_world;     ///< each map point in the world, before drift
  std::vector<Eigen::Vector3d> surface;       ///< the true surface point (outliers: the origin)
  std::vector<std::int64_t> source_triangle;  ///< triangle of `surface` (-1: edge/cloud/gross)
  std::vector<double> sigma;                  ///< m, std of the inlier noise (3-D norm)
  Trajectory groundtruth;                     ///< every frame, world, metres
  Trajectory estimated;                       ///< every frame, map frame
  Trajectory keyframes;                       ///< map frame
  Trajectory keyframes_gt;                    ///< world
  std::vector<std::size_t> keyframe_frames;   ///< frame index of each keyframe
  PointCloud reference;       ///< dense surface samples visible from >= 1 keyframe, world
  PointCloud reference_full;  ///< all dense surface samples, world
  Similarity transform;
  SimStats stats;
};

/// Throws ParameterError / InputError (unreadable scene or trajectory).
SimResult simulate(const SimParams& params, const Parallel& parallel = {});

/// The map with its observer lists (observer_offsets, observers) as the index list "keyframes"
/// (PointCloud::lists), as a COLMAP or stella_vslam model or an ORB-SLAM export carries them.
PointCloud map_with_observer_lists(const SimResult& r);

/// The scenario (every parameter, the seed, the transform, the statistics without timings) as
/// JSON text; byte-identical for the same seed.
std::string scenario_json(const SimResult& r);

/// Writes map.ply, keyframes.txt, estimated_trajectory.txt, groundtruth_trajectory.txt,
/// reference.ply, reference_full.ply, scene.ply and scenario.json into `dir` (created),
/// atomically, never over one of `inputs`. Returns the paths written. `parallel`: the clouds'
/// encoders (the bytes are the same for any number of threads). `observer_lists`: map.ply also
/// holds every point's observing keyframes as the list property `keyframes`
/// (map_with_observer_lists).
/// The names of the files write_sim_outputs writes, for the output guard before any work.
std::vector<std::string> sim_output_names();
std::vector<std::filesystem::path> write_sim_outputs(
    const std::filesystem::path& dir, const SimResult& r,
    const std::vector<std::filesystem::path>& inputs = {}, const Parallel& parallel = {},
    bool observer_lists = false);

/// Seed of segment i of a multi-segment run.
std::uint64_t segment_seed(std::uint64_t seed, std::uint64_t segment);

}  // namespace slampost::sim
