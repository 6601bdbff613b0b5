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

}  // namespace slampost::octo
