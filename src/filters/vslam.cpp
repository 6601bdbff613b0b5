#include "slampost/filters/vslam.hpp"

#include <algorithm>
#include <array>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::filters {
namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void check_distance(double d, const char* what) {
  if (!std::isfinite(d) || d < 0)
    throw ParameterError(std::string(what) + " must be a finite number >= 0");
}

}  // namespace

FilterResult observation_filter(const PointCloud& cloud, const ObservationParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  if (!std::isfinite(p.min_observations))
    throw ParameterError("observation filter: the minimum must be finite");
  const Attribute* a = cloud.find_attribute(p.attribute);
  if (!a)
    throw InputError("observation filter: the cloud has no '" + p.attribute +
                     "' attribute (a per-point observation count)");
  const auto t0 = std::chrono::steady_clock::now();
  FilterResult r;
  for (std::size_t i = 0; i < cloud.size(); ++i)
    (a->values[i] >= p.min_observations ? r.kept : r.removed)
        .push_back(static_cast<std::uint32_t>(i));
  r.seconds = since(t0);
  return r;
}

TrajectoryDistanceResult trajectory_distance_filter(const PointCloud& cloud, const Trajectory& traj,
                                                    const TrajectoryDistanceParams& p) {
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
  for (std::size_t i = 0; i < n; ++i)
    (r.distances[i] <= p.max_distance ? r.kept : r.removed)
        .push_back(static_cast<std::uint32_t>(i));
  r.seconds = since(t0);
  return r;
}

namespace {

/// Plain distance from q to the segment a -> b.
double segment_distance(const Eigen::Vector3d& q, const Eigen::Vector3d& a,
                        const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double L2 = ab.squaredNorm();
  const double t = L2 > 0 ? std::clamp((q - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
  return (q - (a + t * ab)).norm();
}

/// The smallest ground-plane distance from q to s(t) = a + t (b - a), t in [0, 1], over the t
/// where q's height above s(t)'s ground is within (min_height, max_height); +inf when there is
/// none. The height condition is linear in t, the squared distance quadratic.
double body_distance(const Eigen::Vector3d& q, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                     const GroundBody& g) {
  const double hq = height_of(q, g.up), ha = height_of(a, g.up) - g.camera_height,
               hb = height_of(b, g.up) - g.camera_height;
  // rel(t) = hq - (ha + t (hb - ha)) must lie in (min, max).
  double t0 = 0.0, t1 = 1.0;
  const double r0 = hq - ha, slope = -(hb - ha);
  if (slope == 0.0) {
    if (!(r0 > g.min_height && r0 < g.max_height)) return std::numeric_limits<double>::infinity();
  } else {
    double lo = (g.min_height - r0) / slope, hi = (g.max_height - r0) / slope;
    if (lo > hi) std::swap(lo, hi);
    t0 = std::max(t0, lo);
    t1 = std::min(t1, hi);
    if (!(t0 < t1)) return std::numeric_limits<double>::infinity();
  }
  const auto [u, v] = plane_axes(g.up);
  const Eigen::Vector2d qa(q[u] - a[u], q[v] - a[v]), ab(b[u] - a[u], b[v] - a[v]);
  const double L2 = ab.squaredNorm();
  const double t = std::clamp(L2 > 0 ? qa.dot(ab) / L2 : t0, t0, t1);
  return (qa - t * ab).norm();
}

/// The t in [t0, t1] where lo <= h0 + slope t <= hi, narrowed in place; false when none.
bool narrow(double lo, double hi, double h0, double slope, double& t0, double& t1) {
  if (slope == 0.0) return h0 >= lo && h0 <= hi && t0 <= t1;
  double a = (lo - h0) / slope, b = (hi - h0) / slope;
  if (a > b) std::swap(a, b);
  t0 = std::max(t0, a);
  t1 = std::min(t1, b);
  return t0 <= t1;
}

/// The smallest squared plain distance from s(t) = a + t d, t in [t0, t1], to the box [lo, hi]
/// over the axes `ax` (n of them). It is convex and piecewise quadratic in t, with pieces
/// between the t where s(t) crosses a face's plane: each piece's minimum is found exactly.
double box_path_distance2(const Eigen::Vector3d& a, const Eigen::Vector3d& d,
                          const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const int* ax,
                          int n, double t0, double t1) {
  std::array<double, 8> ts{};
  int m = 0;
  ts[m++] = t0;
  ts[m++] = t1;
  for (int i = 0; i < n; ++i) {
    const int k = ax[i];
    if (d[k] == 0.0) continue;
    for (const double f : {lo[k], hi[k]}) {
      const double t = (f - a[k]) / d[k];
      if (t > t0 && t < t1) ts[m++] = t;
    }
  }
  for (int i = 1; i < m; ++i)  // insertion sort: at most 8
    for (int j = i; j > 0 && ts[j] < ts[j - 1]; --j) std::swap(ts[j], ts[j - 1]);
  const auto dist2 = [&](double t) {
    double s2 = 0.0;
    for (int i = 0; i < n; ++i) {
      const int k = ax[i];
      const double x = a[k] + t * d[k];
      const double g = std::max({0.0, lo[k] - x, x - hi[k]});
      s2 += g * g;
    }
    return s2;
  };
  double best = std::min(dist2(t0), dist2(t1));
  for (int j = 0; j + 1 < m; ++j) {
    const double s0 = ts[j], s1 = ts[j + 1];
    if (!(s1 > s0)) continue;
    const double mid = (s0 + s1) / 2;
    // On this piece each axis's gap is 0 or linear, c + e t.
    double num = 0.0, den = 0.0;
    for (int i = 0; i < n; ++i) {
      const int k = ax[i];
      const double x = a[k] + mid * d[k];
      if (x < lo[k]) {
        num += (lo[k] - a[k]) * -d[k];
        den += d[k] * d[k];
      } else if (x > hi[k]) {
        num += (a[k] - hi[k]) * d[k];
        den += d[k] * d[k];
      }
    }
    if (den > 0.0) best = std::min(best, dist2(std::clamp(-num / den, s0, s1)));
  }
  return best;
}

/// The cell-size form of segment_distance and body_distance (TrajectoryClearanceParams::
/// cell_size): the distance from the path segment a -> b to the cell [lo, hi] holding a point.
double cell_distance(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& a,
                     const Eigen::Vector3d& b, const std::optional<GroundBody>& ground,
                     double slack) {
  const Eigen::Vector3d d = b - a;
  double t0 = 0.0, t1 = 1.0;
  if (!ground) {
    static const int kAll[3] = {0, 1, 2};
    return std::sqrt(box_path_distance2(a, d, lo, hi, kAll, 3, t0, t1));
  }
  const GroundBody& g = *ground;
  const int k = up_index(g.up);
  // The cell's height range; heights run against the axis when up is negative.
  const double s = up_sign(g.up);
  const double bottom = std::min(s * lo[k], s * hi[k]), top = std::max(s * lo[k], s * hi[k]);
  // ground(t) = ga + t (gb - ga); the cell touches the body where
  // top > ground(t) + min_height and bottom <= ground(t) + max_height (each widened by `slack`).
  const double ga = height_of(a, g.up) - g.camera_height;
  const double slope = height_of(b, g.up) - g.camera_height - ga;
  if (!narrow(bottom - g.max_height - slack, top - g.min_height + slack, ga, slope, t0, t1))
    return std::numeric_limits<double>::infinity();
  const auto [u, v] = plane_axes(g.up);
  const int axes[2] = {u, v};
  return std::sqrt(box_path_distance2(a, d, lo, hi, axes, 2, t0, t1));
}

}  // namespace

TrajectoryDistanceResult trajectory_clearance_filter(const PointCloud& cloud,
                                                     const Trajectory& traj,
                                                     const TrajectoryClearanceParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  check_distance(p.clearance, "trajectory clearance filter: clearance");
  if (!(p.max_gap > 0))
    throw ParameterError(
        "trajectory clearance filter: max_gap must be > 0 seconds (infinite: none)");
  if (!std::isfinite(p.cell_size) || p.cell_size < 0)
    throw ParameterError(
        "trajectory clearance filter: the cell size must be a finite number >= 0 (0: none)");
  if (traj.empty()) throw InputError("trajectory clearance filter: the trajectory has no poses");
  const auto t0 = std::chrono::steady_clock::now();
  // Segments a -> b of the path (one degenerate segment for a single pose), indexed by their
  // midpoints: |p - segment| >= |p - mid| - half_length, so a radius search of
  // clearance + the longest half length around p finds every segment that can be closer.
  // A gap in the record (max_gap) becomes its two end poses, as degenerate segments.
  std::vector<Eigen::Vector3d> a, b;
  const std::size_t last = traj.size() - 1;
  for (std::size_t s = 0; s < std::max<std::size_t>(last, 1); ++s) {
    const std::size_t t = std::min(s + 1, last);
    if (traj.has_stamps() && traj.stamps[t] - traj.stamps[s] > p.max_gap) {
      for (const std::size_t k : {s, t}) {
        a.push_back(traj.positions[k]);
        b.push_back(traj.positions[k]);
      }
      continue;
    }
    a.push_back(traj.positions[s]);
    b.push_back(traj.positions[t]);
  }
  const std::size_t m = a.size();
  std::vector<Eigen::Vector3f> mid(m);
  double half = 0.0;
  for (std::size_t s = 0; s < m; ++s) {
    mid[s] = ((a[s] + b[s]) / 2).cast<float>();
    half = std::max(half,
                    (b[s] - a[s]).norm() / 2 + (mid[s].cast<double>() - (a[s] + b[s]) / 2).norm());
  }
  const search::KdTree tree(mid);
  // The tree compares float distances: widen the search by their rounding error.
  double scale = 1.0;
  for (const auto& q : cloud.positions)
    scale = std::max(scale, static_cast<double>(q.cwiseAbs().maxCoeff()));
  for (const auto& q : mid) scale = std::max(scale, static_cast<double>(q.cwiseAbs().maxCoeff()));
  // A ground body reaches down from the camera: its farthest point is sqrt(C^2 + drop^2) away.
  double extent = p.clearance;
  if (p.ground) {
    const GroundBody& g = *p.ground;
    if (!std::isfinite(g.camera_height) || !std::isfinite(g.min_height) ||
        !std::isfinite(g.max_height) || !(g.min_height < g.max_height))
      throw ParameterError(
          "trajectory clearance filter: the ground body needs a finite camera height and "
          "heights min < max");
    const double drop = std::max(std::abs(g.camera_height - g.min_height),
                                 std::abs(g.camera_height - g.max_height));
    extent = std::hypot(p.clearance, drop + p.cell_size);
  }
  // A point's cell reaches at most a cell diagonal from it.
  const double c = p.cell_size;
  extent += std::sqrt(3.0) * c;
  const double reach = (extent + half) * (1 + 1e-6) + 16 * FLT_EPSILON * scale;
  // Against rounding: liboctomap's cubes come from the key's centre, these from its corner.
  const double slack = 1e-9 * scale + 1e-6 * c;
  const double inv = c > 0 ? 1.0 / c : 0.0;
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
      if (c > 0) {
        // liboctomap's key: floor(resolution_factor * coordinate), the same double product.
        Eigen::Vector3d lo, hi;
        for (int k = 0; k < 3; ++k) {
          const double key = std::floor(inv * q[k]);
          lo[k] = key * c;
          hi[k] = (key + 1) * c;
        }
        for (const std::uint32_t s : idx)
          best = std::min(best, cell_distance(lo, hi, a[s], b[s], p.ground, slack));
        // Closed, as cube_touches_body, and widened by the slack.
        r.distances[i] =
            best <= p.clearance + slack ? best : std::numeric_limits<double>::infinity();
        continue;
      }
      for (const std::uint32_t s : idx)
        best = std::min(best, p.ground ? body_distance(q, a[s], b[s], *p.ground)
                                       : segment_distance(q, a[s], b[s]));
      // Exact below the clearance (the nearest segment is within reach); not beyond it.
      r.distances[i] = best < p.clearance ? best : std::numeric_limits<double>::infinity();
    }
  });
  for (std::size_t i = 0; i < n; ++i)
    (std::isinf(r.distances[i]) ? r.kept : r.removed).push_back(static_cast<std::uint32_t>(i));
  r.seconds = since(t0);
  return r;
}

TrajectoryDistanceResult viewing_distance_filter(const PointCloud& cloud, const Trajectory& kf,
                                                 const ViewingDistanceParams& p) {
  cloud.validate();  // attributes as long as the positions (InputError otherwise)
  check_distance(p.max_distance, "viewing distance filter: max distance");
  const Attribute* a = cloud.find_attribute(p.attribute);
  if (!a)
    throw InputError("viewing distance filter: the cloud has no '" + p.attribute +
                     "' attribute (index of the observing keyframe)");
  const auto t0 = std::chrono::steady_clock::now();
  TrajectoryDistanceResult r;
  r.distances.resize(cloud.size());
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const double k = a->values[i];
    if (!(k >= 0) || k >= static_cast<double>(kf.size()) || k != std::floor(k))
      throw InputError("viewing distance filter: point " + std::to_string(i) + " has " +
                       p.attribute + " = " + std::to_string(k) +
                       ", expected a keyframe index in 0.." +
                       std::to_string(kf.size() == 0 ? 0 : kf.size() - 1));
    r.distances[i] =
        (cloud.positions[i].cast<double>() - kf.positions[static_cast<std::size_t>(k)]).norm();
    (r.distances[i] <= p.max_distance ? r.kept : r.removed)
        .push_back(static_cast<std::uint32_t>(i));
  }
  r.seconds = since(t0);
  return r;
}

}  // namespace slampost::filters
