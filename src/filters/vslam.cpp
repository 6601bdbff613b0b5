#include "slampost/filters/vslam.hpp"

#include <chrono>
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::filters {
namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void check_distance(double d, const char* what) {
  if (!std::isfinite(d) || d < 0) throw ParameterError(std::string(what) + " must be a finite number >= 0");
}

}  // namespace

FilterResult observation_filter(const PointCloud& cloud, const ObservationParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  if (!std::isfinite(p.min_observations)) throw ParameterError("observation filter: the minimum must be finite");
  const Attribute* a = cloud.find_attribute(p.attribute);
  if (!a) throw InputError("observation filter: the cloud has no '" + p.attribute + "' attribute (a per-point observation count)");
  const auto t0 = std::chrono::steady_clock::now();
  FilterResult r;
  for (std::size_t i = 0; i < cloud.size(); ++i)
    (a->values[i] >= p.min_observations ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
  r.seconds = since(t0);
  return r;
}

TrajectoryDistanceResult trajectory_distance_filter(const PointCloud& cloud, const Trajectory& traj, const TrajectoryDistanceParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  check_distance(p.max_distance, "trajectory distance filter: max distance");
  if (traj.empty()) throw InputError("trajectory distance filter: the trajectory has no poses");
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<Eigen::Vector3f> cams(traj.size());
  for (std::size_t i = 0; i < traj.size(); ++i) cams[i] = traj.positions[i].cast<float>();
  const search::KdTree tree(cams);
  TrajectoryDistanceResult r;
  const std::size_t n = cloud.size();
  r.distances.assign(n, 0.0);
  p.parallel.for_range(n, 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t idx;
      double d2;
      tree.knn(cloud.positions[i], 1, &idx, &d2);
      r.distances[i] = std::sqrt(d2);
    }
  });
  for (std::size_t i = 0; i < n; ++i) (r.distances[i] <= p.max_distance ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
  r.seconds = since(t0);
  return r;
}

TrajectoryDistanceResult viewing_distance_filter(const PointCloud& cloud, const Trajectory& kf, const ViewingDistanceParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  check_distance(p.max_distance, "viewing distance filter: max distance");
  const Attribute* a = cloud.find_attribute(p.attribute);
  if (!a) throw InputError("viewing distance filter: the cloud has no '" + p.attribute + "' attribute (index of the observing keyframe)");
  const auto t0 = std::chrono::steady_clock::now();
  TrajectoryDistanceResult r;
  r.distances.resize(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const double k = a->values[i];
    if (!(k >= 0) || k >= static_cast<double>(kf.size()) || k != std::floor(k))
      throw InputError("viewing distance filter: point " + std::to_string(i) + " has " + p.attribute + " = " + std::to_string(k) +
                       ", expected a keyframe index in 0.." + std::to_string(kf.size() == 0 ? 0 : kf.size() - 1));
    r.distances[i] = (cloud.positions[i].cast<double>() - kf.positions[static_cast<std::size_t>(k)]).norm();
    (r.distances[i] <= p.max_distance ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
  }
  r.seconds = since(t0);
  return r;
}

}  // namespace slampost::filters
