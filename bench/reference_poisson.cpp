// The plain Open3D recipe a user would run on a sparse map, as the reference row of the surface
// comparison (scripts/surface-benchmark, docs/PIPELINE.md): Open3D's statistical filter (20
// neighbours, std ratio 2), PCA normals over 30 neighbours oriented toward the nearest keyframe,
// screened Poisson at depth 9, the vertices below the 1 % density quantile removed (Open3D's
// tutorial), then Open3D's uniform sampling at one point per (half the map's spacing)^2 of area.
// slampost's readers and writers move the clouds in and out; the rest is Open3D.
//   reference_poisson MAP_GT.ply KEYFRAMES_GT.txt OUT.ply
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>

#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/search/spacing.hpp"

int main(int argc, char** argv) {
  using namespace slampost;
  if (argc != 4) {
    std::fprintf(stderr, "usage: reference_poisson MAP_GT.ply KEYFRAMES_GT.txt OUT.ply\n");
    return 2;
  }
  try {
    const auto t0 = std::chrono::steady_clock::now();
    const PointCloud map = io::read_cloud(argv[1]).cloud;
    const Trajectory kf = io::read_trajectory(argv[2]).trajectory;
    const double spacing = search::compute_spacing(map).median;
    open3d::geometry::PointCloud pc;
    for (const auto& p : map.positions) pc.points_.push_back(p.cast<double>());
    auto [clean, kept] = pc.RemoveStatisticalOutliers(20, 2.0);
    clean->EstimateNormals(open3d::geometry::KDTreeSearchParamKNN(30));
    open3d::geometry::PointCloud cams;
    cams.points_ = kf.positions;
    const open3d::geometry::KDTreeFlann tree(cams);
    for (std::size_t i = 0; i < clean->points_.size(); ++i) {
      std::vector<int> idx(1);
      std::vector<double> d2(1);
      tree.SearchKNN(clean->points_[i], 1, idx, d2);
      if (clean->normals_[i].dot(cams.points_[static_cast<std::size_t>(idx[0])] -
                                 clean->points_[i]) < 0)
        clean->normals_[i] = -clean->normals_[i];
    }
    auto [mesh, density] = open3d::geometry::TriangleMesh::CreateFromPointCloudPoisson(*clean, 9);
    std::vector<double> sorted = density;
    const std::size_t q = sorted.size() / 100;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(q), sorted.end());
    std::vector<bool> low(density.size());
    for (std::size_t i = 0; i < density.size(); ++i) low[i] = density[i] < sorted[q];
    mesh->RemoveVerticesByMask(low);
    const double step = 0.5 * spacing;
    const auto n = static_cast<std::size_t>(mesh->GetSurfaceArea() / (step * step));
    const auto samples = mesh->SamplePointsUniformly(std::max<std::size_t>(n, 1));
    PointCloud out;
    for (const auto& p : samples->points_) out.positions.push_back(p.cast<float>());
    io::write_cloud(argv[3], out);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "{\"input\": %zu, \"filtered\": %zu, \"mesh_vertices\": %zu, \"points\": %zu, "
        "\"seconds\": %.3f}\n",
        map.size(), clean->points_.size(), mesh->vertices_.size(), out.size(), s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reference_poisson: %s\n", e.what());
    return 1;
  }
  return 0;
}
