#pragma once
/// @file sparse_model.hpp
/// Sparse maps with their observations, as feature-based SLAM and SfM systems save them:
/// COLMAP sparse models (cameras, images, points3D; text .txt or binary .bin) and stella_vslam /
/// OpenVSLAM map databases (msgpack, `--map-db-out map.msg`).
///
/// A model becomes a point cloud and a keyframe trajectory in the model's frame:
/// - keyframes: COLMAP images in the order of their times when every name is one (below), else
///   of their names (then ids); stella_vslam keyframes in the order of their ids. Positions are
///   camera centres, orientations camera -> world (both formats store world -> camera). Stamps:
///   stella_vslam's `ts` (seconds); COLMAP images have none, except where every image's name (its
///   file stem) is a time: a number with a decimal point (TUM: 1305031102.175304.png, seconds) or
///   an integer of 9 digits or more (seconds, milliseconds, microseconds or nanoseconds since 1970,
///   whichever puts it before the year 2286: EuRoC's 1403636579763555584.png is
///   1403636579.763555584 s). Without stamps a trajectory associates with ground truth by order.
/// - points: positions; colours (COLMAP); attributes `observations` (int32, the number of
///   keyframes that observed the point), `first_keyframe` (int32, an index into the keyframes:
///   COLMAP the first of them in keyframe order, stella_vslam its `1st_keyfrm`), `point_id`
///   (uint64, the id in the file), COLMAP `error` (float64, mean reprojection error in pixels),
///   stella_vslam `visible` and `found` (uint32, `n_vis`, `n_fnd`); and the index list
///   `keyframes` (PointCloud::lists): every keyframe that observed it, ascending.
///
/// Readers never crash on bad input: InputError names the file, the line (text) or byte offset
/// (binary), and what was expected; counts declared in a file are checked against the bytes
/// left before anything is allocated.
#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/io/cloud_io.hpp"

namespace slampost::io {

enum class ModelFormat { ColmapText, ColmapBinary, StellaVslam };
std::string_view to_string(ModelFormat f);

/// A camera of a model: COLMAP's model name and parameters in COLMAP's order (PINHOLE: fx fy
/// cx cy; SIMPLE_RADIAL: f cx cy k; ...), or stella_vslam's (model_type "Perspective",
/// "Fisheye", ...; params fx fy cx cy then its distortion keys in the file's order).
struct ModelCamera {
  std::uint64_t id = 0;  ///< COLMAP camera id; stella_vslam: its index in the file
  std::string name;      ///< stella_vslam's camera name; COLMAP: the id as text
  std::string model;
  std::uint64_t width = 0, height = 0;
  std::vector<double> params;
};

struct SparseModel {
  PointCloud points;
  Trajectory keyframes;
  std::vector<std::string> keyframe_names;     ///< COLMAP image names; stella_vslam: the id
  std::vector<std::uint64_t> keyframe_ids;     ///< image / keyframe ids in the file
  std::vector<std::uint32_t> keyframe_camera;  ///< per keyframe, an index into `cameras`
  std::vector<ModelCamera> cameras;
  ModelFormat format = ModelFormat::ColmapText;
  /// format "colmap" or "stella_vslam"; encoding "text", "binary" or "msgpack"; points_in_file;
  /// notes (what was ignored or assumed).
  ReadReport report;
};

/// True for a COLMAP model folder (cameras, images and points3D as .bin or .txt, there or in
/// sparse/0 or 0), one of those files, a .msg file, or a file whose first byte opens a msgpack
/// map (a stella_vslam map database: no text or PLY/PCD file starts with a byte >= 0x80 but a
/// BOM).
bool is_sparse_model(const std::filesystem::path& path);

/// Why the folder `dir` is no sparse model, for messages: the COLMAP files it lacks (there or in
/// sparse/0, 0, sparse), a .bin/.txt mix, or that it is empty.
std::string why_not_a_model(const std::filesystem::path& dir);

/// Reads a model (is_sparse_model). Throws InputError for anything else, naming what it looked
/// for. COLMAP: binary files are preferred where both .bin and .txt are present (a note says
/// so).
SparseModel read_sparse_model(const std::filesystem::path& path);

/// A map as the commands take it: a point cloud file (read_cloud) or a sparse model, whose
/// keyframes come with it.
struct MapData {
  PointCloud cloud;
  ReadReport report;
  /// The model's keyframes (in the map's frame); empty for a point cloud file.
  std::optional<Trajectory> keyframes;
};
/// Reads `path` as a sparse model when is_sparse_model says it is one (and `opt.format` is
/// Auto), else as a point cloud. Throws InputError as those readers do.
MapData read_map(const std::filesystem::path& path, const ReadOptions& opt = {});

/// In-memory parsers (used by read_sparse_model and the fuzzers); `source` prefixes the file
/// names in messages (the folder).
SparseModel parse_colmap_text(std::string_view cameras, std::string_view images,
                              std::string_view points3d, std::string_view source);
SparseModel parse_colmap_binary(std::string_view cameras, std::string_view images,
                                std::string_view points3d, std::string_view source);
SparseModel parse_stella_msgpack(std::string_view bytes, std::string_view source);

/// Writers, for round trips, conversions and test data. They write what the readers read:
/// - COLMAP: one 2D point per observation (the `keyframes` lists; without them, the one
///   keyframe of `first_keyframe`; without either a ParameterError, as COLMAP keeps no point
///   without a track), at the point's projection when the camera is a
///   pinhole model (SIMPLE_PINHOLE, PINHOLE; else 0 0); a model without cameras gets one PINHOLE
///   camera (fx = fy = width = 640, height 480, centred). Returns the bytes of cameras, images,
///   points3D in that order.
/// - stella_vslam: the map database keys its loader reads (cameras, orb_params, keyframes with
///   `lm_ids` one per observation and no keypoints or descriptors, landmarks), numbers as
///   float64 and the smallest integers, as stella_vslam writes them. Not enough for stella_vslam
///   to relocalise in (no descriptors), enough for every reader of the map's geometry.
/// Keyframes and points get their ids from `keyframe_ids` / the `point_id` attribute when the
/// model has them (else 1-based indices for COLMAP, 0-based for stella_vslam). COLMAP image
/// names are `keyframe_names`, except for a stella_vslam model (its names are ids) or a model
/// without names: then the stamp ("%.9f.png", which reads back as the time) or the index
/// ("%06zu.png"). Cameras change
/// model where the other format has the same projection (COLMAP's pinhole, radial and OPENCV
/// cameras are stella_vslam Perspective ones, OPENCV_FISHEYE is Fisheye; Perspective is
/// FULL_OPENCV, Fisheye OPENCV_FISHEYE); any other is a ParameterError.
std::array<std::string, 3> serialize_colmap(const SparseModel& model, bool binary);
std::string serialize_stella_msgpack(const SparseModel& model);
/// Writes cameras, images and points3D (.bin or .txt) into `dir` (created), each atomically;
/// refuses to overwrite any of `inputs`, to write into the folder of an input COLMAP model, and
/// to write into a folder that holds anything but COLMAP model files (ParameterError).
void write_colmap_model(const std::filesystem::path& dir, const SparseModel& model, bool binary,
                        const std::vector<std::filesystem::path>& inputs = {});

/// Observation statistics of a model's points (for `info`): over points, the number of
/// observing keyframes; over keyframes, the number of points they observed.
struct ModelStats {
  std::size_t points = 0, keyframes = 0, cameras = 0, observations = 0;
  double mean_track = 0, median_track = 0;
  std::size_t min_track = 0, max_track = 0;
  std::size_t points_2plus = 0, points_3plus = 0;  ///< observed by >= 2, >= 3 keyframes
  double mean_points_per_keyframe = 0;
  double mean_error = -1;  ///< COLMAP reprojection error (px); -1 without it
};
ModelStats model_stats(const SparseModel& model);

}  // namespace slampost::io
