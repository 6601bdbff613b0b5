// Scan scenes: lengths scaled to the scene, normals of a scanned cloud, the paths past and
// through a scene file, and the too-few-points check (docs/SIMULATOR.md, "Scan scenes").
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>

#include "sim_detail.hpp"
#include "slampost/core/error.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/sim/simulator.hpp"

namespace slampost::sim {

using namespace detail;

std::string_view to_string(ScanPath p) {
  switch (p) {
    case ScanPath::Ring:
      return "ring";
    case ScanPath::Front:
      return "front";
    case ScanPath::Flythrough:
      return "flythrough";
  }
  return "?";
}

ScanPath scan_path_from_string(std::string_view s) {
  if (s == "ring") return ScanPath::Ring;
  if (s == "front") return ScanPath::Front;
  if (s == "flythrough") return ScanPath::Flythrough;
  throw ParameterError("unknown path '" + std::string(s) +
                       "' (allowed: ring, front, flythrough, or a TUM trajectory file)");
}

namespace detail {

double scene_diagonal(const Scene& s) {
  const BoundingBox bb = bounding_box(s.is_cloud() ? s.cloud : s.mesh.vertices);
  return (bb.max - bb.min).cast<double>().norm();
}

void scale_lengths(SimParams& p, double k) {
  p.length_scale = k;
  p.min_depth *= k;
  p.max_depth *= k;
  p.keyframe_translation *= k;
  p.baseline *= k;
  p.reference_spacing *= k;
  p.translation_range *= k;
  p.frame_noise *= k;            // its rotational part is divided by length_scale again (radians)
  p.candidate_density /= k * k;  // per m^2
  p.edge_density /= k;           // per m
  // A random walk per sqrt(path length): the translation grows with k, the rotation does not.
  p.drift_translation *= std::sqrt(k);
  p.drift_rotation /= std::sqrt(k);
}

std::string estimate_cloud_normals(PointCloud& cloud, const Parallel& par) {
  const std::size_t n = cloud.size();
  cloud.normals.assign(n, Eigen::Vector3f::Zero());
  if (n < 3) return "outward";
  const search::KdTree tree(cloud);
  const std::size_t k = std::min<std::size_t>(12, n);
  const search::KnnResult nn = search::knn_self(tree, k, {false, par});
  const BoundingBox bb = bounding_box(cloud);
  const Eigen::Vector3f lo = bb.min, hi = bb.max;
  const bool origin_inside = (lo.array() < 0).all() && (hi.array() > 0).all();
  V3 centroid = V3::Zero();
  for (const auto& q : cloud.positions) centroid += q.cast<double>();
  centroid /= static_cast<double>(n);
  par.for_range(n, 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const auto row = nn.row_indices(i);
      V3 mean = V3::Zero();
      for (auto j : row) mean += cloud.positions[j].cast<double>();
      mean /= static_cast<double>(row.size());
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (auto j : row) {
        const V3 d = cloud.positions[j].cast<double>() - mean;
        cov += d * d.transpose();
      }
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
      V3 nrm = es.eigenvectors().col(0);
      const V3 p = cloud.positions[i].cast<double>();
      // Toward the sensor at the file's origin (a scan from one viewpoint), or away from the
      // centroid when the origin lies inside the cloud's box (an object or a merged scan).
      const V3 out = origin_inside ? V3(p - centroid) : V3(-p);
      if (nrm.dot(out) < 0) nrm = -nrm;
      cloud.normals[i] = nrm.cast<float>();
    }
  });
  return origin_inside ? "outward" : "viewpoint";
}

namespace {

/// A camera -> world rotation looking along f with `up` as the image's up direction.
Pose facing(const V3& pos, const V3& f_in, const V3& up_in) {
  const V3 f = f_in.normalized();
  V3 up = up_in - up_in.dot(f) * f;
  if (up.norm() < 1e-9) up = f.unitOrthogonal();
  up.normalize();
  const V3 x = f.cross(up).normalized();
  Pose q;
  q.R.col(0) = x;
  q.R.col(1) = f.cross(x);
  q.R.col(2) = f;
  q.c = pos;
  return q;
}

V3 unit(int axis) {
  V3 u = V3::Zero();
  u[axis] = 1;
  return u;
}

}  // namespace

std::vector<Pose> scan_path(ScanPath kind, const V3& lo, const V3& hi, const V3& mean_normal,
                            const SimParams& p) {
  if (kind == ScanPath::Ring)
    return orbit_path(lo, hi, p.frame_rate, p.duration, 0.5 * p.length_scale);
  const V3 c = (lo + hi) / 2, e = hi - lo;
  int ax[3] = {0, 1, 2};  // by extent, smallest first
  std::sort(ax, ax + 3, [&](int a, int b) { return e[a] < e[b] || (e[a] == e[b] && a < b); });
  const double T = p.duration > 0 ? p.duration : 30.0;
  const auto n = static_cast<std::size_t>(std::floor(T * p.frame_rate)) + 1;
  std::vector<Pose> out;
  out.reserve(n);
  const double tan_v = 0.5 * p.camera.height / p.camera.fy;
  for (std::size_t i = 0; i < n; ++i) {
    const double s = n > 1 ? static_cast<double>(i) / static_cast<double>(n - 1) : 0.5;
    if (kind == ScanPath::Front) {
      // ax[0]: the face's normal axis; ax[2]: the walk; ax[1]: the face's height.
      const double side = mean_normal[ax[0]] < -0.05 ? -1.0 : 1.0;
      const double d = std::max(0.55 * e[ax[1]] / tan_v, 2.0 * p.min_depth);
      const V3 nrm = side * unit(ax[0]), walk = unit(ax[2]), up = unit(ax[1]);
      const V3 pos = c + nrm * (0.5 * e[ax[0]] + d) + walk * ((s - 0.5) * 0.9 * e[ax[2]]) +
                     up * (0.05 * e[ax[1]] * std::sin(2 * kPi * 1.3 * s));
      const double yaw = 0.25 * std::sin(2 * kPi * 1.5 * s);
      out.push_back(facing(pos, -nrm * std::cos(yaw) + walk * std::sin(yaw), up));
    } else {
      // Along the longest extent through the middle, looking ahead and to both sides.
      const V3 along = unit(ax[2]), up = unit(ax[0]), across = unit(ax[1]);
      const V3 pos = c + along * ((s - 0.5) * 0.8 * e[ax[2]]) +
                     across * (0.1 * e[ax[1]] * std::sin(2 * kPi * s)) +
                     up * (0.05 * e[ax[0]] * std::sin(2 * kPi * 2.1 * s));
      const double yaw = 1.1 * std::sin(2 * kPi * 2.0 * s);
      out.push_back(facing(pos, along * std::cos(yaw) + across * std::sin(yaw), up));
    }
  }
  return out;
}

void check_map_size(const SimParams& p, const SimStats& st, double diagonal) {
  const std::size_t inliers = st.points - st.outliers;
  if (p.min_map_points == 0 || inliers >= p.min_map_points) return;
  char buf[768];
  std::string why;
  if (st.in_view == 0) {
    std::snprintf(buf, sizeof buf,
                  "no candidate lies inside any keyframe's image within the depth range [%.4g, "
                  "%.4g] m (the scene's diagonal is %.4g m%s)",
                  p.min_depth, p.max_depth, diagonal,
                  p.scene_file.empty() || p.scale_to_scene
                      ? ""
                      : "; its lengths are not scaled to it: drop --no-scene-scaling");
    why = buf;
  } else if (st.detections == 0) {
    why = "no visible surface: every candidate in view is occluded or faces away from the cameras";
  } else {
    std::snprintf(buf, sizeof buf,
                  "too few features: %zu of %zu candidates were observed by >= %d keyframes and "
                  "%zu of those triangulated (more keyframes, features or texture help)",
                  st.observed, st.candidates, p.min_observations, st.triangulated);
    why = buf;
  }
  std::snprintf(buf, sizeof buf,
                "the simulated map has %zu inlier points (< %zu, min_map_points): ", inliers,
                p.min_map_points);
  throw InputError(std::string(buf) + why);
}

}  // namespace detail

}  // namespace slampost::sim
