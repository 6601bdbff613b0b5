#pragma once
/// @file grid.hpp
/// A 2D occupancy grid from an octree, for ROS map_server / Nav2 (`map.pgm` + `map.yaml`,
/// trinary mode). The grid's cells are the octree's finest cells seen from above: cell (i, j)
/// is the column of octree keys (u, v) = (origin key + i, origin key + j) in the ground plane
/// (plane_axes(up)), so no resampling happens.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "slampost/core/robot.hpp"
#include "slampost/octomap/occupancy.hpp"

namespace slampost::octo {

struct GridParams {
  UpAxis up = UpAxis::PosZ;
  /// The height band (along up, map units), band_min < band_max: a leaf counts when its height
  /// range reaches above band_min and starts at or below band_max, i.e. overlaps
  /// (band_min, band_max], as a ground robot's body (cube_touches_body).
  double band_min = 0.0, band_max = 0.0;
  /// Occupied cells are grown by this radius (0: none): every cell whose centre is within it
  /// (plain distance between cell centres in the plane) of an occupied cell's centre becomes
  /// occupied too, as a robot of that radius sees the map.
  double inflation = 0.0;
  /// The most cells the grid may have (`slampost grid --max-cells`): the size is computed from
  /// the band's leaves before anything is allocated; above it, a ParameterError with the size.
  /// A coarse leaf spans many cells (8 leaves at depth 1 of a resolution-1 tree: 65536^2).
  std::size_t max_cells = 100'000'000;
};

/// ROS nav_msgs/OccupancyGrid values.
constexpr std::int8_t kGridUnknown = -1, kGridFree = 0, kGridOccupied = 100;

struct OccupancyGrid {
  double resolution = 0.0;
  /// The lower-left corner of cell (0, 0), in the ground plane's (u, v) coordinates (map units).
  double origin_u = 0.0, origin_v = 0.0;
  std::size_t width = 0, height = 0;  ///< cells along u and v
  /// Row-major, row 0 at the smallest v (as nav_msgs/OccupancyGrid's data): an occupied leaf in
  /// the band makes the column occupied; else a free leaf in the band makes it free (the rays
  /// carved it); else it stays unknown.
  std::vector<std::int8_t> cells;
  std::size_t occupied = 0, free = 0, unknown = 0;
  std::size_t inflated = 0;  ///< of `occupied`, cells occupied only by the inflation
  UpAxis up = UpAxis::PosZ;
  std::int8_t at(std::size_t i, std::size_t j) const { return cells[j * width + i]; }
};

/// The grid of `map` over the band; the grid covers the columns of every known leaf in the
/// band (empty, width 0, when there is none). Throws ParameterError for an empty or reversed
/// band, or a negative or non-finite inflation.
OccupancyGrid project_grid(const OccupancyMap& map, const GridParams& params);

/// The grid as a binary PGM (P5, 8 bits): occupied 0, free 254, unknown 205, the first image row
/// the largest v (map_server flips it back).
std::string grid_pgm(const OccupancyGrid& grid);
/// map_server's YAML: image, mode trinary, resolution, origin [u, v, 0], negate 0,
/// occupied_thresh 0.65, free_thresh 0.196 (so that 205 reads as unknown in trinary mode).
std::string grid_yaml(const OccupancyGrid& grid, const std::string& image);
/// Writes `yaml_path` and the PGM beside it (same stem, .pgm), atomically; refuses to overwrite
/// any of `inputs`.
void write_grid(const OccupancyGrid& grid, const std::filesystem::path& yaml_path,
                const std::vector<std::filesystem::path>& inputs = {});

/// Nav2's costmap_2d cost values.
constexpr std::uint8_t kCostFree = 0, kCostInscribed = 253, kCostLethal = 254;

/// Nav2's inflation layer (nav2_costmap_2d::InflationLayer) for a round robot.
struct CostmapParams {
  double inscribed_radius = 0.0;     ///< the robot's radius (its footprint's inscribed radius)
  double inflation_radius = 0.0;     ///< >= inscribed_radius; costs reach this far
  double cost_scaling_factor = 0.0;  ///< > 0, per map unit
};

/// The inflated costmap of a grid, as Nav2's inflation layer computes it with
/// track_unknown_space false (unknown cells count as free space; the trinary map.pgm keeps
/// them). For a cell at distance d (map units, between cell centres, exact Euclidean) from the
/// nearest occupied cell: 254 (lethal) at d = 0; 253 (inscribed) for d <= inscribed_radius;
/// else floor(252 exp(-cost_scaling_factor (d - inscribed_radius))) when d is within
/// ceil(inflation_radius / resolution) cells (Nav2's cellDistance); else 0.
struct Costmap {
  double resolution = 0.0, origin_u = 0.0, origin_v = 0.0;
  std::size_t width = 0, height = 0;
  std::vector<std::uint8_t> cost;  ///< row-major, row 0 at the smallest v (as OccupancyGrid)
  CostmapParams params;
  std::size_t lethal = 0, inscribed = 0, inflated = 0, free = 0;  ///< inflated: 1..252
  std::uint8_t at(std::size_t i, std::size_t j) const { return cost[j * width + i]; }
};

/// Throws ParameterError for a negative or non-finite radius, inflation_radius below the
/// inscribed radius or a cost_scaling_factor that is not > 0.
Costmap inflate_costmap(const OccupancyGrid& grid, const CostmapParams& params);

/// The costmap as map_server (Nav2) reads it in `scale` mode: the occupancy value
/// v = round(cost x 100 / 254), at most 99 below lethal (100 is lethal to Nav2's static layer),
/// written as the grey level 255 - round(2.55 x 0.99 v) (0 for lethal); the YAML has mode scale,
/// negate 0, occupied_thresh 0.99 and free_thresh 0.0, so that map_server's rule
/// rint((occ - free_thresh) / (occupied_thresh - free_thresh) x 100) with occ = (255 - grey) /
/// 255 gives v back, and the static layer's cost = v x 254 / 100 the cost to within 1.27.
std::string costmap_pgm(const Costmap& costmap);
std::string costmap_yaml(const Costmap& costmap, const std::string& image);
/// The occupancy value (0..100) written for a cost, and the grey level written for it.
int costmap_value(std::uint8_t cost);
int costmap_grey(int value);
/// Writes `yaml_path` and the PGM beside it (same stem, .pgm), atomically; refuses to overwrite
/// any of `inputs`.
void write_costmap(const Costmap& costmap, const std::filesystem::path& yaml_path,
                   const std::vector<std::filesystem::path>& inputs = {});

}  // namespace slampost::octo
