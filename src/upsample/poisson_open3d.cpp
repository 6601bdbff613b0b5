// The screened Poisson reconstruction of Open3D (geometry::TriangleMesh::
// CreateFromPointCloudPoisson, Kazhdan & Hoppe's PoissonRecon inside) and its normals.
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>

#include "poisson.hpp"

namespace slampost::upsample::detail {

bool poisson_available() {
  return true;
}

PoissonMesh poisson(const std::vector<Eigen::Vector3d>& points,
                    std::span<const Eigen::Vector3d> viewpoints, int k, int depth, double scale) {
  open3d::geometry::PointCloud pc;
  pc.points_ = points;
  // Per point independent fits: the same normals for any OpenMP thread count.
  pc.EstimateNormals(open3d::geometry::KDTreeSearchParamKNN(k), false);
  if (!viewpoints.empty()) {
    for (std::size_t i = 0; i < points.size(); ++i)
      if (pc.normals_[i].dot(viewpoints[i] - points[i]) < 0) pc.normals_[i] = -pc.normals_[i];
  } else {
    pc.OrientNormalsConsistentTangentPlane(static_cast<std::size_t>(k));
  }
  // One solver thread: PoissonRecon's parallel reductions are not bit-for-bit repeatable.
  auto [mesh, densities] = open3d::geometry::TriangleMesh::CreateFromPointCloudPoisson(
      pc, static_cast<std::size_t>(depth), 0.0f, static_cast<float>(scale), false, 1);
  PoissonMesh out;
  out.vertices = std::move(mesh->vertices_);
  out.triangles = std::move(mesh->triangles_);
  out.densities = std::move(densities);
  return out;
}

}  // namespace slampost::upsample::detail
