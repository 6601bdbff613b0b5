#pragma once
/// @file trajectory.hpp
/// Timestamped 6-DoF poses, stored per attribute.
#include <Eigen/Core>
#include <Eigen/Geometry>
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

}  // namespace slampost
