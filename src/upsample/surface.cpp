// Surface densification: Poisson (poisson.hpp), trimmed by density and by distance to the map,
// sampled uniformly.
#include "slampost/upsample/surface.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <string>

#include "poisson.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/mesh_sampling.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::upsample {

namespace {

void check(const SurfaceParams& p) {
  if (p.depth < 1 || p.depth > 16) throw ParameterError("surface: depth must be 1..16");
  if (!(std::isfinite(p.scale) && p.scale >= 1))
    throw ParameterError("surface: scale must be a finite number >= 1");
  if (p.normal_neighbors < 3) throw ParameterError("surface: normal_neighbors must be >= 3");
  if (!(p.density_quantile >= 0 && p.density_quantile < 1))
    throw ParameterError("surface: density_quantile must be in [0, 1)");
  if (!(std::isfinite(p.max_distance) && p.max_distance > 0))
    throw ParameterError("surface: max_distance must be a finite number > 0");
  if (!(std::isfinite(p.spacing) && p.spacing > 0))
    throw ParameterError("surface: spacing must be a finite number > 0");
  if (p.max_output_points < 1) throw ParameterError("surface: max_output_points must be >= 1");
}

}  // namespace

bool surface_available() {
  return detail::poisson_available();
}

SurfaceResult surface(const PointCloud& cloud, const SurfaceParams& p) {
  const auto t0 = std::chrono::steady_clock::now();
  check(p);
  const std::size_t n = cloud.size();
  if (n < static_cast<std::size_t>(p.normal_neighbors))
    throw InputError("surface: " + std::to_string(n) + " points, fewer than normal_neighbors (" +
                     std::to_string(p.normal_neighbors) + ")");
  if (!p.viewpoints.empty() && p.viewpoints.size() != n)
    throw InputError("surface: " + std::to_string(p.viewpoints.size()) + " viewpoints for " +
                     std::to_string(n) + " points");
  std::vector<Eigen::Vector3d> pts(n);
  for (std::size_t i = 0; i < n; ++i) pts[i] = cloud.positions[i].cast<double>();
  detail::PoissonMesh pm = detail::poisson(pts, p.viewpoints, p.normal_neighbors, p.depth, p.scale);
  SurfaceResult r;
  r.mesh_vertices = pm.vertices.size();
  r.mesh_triangles = pm.triangles.size();

  // Trimming: low density (far from the samples the solver saw) or far from every map point.
  const std::size_t nv = pm.vertices.size();
  std::vector<char> keep(nv, 1);
  if (nv > 0 && p.density_quantile > 0) {
    std::vector<double> d = pm.densities;
    const auto q = static_cast<std::size_t>(p.density_quantile * static_cast<double>(nv - 1));
    std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(q), d.end());
    const double threshold = d[q];
    for (std::size_t i = 0; i < nv; ++i)
      if (pm.densities[i] < threshold) {
        keep[i] = 0;
        ++r.trimmed_by_density;
      }
  }
  const search::KdTree tree(cloud);
  const double max2 = p.max_distance * p.max_distance;
  std::vector<char> far(nv, 0);
  p.parallel.for_range(nv, 4096, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t j = 0;
      double d2 = 0;
      tree.nearest(pm.vertices[i].cast<float>(), &j, &d2);
      far[i] = d2 > max2;
    }
  });
  for (std::size_t i = 0; i < nv; ++i)
    if (keep[i] && far[i]) {
      keep[i] = 0;
      ++r.trimmed_by_distance;
    }

  // The kept part as a mesh: kept vertices renumbered, triangles with all three kept.
  TriangleMesh mesh;
  std::vector<std::uint32_t> index(nv, UINT32_MAX);
  for (std::size_t i = 0; i < nv; ++i)
    if (keep[i]) {
      index[i] = static_cast<std::uint32_t>(mesh.vertices.positions.size());
      mesh.vertices.positions.push_back(pm.vertices[i].cast<float>());
    }
  for (const auto& t : pm.triangles) {
    const std::uint32_t a = index[static_cast<std::size_t>(t[0])],
                        b = index[static_cast<std::size_t>(t[1])],
                        c = index[static_cast<std::size_t>(t[2])];
    if (a != UINT32_MAX && b != UINT32_MAX && c != UINT32_MAX) mesh.triangles.push_back({a, b, c});
  }
  r.kept_triangles = mesh.triangles.size();
  r.cloud.positions = sample_mesh_surface(mesh, p.spacing, p.max_output_points);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace slampost::upsample
