#pragma once
/// @file mesh_distance.hpp
/// Exact distances from points to a triangle mesh: the query structure that the metrics (map
/// accuracy against a mesh reference) and the simulator (which candidate features lie on the
/// visible surface) both use. Distances are plain (not squared), in the mesh's units.
#include <Eigen/Core>
#include <memory>

#include "slampost/core/point_cloud.hpp"

namespace slampost::search {

/// Exact distance from points to a triangle mesh (bounding-volume hierarchy over triangles).
class MeshDistance {
 public:
  explicit MeshDistance(const TriangleMesh& mesh);
  ~MeshDistance();
  MeshDistance(MeshDistance&&) noexcept;
  MeshDistance& operator=(MeshDistance&&) noexcept;
  /// Plain distance from p to the nearest point of any triangle (+inf for an empty mesh).
  double distance(const Eigen::Vector3d& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Exact point-triangle distance (closest point by Voronoi regions).
double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b, const Eigen::Vector3d& c);

}  // namespace slampost::search
