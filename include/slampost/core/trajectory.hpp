#pragma once
/// @file trajectory.hpp
/// Timestamped 6-DoF poses, stored per attribute.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <string>
#include <vector>

namespace slampost {

/// Poses of a camera/body: position (in the trajectory's frame units) and unit quaternion
/// (rotation body -> frame). `stamps` are in seconds and are empty for formats without
/// timestamps (KITTI without a times file).
struct Trajectory {
  std::vector<double> stamps;
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Quaterniond> orientations;

  /// Metadata: the frame the poses are expressed in, the sensor, and the source format name.
  std::string frame;
  std::string sensor;
  std::string source_format;

  std::size_t size() const { return positions.size(); }
  bool empty() const { return positions.empty(); }
  bool has_stamps() const { return !stamps.empty(); }

  /// Appends a pose; the quaternion is normalised.
  void push_back(double stamp, const Eigen::Vector3d& p, const Eigen::Quaterniond& q);
  void push_back(const Eigen::Vector3d& p, const Eigen::Quaterniond& q);

  /// Throws InputError when the per-attribute lengths disagree.
  void validate() const;

  /// Sum of the distances between consecutive positions.
  double path_length() const;
};

/// A gap in a flown path's record: 10 times its median time step (the ground truth's rate), in
/// seconds; infinite without stamps or with fewer than 3 poses. Consecutive poses further apart
/// in time were not flown between as a straight segment (the trajectory clearance and the
/// planner's check take their two end poses only).
double record_gap(const Trajectory& path);

/// Calls f(point) along the flown path: at every position, and along every segment whose time
/// step is within max_gap (every segment without stamps) at step intervals, its ends excluded
/// (they are positions). step > 0, map units.
void for_each_path_sample(const Trajectory& path, double max_gap, double step,
                          const std::function<void(const Eigen::Vector3d&)>& f);

}  // namespace slampost
