#pragma once
/// @file trajectory_io.hpp
/// Trajectory readers/writers: TUM (`t tx ty tz qx qy qz qw`, scalar-last quaternion, `#`
/// comments), KITTI (12 floats per line, row-major 3x4 [R|t], optional times file) and EuRoC csv
/// (`ns, px, py, pz, qw, qx, qy, qz, ...`, scalar-first, nanoseconds).
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/trajectory.hpp"
#include "slampost/io/cloud_io.hpp"

namespace slampost::io {

enum class TrajectoryFormat { Auto, Tum, Kitti, Euroc };
std::string_view to_string(TrajectoryFormat f);
/// Parses "auto", "tum", "kitti", "euroc"; throws ParameterError otherwise.
TrajectoryFormat trajectory_format_from_string(std::string_view s);

struct TrajectoryReport {
  std::string format;
  std::uint64_t poses_in_file = 0;
  std::uint64_t dropped_non_finite = 0;
  std::vector<std::string> notes;  ///< e.g. "timestamps look like nanoseconds: converted"
};

struct TrajectoryData {
  Trajectory trajectory;
  TrajectoryReport report;
};

struct TrajectoryReadOptions {
  TrajectoryFormat format = TrajectoryFormat::Auto;
  /// KITTI only: a file with one time in seconds per pose.
  std::filesystem::path kitti_times;
};

/// Auto detection looks at the first data line: a comma-separated line of >= 8 numbers is
/// EuRoC, 12 numbers KITTI, 8 numbers TUM. Stamps above 1e14 are taken as nanoseconds and
/// converted to seconds (noted in the report). Rows with non-finite values are dropped and
/// counted. Quaternions are normalised; a zero quaternion is an error.
TrajectoryData read_trajectory(const std::filesystem::path& path,
                               const TrajectoryReadOptions& opt = {});
TrajectoryData parse_trajectory(std::string_view bytes, std::string_view source,
                                TrajectoryFormat format, std::string_view kitti_times = {},
                                std::string_view times_source = {});

/// Whether a text file's content is a trajectory rather than a point cloud: its first data rows
/// (up to 50, at least 2) all read as one format with valid rotations, i.e. 8 numbers whose
/// last four are a unit quaternion (TUM), 12 whose 3x3 block is a rotation (KITTI), or >= 8
/// comma-separated with integer nanosecond stamps and a unit quaternion in columns 5-8
/// (EuRoC). Unit means within 1e-3 (files print 6-9 digits). False for anything else,
/// including files that cannot be read as text rows.
bool looks_like_trajectory(std::string_view bytes);
/// looks_like_trajectory on the first 64 KiB of a regular text file (complete lines only); false
/// for .ply / .pcd / .off files and for anything that cannot be read (the cloud reader then
/// says why).
bool is_trajectory_file(const std::filesystem::path& path);

std::string serialize(const Trajectory& traj, TrajectoryFormat format);
/// Writes atomically; refuses to overwrite any of `inputs`.
void write_trajectory(const std::filesystem::path& path, const Trajectory& traj,
                      TrajectoryFormat format,
                      const std::vector<std::filesystem::path>& inputs = {});

}  // namespace slampost::io
