#pragma once
/// @file raycast.hpp
/// Ray casting against a triangle mesh: Moeller-Trumbore ray-triangle intersection and a
/// bounding-volume hierarchy (median split on the longest axis of the centroid box, leaves of
/// at most 4 triangles). Used by the map simulator for occlusion tests. Distances are ray
/// parameters t of origin + t * dir; with a unit `dir` they are in the mesh's units.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include "slampost/core/point_cloud.hpp"

namespace slampost::sim {

struct RayHit {
  bool hit = false;
  double t = std::numeric_limits<double>::infinity();  ///< ray parameter of the hit
  std::uint32_t triangle = 0;                          ///< index into mesh.triangles
  double u = 0, v = 0;                                 ///< barycentric coordinates of the hit
};

/// Moeller-Trumbore: true when the ray origin + t * dir meets triangle (a, b, c) with
/// t in (t_min, t_max); fills t, u, v. Both faces count (no back-face culling).
bool intersect_triangle(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                        const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                        const Eigen::Vector3d& c, double t_min, double t_max, double& t, double& u,
                        double& v);

/// A BVH over the triangles of a mesh (the mesh's vertices are copied; the mesh may be freed).
/// Queries are const and thread-safe.
class RayCaster {
 public:
  RayCaster() = default;
  /// Throws InputError when a triangle references a missing vertex.
  explicit RayCaster(const TriangleMesh& mesh);

  /// Nearest hit with t in (t_min, t_max).
  RayHit intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
                   double t_max) const;
  /// True when any triangle is hit with t in (t_min, t_max) (stops at the first hit).
  bool occluded(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
                double t_max) const;

  std::size_t triangles() const { return tris_.size(); }
  std::size_t nodes() const { return nodes_.size(); }

 private:
  struct Node {
    Eigen::Vector3d lo, hi;
    std::uint32_t first = 0;  ///< leaf: first index into order_; inner: right child
    std::uint32_t count = 0;  ///< leaf: triangle count; inner: 0 (left child = this + 1)
  };
  struct Tri {
    Eigen::Vector3d a, b, c;
  };
  template <bool AnyHit>
  RayHit traverse(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, double t_min,
                  double t_max) const;
  std::uint32_t build(std::uint32_t begin, std::uint32_t end,
                      const std::vector<Eigen::Vector3d>& centroids);

  std::vector<Tri> tris_;
  std::vector<std::uint32_t> order_;
  std::vector<Node> nodes_;
};

/// Nearest hit by testing every triangle (the oracle for the BVH in tests).
RayHit intersect_brute_force(const TriangleMesh& mesh, const Eigen::Vector3d& origin,
                             const Eigen::Vector3d& dir, double t_min, double t_max);

}  // namespace slampost::sim
