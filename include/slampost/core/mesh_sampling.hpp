#pragma once
/// @file mesh_sampling.hpp
/// Deterministic area-uniform samples of a triangle mesh's surface.
#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "slampost/core/point_cloud.hpp"

namespace slampost {

/// About one sample per spacing^2 of area (the mesh's units; at most `max_samples`: the spacing
/// grows to respect it), placed uniformly on each triangle by one generator with a fixed seed,
/// triangles in order (a running carry of the fractional counts), then every vertex of the
/// mesh (corners count). The same mesh gives the same samples, always.
std::vector<Eigen::Vector3f> sample_mesh_surface(const TriangleMesh& mesh, double spacing,
                                                 std::size_t max_samples);

}  // namespace slampost
