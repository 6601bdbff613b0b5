// The screened Poisson reconstruction of Open3D (geometry::TriangleMesh::
// CreateFromPointCloudPoisson, Kazhdan & Hoppe's PoissonRecon inside) and its normals, built as
// a plugin (libslampost_poisson.so) that poisson_dl.cpp loads on first use: Open3D and the ~110
// shared libraries it pulls in (VTK, filament, assimp, ...) cost every process ~70 ms to load,
// and only the surface upsampler needs them.
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>

#include <exception>
#include <string>

#include "poisson.hpp"

namespace {

using slampost::upsample::detail::PoissonMesh;

PoissonMesh reconstruct(const std::vector<Eigen::Vector3d>& points,
                        const Eigen::Vector3d* viewpoints, std::size_t n_viewpoints, int k,
                        int depth, double scale) {
  open3d::geometry::PointCloud pc;
  pc.points_ = points;
  // Per point independent fits: the same normals for any OpenMP thread count.
  pc.EstimateNormals(open3d::geometry::KDTreeSearchParamKNN(k), false);
  if (n_viewpoints > 0) {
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

}  // namespace

/// The plugin's one entry (poisson_dl.cpp looks it up by name): 0 and `out` filled, or 1
/// and `error` set. No exception crosses the boundary.
extern "C" __attribute__((visibility("default"))) int slampost_poisson_v1(
    const std::vector<Eigen::Vector3d>* points, const Eigen::Vector3d* viewpoints,
    std::size_t n_viewpoints, int k, int depth, double scale, PoissonMesh* out,
    std::string* error) noexcept {
  try {
    *out = reconstruct(*points, viewpoints, n_viewpoints, k, depth, scale);
    return 0;
  } catch (const std::exception& e) {
    *error = e.what();
  } catch (...) {
    *error = "unknown error";
  }
  return 1;
}
