#pragma once
/// @file vslam.hpp
/// Filters that use what a vSLAM map knows and a generic point cloud does not: how often a
/// point was observed, where the cameras were, and which keyframe saw it.
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/robot.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/filters/outlier.hpp"

namespace slampost::filters {

struct ObservationParams {
  std::string attribute = "observations";  ///< per-point observation count attribute
  double min_observations = 2;             ///< kept iff count >= this
};

/// Keeps points observed at least min_observations times. Throws InputError when the cloud
/// has no such attribute, ParameterError for a non-finite minimum.
FilterResult observation_filter(const PointCloud& cloud, const ObservationParams& params);

struct TrajectoryDistanceParams {
  double max_distance = 0.0;  ///< plain distance, cloud units; finite, >= 0
  Parallel parallel;
};

struct TrajectoryDistanceResult : FilterResult {
  /// Per input point: plain distance to the nearest camera/keyframe position.
  std::vector<double> distances;
};

/// Keeps points within max_distance (inclusive) of at least one position of `trajectory`
/// (expressed in the map's frame). Throws InputError for an empty trajectory.
TrajectoryDistanceResult trajectory_distance_filter(const PointCloud& cloud,
                                                    const Trajectory& trajectory,
                                                    const TrajectoryDistanceParams& params);

/// A ground robot's swept body instead of a tube (TrajectoryClearanceParams::ground).
struct GroundBody {
  UpAxis up = UpAxis::PosZ;
  double camera_height = 0.0;  ///< the path is the camera's; the ground is this far below it
  /// The body's height range above the local ground, (min_height, max_height), open.
  double min_height = 0.0, max_height = 0.0;
};

struct TrajectoryClearanceParams {
  double clearance = 0.0;  ///< plain distance, cloud units; finite, >= 0
  /// Set: a point is removed when some point s of the path lies closer than `clearance` to it
  /// in the ground plane (plane_axes) while the point's height above s's ground
  /// (height_of(s) - camera_height) is within (min_height, max_height). The floor under a
  /// ground robot's path stays; what stands in its way goes.
  std::optional<GroundBody> ground;
  /// Seconds: a segment whose two poses are stamped further apart than this is a gap in the
  /// record (a tracking loss, a mocap dropout), not a straight move, so only its two end poses
  /// are cleared. Infinite (the default) or a trajectory without stamps: every segment.
  double max_gap = std::numeric_limits<double>::infinity();
  /// > 0: the distance is measured to the cell that holds each point, not to the point: the
  /// cube [k c, (k + 1) c) on each axis with k = floor(x / c), liboctomap's key grid at
  /// resolution c. A point goes when its cell comes within `clearance` of the path (closed, as
  /// cube_touches_body; plain distance to the cube). With `ground`, the cell's footprint square
  /// in the ground plane comes within `clearance` while the cell's height range reaches into the
  /// body: its top above s's ground + min_height and its bottom at or below s's ground +
  /// max_height. So an octree at resolution c built from the kept points has no occupied cell
  /// that touches a body of radius `clearance` anywhere on the path, and no point goes whose
  /// cell stays clear of it. 0 (the default): the distance to the point itself.
  double cell_size = 0.0;
  Parallel parallel;
};

/// Removes points closer than `clearance` (strictly) to the camera path: the polyline through
/// the trajectory's positions in their order (a single pose is a point). The camera (or the
/// robot carrying it) moved through that tube, so nothing solid can be inside it; vSLAM false
/// matches there become obstacles on the path a planner must follow again. `distances` holds
/// the plain distance to the polyline of every removed point, and +infinity for the kept ones
/// (at or beyond the clearance). Throws InputError for an empty trajectory, ParameterError for
/// a negative or non-finite clearance (or ground heights that are not finite with min < max, or a
/// camera height that is not finite, or a cell size that is negative or not finite). With
/// `ground`, `distances` are the distances in the ground plane; with `cell_size`, to the cell.
TrajectoryDistanceResult trajectory_clearance_filter(const PointCloud& cloud,
                                                     const Trajectory& trajectory,
                                                     const TrajectoryClearanceParams& params);

struct ViewingDistanceParams {
  std::string attribute = "first_keyframe";  ///< per-point index into the keyframe trajectory
  double max_distance = 0.0;                 ///< plain distance, cloud units
};

/// Keeps points within max_distance of the keyframe that observed them (visibility data).
/// Throws InputError when the attribute is missing or an index is out of range.
TrajectoryDistanceResult viewing_distance_filter(const PointCloud& cloud,
                                                 const Trajectory& keyframes,
                                                 const ViewingDistanceParams& params);

}  // namespace slampost::filters
