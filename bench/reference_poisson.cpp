// Open3D's screened Poisson reconstruction run on a sparse map the way a user runs it, the
// Open3D anchor of scripts/quality-benchmark (docs/BENCHMARKS.md, "Map quality"; issue 44):
//   1. Open3D's statistical filter (20 neighbours, std ratio 2.0: Open3D's tutorial values);
//   2. PCA normals over 30 neighbours, each oriented toward the cameras that observed its point
//      (the map's `keyframes` observer lists, else its `first_keyframe`, else the nearest
//      keyframe): the sign that agrees with most observers' lines of sight;
//   3. screened Poisson at depth 9;
//   4. the vertices below the 0.1 density quantile removed, and those farther than 3 spacings of
//      the map (its median nearest-neighbour distance) from every filtered input point;
//   5. Open3D's uniform sampling at one sample per (half the map's spacing)^2 of area.
// slampost's readers and writers move the clouds in and out; everything else is Open3D.
//   reference_poisson MAP_GT.ply KEYFRAMES_GT.txt OUT.ply [--density-quantile Q] [--max-distance N]
// (Q 0.1, N 3 spacings by default; --density-quantile 0.01 --max-distance 0 is the 1 % trim of
// Open3D's tutorial that BENCHMARKS.md's runs before 2026-12-24 used.)
#include <open3d/geometry/KDTreeFlann.h>
#include <open3d/geometry/KDTreeSearchParam.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/geometry/TriangleMesh.h>
#include <open3d/utility/Random.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/search/spacing.hpp"

namespace {

using slampost::PointCloud;

/// +1 or -1: the sign of `n` that faces most of the cameras that observed map point `i`.
double facing_sign(const PointCloud& map, std::size_t i, const Eigen::Vector3d& p,
                   const Eigen::Vector3d& n, const std::vector<Eigen::Vector3d>& cams,
                   const open3d::geometry::KDTreeFlann& nearest) {
  double votes = 0;
  auto vote = [&](std::size_t k) {
    if (k < cams.size()) votes += n.dot((cams[k] - p).normalized());
  };
  if (const auto* l = map.find_list("keyframes"); l && !l->of(i).empty()) {
    for (std::uint32_t k : l->of(i)) vote(k);
  } else if (const auto* a = map.find_attribute("first_keyframe"); a && a->values[i] >= 0) {
    vote(static_cast<std::size_t>(a->values[i]));
  } else {
    std::vector<int> idx(1);
    std::vector<double> d2(1);
    nearest.SearchKNN(p, 1, idx, d2);
    vote(static_cast<std::size_t>(idx[0]));
  }
  return votes < 0 ? -1.0 : 1.0;
}

int usage() {
  std::fprintf(stderr,
               "usage: reference_poisson MAP_GT.ply KEYFRAMES_GT.txt OUT.ply "
               "[--density-quantile Q] [--max-distance SPACINGS]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace slampost;
  if (argc < 4 || argc % 2 != 0) return usage();
  double quantile = 0.1, max_distance = 3.0;
  for (int i = 4; i + 1 < argc; i += 2) {
    const std::string o = argv[i];
    if (o == "--density-quantile") {
      quantile = std::strtod(argv[i + 1], nullptr);
    } else if (o == "--max-distance") {
      max_distance = std::strtod(argv[i + 1], nullptr);
    } else {
      return usage();
    }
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
    const open3d::geometry::KDTreeFlann cam_tree(cams);
    for (std::size_t i = 0; i < clean->points_.size(); ++i) {
      const double s =
          facing_sign(map, kept[i], clean->points_[i], clean->normals_[i], kf.positions, cam_tree);
      clean->normals_[i] *= s;
    }
    auto [mesh, density] = open3d::geometry::TriangleMesh::CreateFromPointCloudPoisson(*clean, 9);
    std::vector<bool> drop(density.size(), false);
    if (quantile > 0 && !density.empty()) {
      std::vector<double> sorted = density;
      const auto q =
          std::min(sorted.size() - 1, static_cast<std::size_t>(quantile * sorted.size()));
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(q),
                       sorted.end());
      for (std::size_t i = 0; i < density.size(); ++i) drop[i] = density[i] < sorted[q];
    }
    if (max_distance > 0) {
      const open3d::geometry::KDTreeFlann input_tree(*clean);
      const double r2 = max_distance * spacing * max_distance * spacing;
      std::vector<int> idx(1);
      std::vector<double> d2(1);
      for (std::size_t i = 0; i < mesh->vertices_.size(); ++i) {
        input_tree.SearchKNN(mesh->vertices_[i], 1, idx, d2);
        if (d2[0] > r2) drop[i] = true;
      }
    }
    mesh->RemoveVerticesByMask(drop);
    const double step = 0.5 * spacing;
    const auto n = static_cast<std::size_t>(mesh->GetSurfaceArea() / (step * step));
    PointCloud out;
    if (n > 0) {
      open3d::utility::random::Seed(1);  // the same samples on every run
      const auto samples = mesh->SamplePointsUniformly(n);
      for (const auto& p : samples->points_) out.positions.push_back(p.cast<float>());
    }
    io::write_cloud(argv[3], out);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf(
        "{\"input\": %zu, \"filtered\": %zu, \"mesh_vertices\": %zu, \"points\": %zu, "
        "\"density_quantile\": %g, \"max_distance_spacings\": %g, \"seconds\": %.3f}\n",
        map.size(), clean->points_.size(), mesh->vertices_.size(), out.size(), quantile,
        max_distance, s);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "reference_poisson: %s\n", e.what());
    return 1;
  }
  return 0;
}
