#pragma once
// Internal to src/upsample: the one call into Open3D (poisson_plugin.cpp, loaded by
// poisson_dl.cpp), or its absence (poisson_none.cpp) in a build without it.
#include <Eigen/Core>
#include <span>
#include <vector>

namespace slampost::upsample::detail {

struct PoissonMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<double> densities;  ///< per vertex
};

bool poisson_available();

/// Normals by PCA over k neighbours, oriented toward each point's viewpoint (or, with none,
/// consistently along a tangent-plane graph), then screened Poisson at `depth` (one thread).
PoissonMesh poisson(const std::vector<Eigen::Vector3d>& points,
                    std::span<const Eigen::Vector3d> viewpoints, int k, int depth, double scale);

}  // namespace slampost::upsample::detail
