#include "slampost/filters/vslam.hpp"

#include <algorithm>
#include <cfloat>
#include <chrono>
#include <limits>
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

TrajectoryDistanceResult trajectory_clearance_filter(const PointCloud& cloud, const Trajectory& traj,
                                                     const TrajectoryClearanceParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  check_distance(p.clearance, "trajectory clearance filter: clearance");
  if (traj.empty()) throw InputError("trajectory clearance filter: the trajectory has no poses");
  const auto t0 = std::chrono::steady_clock::now();
  // Segments a -> b of the path (one degenerate segment for a single pose), indexed by their
  // midpoints: |p - segment| >= |p - mid| - half_length, so a radius search of
  // clearance + the longest half length around p finds every segment that can be closer.
  const std::size_t m = traj.size() == 1 ? 1 : traj.size() - 1;
  std::vector<Eigen::Vector3d> a(m), b(m);
  std::vector<Eigen::Vector3f> mid(m);
  double half = 0.0;
  for (std::size_t s = 0; s < m; ++s) {
    a[s] = traj.positions[s];
    b[s] = traj.positions[std::min(s + 1, traj.size() - 1)];
    mid[s] = ((a[s] + b[s]) / 2).cast<float>();
    half = std::max(half, (b[s] - a[s]).norm() / 2 + (mid[s].cast<double>() - (a[s] + b[s]) / 2).norm());
  }
  const search::KdTree tree(mid);
  // The tree compares float distances: widen the search by their rounding error.
  double scale = 1.0;
  for (const auto& q : cloud.positions) scale = std::max(scale, static_cast<double>(q.cwiseAbs().maxCoeff()));
  for (const auto& q : mid) scale = std::max(scale, static_cast<double>(q.cwiseAbs().maxCoeff()));
  const double reach = (p.clearance + half) * (1 + 1e-6) + 16 * FLT_EPSILON * scale;
  TrajectoryDistanceResult r;
  const std::size_t n = cloud.size();
  r.distances.assign(n, 0.0);
  p.parallel.for_range(n, 1024, [&](std::size_t b0, std::size_t e0) {
    std::vector<std::uint32_t> idx;
    std::vector<double> d2;
    for (std::size_t i = b0; i < e0; ++i) {
      const Eigen::Vector3d q = cloud.positions[i].cast<double>();
      tree.radius(cloud.positions[i], reach, idx, d2);
      double best = std::numeric_limits<double>::infinity();
      for (const std::uint32_t s : idx) {
        const Eigen::Vector3d ab = b[s] - a[s];
        const double L2 = ab.squaredNorm();
        const double t = L2 > 0 ? std::clamp((q - a[s]).dot(ab) / L2, 0.0, 1.0) : 0.0;
        best = std::min(best, (q - (a[s] + t * ab)).norm());
      }
      // Exact below the clearance (the nearest segment is within reach); not beyond it.
      r.distances[i] = best < p.clearance ? best : std::numeric_limits<double>::infinity();
    }
  });
  for (std::size_t i = 0; i < n; ++i)
    (std::isinf(r.distances[i]) ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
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
