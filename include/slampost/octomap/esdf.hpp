#pragma once
/// @file esdf.hpp
/// A 3D Euclidean distance field (ESDF, as voxblox and FIESTA give aerial planners) from an
/// octree: for every finest cell of a box, the distance from its centre to the nearest occupied
/// cell's centre, exact (Felzenszwalb and Huttenlocher's separable squared-distance transform,
/// "Distance Transforms of Sampled Functions", Theory of Computing 8, 2012: the lower envelope
/// of parabolas along x, then y, then z). Unknown cells count as not occupied.
#include <Eigen/Core>
#include <cstddef>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/octomap/occupancy.hpp"

namespace slampost::octo {

struct EsdfParams {
  /// The box (map units); empty (lo > hi, the default): the box of the octree's known leaves.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1.0), hi = Eigen::Vector3d::Constant(-1.0);
  /// The most cells (default 1.5e8, 600 MB of floats): the size is computed first; above it, a
  /// ParameterError with the size that asks for a coarser resolution or a smaller box.
  std::size_t max_cells = 150'000'000;
};

struct Esdf {
  double resolution = 0.0;
  /// The lower corner of cell (0, 0, 0), on the octree's cell boundaries.
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  std::size_t nx = 0, ny = 0, nz = 0;
  /// Map units; +infinity where no cell of the box is occupied. Index i + nx (j + ny k).
  std::vector<float> distance;
  std::size_t occupied = 0;  ///< occupied cells in the box
  float at(std::size_t i, std::size_t j, std::size_t k) const {
    return distance[i + nx * (j + ny * k)];
  }
  /// The distance of the cell holding p; +infinity outside the box.
  double at(const Eigen::Vector3d& p) const;
};

/// The exact squared distance transform of one line: d[q] = min_p ((q - p)^2 + f[p]) over the
/// finite f[p]; +infinity where every f is. In place, `n` values `stride` apart.
void squared_distance_1d(double* f, std::size_t n, std::size_t stride, std::vector<double>& tmp);

Esdf compute_esdf(const OccupancyMap& map, const EsdfParams& params = {});

/// The binary file (docs/PLANNING.md, "The ESDF"): the 8 bytes "SLPESDF1", then little-endian
/// uint64 nx, ny, nz, float64 resolution, float64 origin x, y, z, then nx ny nz float32
/// distances, x fastest. Atomic; refuses to overwrite any of `inputs`.
std::string esdf_bytes(const Esdf& esdf);
void write_esdf(const Esdf& esdf, const std::filesystem::path& path,
                const std::vector<std::filesystem::path>& inputs = {});
/// Reads esdf_bytes' format back; throws InputError naming `source` for anything else.
Esdf parse_esdf(std::string_view bytes, std::string_view source);
Esdf read_esdf(const std::filesystem::path& path);

}  // namespace slampost::octo
