#pragma once
/// @file robot.hpp
/// The robot that plans in the map: an aerial robot (a ball about the camera position) or a
/// ground robot (an upright cylinder standing on the ground under the camera), and which world
/// axis is up. Every length is in map units (metres once the map is aligned to metric ground
/// truth), already resolved; pipeline.hpp's RobotStage holds the spacing-relative form. In core
/// because the octree's planning figures and the trajectory-clearance filter both use it.
#include <Eigen/Core>
#include <array>
#include <string_view>

namespace slampost {

/// The world axis that points up (against gravity). Octrees are axis-aligned, so up is one of
/// the six signed axes: +z for TUM RGB-D's and EuRoC's ground truth, -y for KITTI's camera frame.
enum class UpAxis { PosX, NegX, PosY, NegY, PosZ, NegZ };
std::string_view to_string(UpAxis a);
/// "+x", "-x", "+y", "-y", "+z", "-z" (also "x", "y", "z" for the positive axes); throws
/// ParameterError otherwise.
UpAxis up_axis_from_string(std::string_view s);
/// The index (0, 1, 2) of the up axis and its sign (+1 or -1).
int up_index(UpAxis a);
double up_sign(UpAxis a);
/// The height of p: its coordinate along up.
double height_of(const Eigen::Vector3d& p, UpAxis a);
/// The two axes of the ground plane (indices), both positive world axes, with u x v = up: the
/// 2D grid's x and y. +z: (x, y); -z: (y, x); +y: (z, x); -y: (x, z); +x: (y, z); -x: (z, y).
std::array<int, 2> plane_axes(UpAxis a);

enum class RobotType { Aerial, Ground };
std::string_view to_string(RobotType t);
/// "aerial" or "ground"; throws ParameterError otherwise.
RobotType robot_type_from_string(std::string_view s);

/// A robot's body, resolved to map units.
struct RobotModel {
  RobotType type = RobotType::Aerial;
  /// Aerial: the ball's radius about the camera. Ground: the body cylinder's radius.
  double radius = 0.0;
  /// Ground: the body's height above the ground (the top of the cylinder).
  double height = 0.0;
  /// Ground: the camera's height above the ground; the ground under a trajectory position p is
  /// at height_of(p) - camera_height.
  double camera_height = 0.0;
  /// Ground: what the robot drives over. Occupied cells that reach no higher than
  /// ground + step are not obstacles. Must be at least the octree resolution, since the cell
  /// holding a floor point reaches up to one cell above the floor (checked by planning_figures
  /// and the grid).
  double step = 0.0;
  UpAxis up = UpAxis::PosZ;
};

/// Throws ParameterError for a negative or non-finite length, a ground robot with height <=
/// step, or a ground robot whose camera height is not set (> 0).
void validate(const RobotModel& robot);

/// Whether a cube (centre c, edge `size`) touches the robot's body at trajectory position p.
/// Aerial: the cube comes within `radius` of p (plain distance to the cube, not its centre).
/// Ground: the cube's height range reaches above ground + step and not entirely above
/// ground + height (open below, closed above: (ground + step, ground + height], each end
/// widened by a millionth of the cube against rounding), and its footprint in the ground plane
/// comes within `radius` of p's.
bool cube_touches_body(const Eigen::Vector3d& c, double size, const Eigen::Vector3d& p,
                       const RobotModel& robot);

/// The box (lo, hi) that holds the body at p, to query an octree with.
void body_box(const Eigen::Vector3d& p, const RobotModel& robot, Eigen::Vector3d& lo,
              Eigen::Vector3d& hi);

}  // namespace slampost
