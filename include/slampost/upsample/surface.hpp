#pragma once
/// @file surface.hpp
/// Surface densification: a screened Poisson reconstruction of the map (Open3D's implementation,
/// Kazhdan & Hoppe 2013), trimmed where the map does not support it, sampled uniformly. Unlike
/// MLS it closes the holes between sparse map points with a watertight surface; the trimming
/// takes back what it closed where no map point is near (and, in the pipeline's stage, where
/// the keyframe rays carved free space: StageResult free_space).
///
/// Steps (docs/UPSAMPLING.md, "Surface"):
///  1. normals: PCA over the `normal_neighbors` nearest points (Open3D EstimateNormals), each
///     oriented toward its point's viewpoint (the keyframe that observed it); without
///     viewpoints, Open3D's consistent tangent-plane orientation;
///  2. Poisson at octree `depth` over the box grown by `scale`;
///  3. trimming: vertices whose Poisson density is below the `density_quantile` of all
///     densities, and vertices farther than `max_distance` (plain distance, cloud units) from
///     every input point, are removed with their triangles;
///  4. area-uniform samples about `spacing` apart (core/mesh_sampling.hpp), plus the kept
///     vertices.
/// The same input gives the same output for any Parallel::threads (the Poisson solver runs with
/// one thread, the only step whose result depended on the thread count: tested).
#include <Eigen/Core>
#include <cstddef>
#include <span>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::upsample {

struct SurfaceParams {
  int depth = 9;              ///< Poisson octree depth (resolution 2^depth over the box), 1..16
  double scale = 1.1;         ///< the reconstruction box / the input's bounding box, >= 1
  int normal_neighbors = 20;  ///< points per normal fit (the point included), >= 3
  /// Vertices with a Poisson density below this quantile of all densities are trimmed (Open3D's
  /// recipe), in [0, 1).
  double density_quantile = 0.05;
  double max_distance = 0.0;  ///< trim vertices farther than this from every input point; > 0
  double spacing = 0.0;       ///< target spacing of the output samples; > 0
  std::size_t max_output_points = 20'000'000;  ///< the spacing grows to respect it
  /// One per input point: the camera position that observed it (normals point toward it).
  /// Empty: orientation by the consistent tangent plane.
  std::span<const Eigen::Vector3d> viewpoints;
  Parallel parallel;
};

struct SurfaceResult {
  PointCloud cloud;                                             ///< the samples (positions only)
  std::size_t mesh_vertices = 0, mesh_triangles = 0;            ///< of the Poisson mesh
  std::size_t trimmed_by_density = 0, trimmed_by_distance = 0;  ///< vertices
  std::size_t kept_triangles = 0;
  double seconds = 0.0;
};

/// Whether this build has the Poisson solver (Open3D found at configure time).
bool surface_available();

/// Throws ParameterError for bad parameters or a build without Open3D, InputError for fewer
/// than normal_neighbors input points or viewpoints that do not match the points.
SurfaceResult surface(const PointCloud& cloud, const SurfaceParams& params);

}  // namespace slampost::upsample
