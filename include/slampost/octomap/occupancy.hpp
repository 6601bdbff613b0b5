#pragma once
/// @file occupancy.hpp
/// OctoMap export (liboctomap, Debian's liboctomap-dev): an occupancy octree of a map, with
/// free space carved by the rays from the keyframes that observed each point. liboctomap's own
/// insertion does the work (insertPointCloud per keyframe: free cells along each ray, the end
/// cell occupied, occupied wins within one scan, each cell updated once per scan), so results
/// are liboctomap's. liboctomap stays out of this header (pimpl).
#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/point_cloud.hpp"
#include "slampost/core/robot.hpp"
#include "slampost/core/trajectory.hpp"

namespace slampost::octo {

struct OccupancyParams {
  double resolution = 0.0;  ///< leaf edge (units), > 0
  double max_range = -1.0;  ///< rays longer than this are truncated (no end cell); < 0: unlimited
  double prob_hit = 0.7;    ///< liboctomap's defaults
  double prob_miss = 0.4;
  double clamp_min = 0.1192;
  double clamp_max = 0.971;
  double occupancy_threshold = 0.5;
  /// Free space from rays. A point's rays start at every keyframe of its observer list (the
  /// `keyframe_list`, PointCloud::lists), else at its one observing keyframe (the
  /// `keyframe_attribute`, an index into the keyframes), else at the nearest keyframe position
  /// (search::ray_origins); one insertPointCloud per keyframe, keyframes in index order, points
  /// in input order. false: occupied cells only (each cell updated once).
  bool rays = true;
  std::string keyframe_list = "keyframes";
  std::string keyframe_attribute = "first_keyframe";
  /// With rays: every cell that holds a point (of `observed` too, when build_occupancy_map gets
  /// it) ends occupied. A ray from another keyframe that grazes a thin edge (a divider's top, a
  /// pole) passes through the edge's cells and, over several scans, carves them free although
  /// they hold points. After the scans, each such cell below the occupancy threshold is set to
  /// one hit's log-odds (logodds(prob_hit)); a cell already occupied keeps its value. Only the
  /// ends liboctomap marked count: a point beyond max_range of its ray's origin does not.
  /// false: liboctomap's insertion only.
  bool points_occupied = true;
  /// Each scan's points are reduced to the distinct cells they fall in, and the rays go to
  /// those cells' centres (liboctomap's insertPointCloud with discretize, except that points
  /// outside the octree's range are skipped as without it, where liboctomap would wrap their
  /// keys). A dense cloud has many points per cell and keyframe: an upsampled map with observer
  /// lists casts 6 M rays where 1 M cells are hit. false: one ray per point, to the point.
  bool discretize = true;
};

struct OccupancyStats {
  std::size_t leaves = 0, occupied_leaves = 0, free_leaves = 0;
  std::size_t tree_nodes = 0;  ///< liboctomap's size(): all nodes, inner ones included
  double occupied_volume = 0.0, free_volume = 0.0;  ///< units^3
  double unknown_volume = 0.0;                      ///< in the bounding box of the known cells
  double bbox_min[3] = {0, 0, 0}, bbox_max[3] = {0, 0, 0};
  std::size_t scans = 0;      ///< insertPointCloud calls (keyframes with points)
  std::size_t rays = 0;       ///< points inserted as rays (one per observation)
  std::size_t rays_cast = 0;  ///< rays liboctomap cast: with discretize, one per distinct cell
  std::size_t origin_from_list = 0, origin_from_attribute = 0, origin_from_nearest = 0;
  std::size_t cells_kept_occupied = 0;  ///< point cells the rays had left below the threshold
  std::size_t memory_bytes = 0;         ///< liboctomap's memoryUsage()
  double seconds = 0.0;
};

enum class CellState { Unknown, Free, Occupied };

/// Finest-level cell keys (x, y, z), sorted.
using CellKeys = std::vector<std::array<std::uint16_t, 3>>;

/// One leaf of the octree (a pruned leaf is one big cube).
struct Leaf {
  Eigen::Vector3d centre;
  double size = 0.0;  ///< edge length
  bool occupied = false;
  std::array<std::uint16_t, 3> key{};  ///< finest-level key of its lowest corner cell
  unsigned span = 1;                   ///< finest cells per edge (1 << levels above the finest)
};

class OccupancyMap {
 public:
  explicit OccupancyMap(const OccupancyParams& params);
  ~OccupancyMap();
  OccupancyMap(OccupancyMap&&) noexcept;
  OccupancyMap& operator=(OccupancyMap&&) noexcept;

  /// Inserts `scan` as seen from `origin` (liboctomap insertPointCloud; with
  /// OccupancyParams::discretize, one ray per distinct cell, to its centre). Returns the
  /// number of rays cast.
  std::size_t insert_scan(const std::vector<Eigen::Vector3d>& scan, const Eigen::Vector3d& origin);
  /// Where insert_scan's ray to p ends: the centre of p's cell with discretize, else p.
  Eigen::Vector3d ray_end(const Eigen::Vector3d& p) const;
  /// Marks the cells of `points` occupied, each cell once.
  void insert_occupied(const std::vector<Eigen::Vector3d>& points);
  /// Sets every cell of `points` that is not occupied (free or unknown) to one hit's log-odds
  /// (logodds(prob_hit)); occupied cells keep their value. With `within`, only the cells that
  /// also hold a point of `within`. Points outside the octree's range have no cell and are
  /// skipped (as insert_scan skips them). Returns how many cells it set.
  std::size_t keep_occupied(const std::vector<Eigen::Vector3d>& points,
                            const std::vector<Eigen::Vector3d>* within = nullptr);

  /// What mark_known_free did: cells it set free (they were unknown), cells already free, and
  /// occupied cells among them (each holds an observed point inside the robot's flown body:
  /// left occupied and reported).
  struct KnownFree {
    std::size_t set_free = 0, already_free = 0, occupied = 0;
  };
  /// Sets every unknown cell of `cells` (finest-level keys) to one miss's log-odds
  /// (logodds(prob_miss)): known free. Free and occupied cells keep their values.
  KnownFree mark_known_free(const CellKeys& cells);

  CellState state(const Eigen::Vector3d& p) const;
  /// True when an occupied leaf comes within `radius` of p (leaf cubes, not centres).
  bool occupied_within(const Eigen::Vector3d& p, double radius) const;
  /// True when an occupied leaf touches the robot's body at trajectory position p
  /// (cube_touches_body).
  bool body_collides(const Eigen::Vector3d& p, const RobotModel& robot) const;
  /// Calls f for every known leaf that overlaps the box [lo, hi] (liboctomap's leaf
  /// bounding-box iterator, in its order), or for every known leaf.
  void for_each_leaf(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                     const std::function<void(const Leaf&)>& f) const;
  void for_each_leaf(const std::function<void(const Leaf&)>& f) const;
  /// Keys (x, y, z at the finest depth) of every occupied finest-level cell, pruned leaves
  /// expanded, sorted.
  CellKeys occupied_keys() const;

  OccupancyStats stats() const;
  double resolution() const;

  /// liboctomap's .bt (maximum likelihood, via the const writer: the tree is not pruned or
  /// changed) and .ot (full log-odds) serialisations.
  std::string serialize_bt() const;
  std::string serialize_ot() const;
  /// Atomic writes; refuse to overwrite any of `inputs`.
  void write_bt(const std::filesystem::path& path,
                const std::vector<std::filesystem::path>& inputs = {}) const;
  void write_ot(const std::filesystem::path& path,
                const std::vector<std::filesystem::path>& inputs = {}) const;

  /// Reads a .bt written by liboctomap (or by write_bt) back; throws InputError.
  static OccupancyMap read_bt(const std::filesystem::path& path);
  /// Reads a .bt or an .ot (an OcTree in liboctomap's full format), told apart by the file's
  /// first line; throws InputError for anything else.
  static OccupancyMap read(const std::filesystem::path& path);
  /// read() on bytes in memory; `source` names them in errors. The header and the tree data are
  /// checked first (an OcTree id, a resolution > 0, node records that neither run past the end
  /// nor below the 16 levels: liboctomap checks neither), then liboctomap reads a header of
  /// slampost's making and exactly the checked data.
  static OccupancyMap parse(std::string_view bytes, std::string_view source);
  /// Whether the file starts as liboctomap's .bt or .ot files do (their first line); false for
  /// anything else, a file that cannot be opened and anything not a regular file (a FIFO is
  /// not opened) included.
  static bool is_octree_file(const std::filesystem::path& path);

  OccupancyStats build_stats;  ///< filled by build_occupancy_map

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  double max_range_ = -1.0;
  bool discretize_ = true;
};

/// The map's octree: rays from the keyframes (params.rays) or occupied cells only. `keyframes`
/// may be empty for occupied-only insertion; with rays and no keyframes it throws
/// ParameterError. `observed` (with rays and points_occupied): only the cells that hold a point
/// of `map` and one of `observed` are kept occupied. The pipeline passes the points its first
/// upsampler started from, so a cell of an observed map point stays occupied while a cell that
/// holds upsampled points only follows the rays (they are guesses; the rays are evidence).
OccupancyMap build_occupancy_map(const PointCloud& map, const Trajectory& keyframes,
                                 const OccupancyParams& params,
                                 const PointCloud* observed = nullptr);

/// Planning-readiness figures.
struct PlanningFigures {
  std::size_t positions = 0;
  std::size_t blocked_positions = 0;  ///< trajectory positions where the body touches an
                                      ///< occupied cell
  double blocked_share = 0.0;         ///< the camera flew there: should be 0
  RobotModel robot;
  double robot_radius = 0.0;  ///< robot.radius
  // Against the occupied cells of a reference surface (when given; -1 otherwise).
  double precision = -1.0, recall = -1.0, iou = -1.0;
  std::size_t occupied_cells = 0, reference_cells = 0, common_cells = 0;
};

/// Share of `trajectory` positions where the robot's body touches an occupied cell
/// (OccupancyMap::body_collides), and, when `reference` is non-empty, occupied-cell precision /
/// recall / IoU against the cells occupied by the reference surface samples (same resolution,
/// occupied-only insertion). Throws ParameterError for an invalid robot, or a ground robot
/// whose step is below the map's resolution.
PlanningFigures planning_figures(const OccupancyMap& map, const Trajectory& trajectory,
                                 const RobotModel& robot, const PointCloud* reference = nullptr);
/// The same with the reference's occupied cells already computed (occupied_cells), so that
/// several maps are compared with one reference without rebuilding its octree. Empty cells:
/// no reference comparison.
PlanningFigures planning_figures(const OccupancyMap& map, const Trajectory& trajectory,
                                 const RobotModel& robot, const CellKeys& reference_cells);
/// The finest cells (keys at `resolution`, sorted, distinct) of the robot's body along its flown
/// path: at every position and along every segment joined as the trajectory clearance joins them
/// (record_gap), sampled every max(resolution / 2, radius / 4) (for_each_path_sample). A cell is
/// in the body when its centre is: aerial, within the radius of a sample (plus the sample's own
/// cell); ground, within the radius of it in the ground plane, with the cell's height range
/// overlapping the body's (ground + step, ground + height] (cube_touches_body's band). Cells
/// outside the octree's 2^16 keys per axis are left out.
CellKeys flown_body_cells(const Trajectory& path, const RobotModel& robot, double resolution);

/// An aerial robot of `radius` (the ball about each position).
RobotModel aerial_robot(double radius);
/// Throws ParameterError when a ground robot's step is below `resolution`.
void check_step(const RobotModel& robot, double resolution);

/// The cells that `points` occupy at `resolution` (occupied-only insertion), sorted.
CellKeys occupied_cells(const PointCloud& points, double resolution);

}  // namespace slampost::octo
