#pragma once
/// @file robot_estimate.hpp
/// What a robot's defaults are measured from (PLANNING.md, "Defaults from the map"): the world's
/// up axis from a trajectory (the cameras' image-down axes, and a ground robot's path plane),
/// the camera's height above the ground from the map points under the path (a robust plane
/// fit), and the path's median speed (a road vehicle or not).
#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "slampost/core/robot.hpp"
#include "slampost/core/trajectory.hpp"

namespace slampost {

/// The up axis a trajectory shows.
struct UpEstimate {
  bool found = false;          ///< an axis could be told
  UpAxis axis = UpAxis::PosZ;  ///< the signed world axis nearest `direction`
  Eigen::Vector3d direction = Eigen::Vector3d::Zero();  ///< the measured up (unit; 0: none)
  double angle_deg = -1.0;                              ///< between `direction` and `axis`
  std::string source;                                   ///< what it came from, in words
  std::string reason;                                   ///< when !found: why it cannot tell
};

/// The cameras' up is minus the mean of their image-down axes (the camera's +y, rotated into
/// the world): it is kept when that mean is at least kUpMinAgreement long (the cameras agree).
/// For a ground robot whose positions span a plane (smallest principal variance under
/// kUpPlaneRatio of the middle one), the plane's normal, turned to the cameras' side, is used
/// instead, when it is within kUpMaxDisagreementDeg of the cameras' up; else, when the cameras'
/// image-right axes (about level: cameras pitch but hardly roll on average) span a plane (the
/// same ratio of the eigenvalues of their scatter), its normal within the same angle of the
/// cameras' up; else the cameras' up itself. The axis is the signed
/// world axis nearest the direction; farther than kUpMaxAxisDeg from every axis the map is
/// tilted and it cannot tell (octrees are axis-aligned).
/// `cameras` gives the orientations (camera -> world, as a SLAM system's keyframes: a ground
/// truth's orientations are often a body's, an IMU's or a marker's); `path` the positions.
UpEstimate estimate_up(const Trajectory& path, const Trajectory& cameras, bool ground);
inline constexpr double kUpMinAgreement = 0.5, kUpPlaneRatio = 0.05;
inline constexpr double kUpMaxDisagreementDeg = 25.0, kUpMaxAxisDeg = 20.0;

/// The camera's height above the ground, measured.
struct CameraHeightEstimate {
  bool found = false;
  double camera_height = 0.0;  ///< map units
  std::size_t candidates = 0;  ///< map points under the path (within `radius` in the plane)
  std::size_t inliers = 0;     ///< of them, on the fitted ground plane
  double radius = 0.0;         ///< the search radius used
  std::string reason;          ///< when !found
};

/// Every map point within `radius` (in the ground plane of `up`) of a path position and below
/// it is a candidate, at (du, dv, d): its offset in the plane from the nearest such position
/// and d, that position's height above it. The ground is the plane d = a du + b dv + c with the
/// most candidates within kGroundInlierShare x the median d of it (RANSAC over 3-point samples
/// from a fixed seed, 512 of them, slopes up to 15 degrees, ties to the larger c: the lowest
/// surface), refined by least squares over its inliers, twice. The camera height is c. Fewer
/// than kGroundMinPoints candidates: the radius doubles, up to 3 times; then not found.
CameraHeightEstimate estimate_camera_height(const std::vector<Eigen::Vector3f>& points,
                                            const Trajectory& path, UpAxis up, double radius);
inline constexpr double kGroundInlierShare = 0.05;
inline constexpr std::size_t kGroundMinPoints = 12;

/// The median of |p[i+1] - p[i]| / (t[i+1] - t[i]) over steps with t[i+1] > t[i]; -1 without
/// stamps or steps.
double median_speed(const Trajectory& path);

}  // namespace slampost
