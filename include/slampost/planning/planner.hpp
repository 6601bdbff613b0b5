#pragma once
/// @file planner.hpp
/// A planner's check of a map (issue 17): start/goal pairs on the flown path, plans made by
/// OMPL's RRTConnect (Debian's libompl-dev) in the map, 3D over the octree for aerial robots and
/// 2D over the occupancy grid for ground robots, and every plan checked against the truth (a
/// dense reference surface): does the robot's body, moved along the plan, keep its radius from
/// every reference point? A sparse map has holes that a planner flies through; a map with false
/// obstacles finds fewer plans. Only the truth says which map is safer.
///
/// Determinism: each pair's planner draws from its own sampler, seeded from PlannerParams::seed
/// and the pair's index; the planner stops after a number of iterations (never a time limit);
/// its nearest-neighbour structure is OMPL's linear one (no random pivots); the path is
/// shortened by a deterministic greedy shortcut (OMPL's simplifier draws from an unseeded
/// generator). The same inputs give the same plans for any thread count and run.
///
/// OMPL has one global console: slampost sets its log level to none while it plans (OMPL would
/// print on stderr, and the library never prints) and restores it afterwards.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/robot.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/octomap/grid.hpp"
#include "slampost/octomap/occupancy.hpp"

namespace slampost::planning {

/// What a plan may do in space the map does not know (no ray carved it, no point is there).
/// Free: fly through it (optimistic). Occupied: the robot's centre must stay in known free
/// space: a cell the rays carved, or a cell the robot's body covered along the flown path (it
/// went through it): the cell of its centre and every cell whose centre lies within the radius
/// (the footprint's disc for ground robots), at the path's positions and along the segments
/// between them that are joined as the trajectory clearance joins them (record_gap), sampled
/// every half cell. Occupied cells stay occupied. The body still only has to avoid occupied
/// cells.
enum class UnknownSpace { Free, Occupied };
std::string_view to_string(UnknownSpace u);
/// "free" or "occupied"; throws ParameterError otherwise.
UnknownSpace unknown_space_from_string(std::string_view s);

/// A start and a goal: two positions of the flown path.
struct PlanPair {
  std::size_t start = 0, goal = 0;  ///< indices into the path
  double flown_length = 0.0;        ///< the path's length between them (map units)
};

struct PairParams {
  std::size_t pairs = 10;
  std::uint64_t seed = 1;
  /// Start and goal lie at least this share of the path's length apart along the path.
  double min_share = 0.2;
};

/// Whether a straight line between two path positions (indices) tests the map: a pair the
/// truth separates (its straight line comes too close to the reference) needs the map to show
/// what is in the way.
using PairPreference = std::function<bool(std::size_t start, std::size_t goal)>;

/// Up to `params.pairs` pairs among the path positions: pair k draws (from its own generator,
/// seed and k) up to 64 candidates, each a start drawn uniformly from the positions and a goal
/// drawn uniformly from the positions at least min_share of the path's length away along it,
/// and takes the first candidate that `prefer` accepts, else the first candidate (every
/// candidate is accepted without `prefer`). Fewer pairs when the path is too short. Throws
/// ParameterError for min_share outside [0, 1).
std::vector<PlanPair> choose_pairs(const Trajectory& path, const PairParams& params,
                                   const PairPreference& prefer = {});

struct PlannerParams {
  UnknownSpace unknown = UnknownSpace::Free;
  /// RRTConnect iterations per plan (calls of its termination condition); > 0.
  std::size_t max_iterations = 5000;
  std::uint64_t seed = 1;
  /// The planning box (map units); aerial plans stay inside it, ground plans inside its
  /// footprint in the ground plane. lo < hi on every axis.
  Eigen::Vector3d lo = Eigen::Vector3d::Zero(), hi = Eigen::Vector3d::Zero();
  /// At most this many finest cells in the aerial planner's voxel table (the box at the map's
  /// resolution), and in the ground planner's table of flown cells (the box's footprint at the
  /// grid's resolution, with unknown space occupied); more is a ParameterError that names the
  /// resolution.
  std::size_t max_cells = std::size_t{1} << 27;
  Parallel parallel;
};

/// The box of the path's positions, widened on each axis by `share` of its extent on that axis
/// plus `pad` (map units).
void planning_box(const Trajectory& path, double share, double pad, Eigen::Vector3d& lo,
                  Eigen::Vector3d& hi);

struct Plan {
  PlanPair pair;
  /// OMPL's status in words: "Exact solution", "Invalid start state", "Timeout", ...
  std::string status;
  bool found = false;  ///< an exact solution
  /// The shortened plan's waypoints (3D, map units); ground plans at the band's ground plus the
  /// camera height. Empty when not found.
  std::vector<Eigen::Vector3d> waypoints;
  double length = 0.0;  ///< of the waypoints' polyline
  std::size_t iterations = 0;
  double seconds = 0.0;
  /// Against the truth (check_against_truth): -1 not checked, 0 clear, 1 collides.
  int collides_truth = -1;
  /// The smallest distance from the plan to a reference point (plain, not squared; for ground
  /// robots in the ground plane, over the points in the body's band); -1 when not checked.
  double truth_clearance = -1.0;
};

struct PlanReport {
  std::vector<Plan> plans;
  std::size_t found = 0;
  /// Found plans that collide with the truth; -1 when not checked.
  long colliding = -1;
  /// The smallest Plan::truth_clearance over the found plans (how close the closest plan came to
  /// the truth, plain distance, map units); -1 when not checked or none was found.
  double closest_to_truth = -1.0;
  /// Mean over found plans of length / flown_length (0 when none is found).
  double mean_length_ratio = 0.0;
  double seconds = 0.0;  ///< all plans (wall clock; it and Plan::seconds vary between runs)
  UnknownSpace unknown = UnknownSpace::Free;
};

/// Aerial plans: the robot's ball (radius) about each state must touch no occupied leaf of
/// `map` (leaf cubes, as OccupancyMap::body_collides), motions checked every half cell. Throws
/// ParameterError for a robot that is not aerial, bad params or a box over max_cells.
PlanReport plan_in_octree(const octo::OccupancyMap& map, const Trajectory& path,
                          const std::vector<PlanPair>& pairs, const RobotModel& robot,
                          const PlannerParams& params);

/// Ground plans in the grid's plane: the robot's footprint (a disc of its radius) must touch no
/// occupied cell (cell squares), motions checked every half cell. `ground` is the height of the
/// ground the grid's band stands on (waypoints are at ground + camera_height). Throws
/// ParameterError for a robot that is not a ground robot, an up axis other than the grid's, or
/// bad params.
PlanReport plan_in_grid(const octo::OccupancyGrid& grid, const Trajectory& path,
                        const std::vector<PlanPair>& pairs, const RobotModel& robot, double ground,
                        const PlannerParams& params);

/// The truth a plan is checked against: reference surface points. The clearance of an aerial
/// robot at p is the plain distance from p to the nearest reference point; of a ground robot,
/// the distance in the ground plane to the nearest reference point in its band,
/// (ground + step, ground + height].
class Truth {
 public:
  /// `ground` is used for ground robots only. The points are copied.
  Truth(const std::vector<Eigen::Vector3f>& reference, const RobotModel& robot, double ground);
  ~Truth();
  Truth(Truth&&) noexcept;
  Truth& operator=(Truth&&) noexcept;
  /// +inf when there is no relevant reference point.
  double clearance(const Eigen::Vector3d& p) const;
  /// The smallest clearance along a polyline sampled every `step` (> 0), its vertices included.
  double clearance(const std::vector<Eigen::Vector3d>& polyline, double step) const;
  /// The smallest clearance along the flown path: its segments sampled every `step`, except
  /// segments over `max_gap` seconds (record_gap), of which only the two end poses count.
  double path_clearance(const Trajectory& path, double max_gap, double step) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Checks every found plan against the truth, its polyline sampled every `step` (map units,
/// > 0): a plan collides when its clearance is below `radius`. Fills collides_truth and
/// truth_clearance, and report.colliding.
void check_against_truth(PlanReport& report, const Truth& truth, double radius, double step,
                         const Parallel& parallel = {});

}  // namespace slampost::planning
