// The up axis, the camera's height above the ground and the path's speed, measured
// (robot_estimate.hpp).
#include "slampost/core/robot_estimate.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <unordered_map>

namespace slampost {

namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

double angle_deg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * kDeg;
}

/// The signed world axis nearest d, and the angle to it.
void snap(UpEstimate& e) {
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (std::abs(e.direction[i]) > std::abs(e.direction[k])) k = i;
  e.axis = static_cast<UpAxis>(2 * k + (e.direction[k] < 0 ? 1 : 0));
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  a[k] = e.direction[k] < 0 ? -1 : 1;
  e.angle_deg = angle_deg(e.direction, a);
}

std::string fmt(const char* f, double v) {
  char b[96];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

/// A splitmix64 step: the fixed-seed sampler of the ground fit.
std::uint64_t next(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

struct Candidate {
  double du, dv, d;
};

/// Least squares d = a du + b dv + c over `idx`; false when singular.
bool fit(const std::vector<Candidate>& c, const std::vector<std::size_t>& idx, Eigen::Vector3d& m) {
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d y = Eigen::Vector3d::Zero();
  for (const std::size_t i : idx) {
    const Eigen::Vector3d r(c[i].du, c[i].dv, 1.0);
    A += r * r.transpose();
    y += r * c[i].d;
  }
  Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
  if (ldlt.info() != Eigen::Success || std::abs(A.determinant()) < 1e-18) return false;
  m = ldlt.solve(y);
  return m.allFinite();
}

std::vector<std::size_t> inliers_of(const std::vector<Candidate>& c, const Eigen::Vector3d& m,
                                    double tol) {
  std::vector<std::size_t> in;
  for (std::size_t i = 0; i < c.size(); ++i)
    if (std::abs(m[0] * c[i].du + m[1] * c[i].dv + m[2] - c[i].d) <= tol) in.push_back(i);
  return in;
}

/// The map points under the path: (du, dv, d) of each, against the nearest position in reach.
std::vector<Candidate> candidates(const std::vector<Eigen::Vector3f>& points,
                                  const Trajectory& path, UpAxis up, double radius) {
  const auto [u, v] = plane_axes(up);
  auto cell = [radius](double x) { return static_cast<std::int64_t>(std::floor(x / radius)); };
  auto key = [](std::int64_t a, std::int64_t b) {
    return static_cast<std::uint64_t>(a) * 0x9e3779b97f4a7c15ULL ^ static_cast<std::uint64_t>(b);
  };
  std::unordered_map<std::uint64_t, std::vector<std::size_t>> grid;
  for (std::size_t i = 0; i < path.size(); ++i)
    grid[key(cell(path.positions[i][u]), cell(path.positions[i][v]))].push_back(i);
  std::vector<Candidate> out;
  for (const Eigen::Vector3f& pf : points) {
    const Eigen::Vector3d q = pf.cast<double>();
    const std::int64_t cu = cell(q[u]), cv = cell(q[v]);
    double best = radius * radius;
    std::size_t at = path.size();
    for (std::int64_t a = cu - 1; a <= cu + 1; ++a)
      for (std::int64_t b = cv - 1; b <= cv + 1; ++b) {
        const auto it = grid.find(key(a, b));
        if (it == grid.end()) continue;
        for (const std::size_t i : it->second) {
          const Eigen::Vector3d& p = path.positions[i];
          const double d2 = (p[u] - q[u]) * (p[u] - q[u]) + (p[v] - q[v]) * (p[v] - q[v]);
          if (d2 <= best && (d2 < best || i < at)) best = d2, at = i;
        }
      }
    if (at == path.size()) continue;
    const Eigen::Vector3d& p = path.positions[at];
    const double d = height_of(p, up) - height_of(q, up);
    if (d > 0) out.push_back({q[u] - p[u], q[v] - p[v], d});
  }
  return out;
}

/// RANSAC then two least-squares refinements (estimate_camera_height).
bool ground_plane(const std::vector<Candidate>& c, Eigen::Vector3d& model, std::size_t& inliers) {
  std::vector<double> ds;
  for (const Candidate& x : c) ds.push_back(x.d);
  std::nth_element(ds.begin(), ds.begin() + static_cast<std::ptrdiff_t>(ds.size() / 2), ds.end());
  const double tol = kGroundInlierShare * ds[ds.size() / 2];
  const double max_slope = std::tan(15.0 / kDeg);
  std::uint64_t seed = 0x5eedULL;
  std::size_t best_n = 0;
  Eigen::Vector3d best(0, 0, 0);
  for (int it = 0; it < 512; ++it) {
    std::vector<std::size_t> s(3);
    for (auto& i : s) i = static_cast<std::size_t>(next(seed) % c.size());
    Eigen::Vector3d m;
    if (s[0] == s[1] || s[1] == s[2] || s[0] == s[2] || !fit(c, s, m)) continue;
    if (std::abs(m[0]) > max_slope || std::abs(m[1]) > max_slope) continue;
    const std::size_t n = inliers_of(c, m, tol).size();
    if (n > best_n || (n == best_n && n > 0 && m[2] > best[2])) best_n = n, best = m;
  }
  if (best_n < 3) {  // degenerate samples (collinear points): a level plane at the densest d
    for (const Candidate& x : c) {
      const Eigen::Vector3d m(0, 0, x.d);
      const std::size_t n = inliers_of(c, m, tol).size();
      if (n > best_n || (n == best_n && x.d > best[2])) best_n = n, best = m;
    }
  }
  for (int round = 0; round < 2; ++round) {
    const std::vector<std::size_t> in = inliers_of(c, best, tol);
    Eigen::Vector3d m;
    if (in.size() >= 3 && fit(c, in, m) && std::abs(m[0]) <= max_slope &&
        std::abs(m[1]) <= max_slope)
      best = m;
  }
  inliers = inliers_of(c, best, tol).size();
  model = best;
  return inliers >= 3;
}

}  // namespace

UpEstimate estimate_up(const Trajectory& path, const Trajectory& cameras, bool ground) {
  UpEstimate e;
  if (cameras.orientations.size() < 2 || path.size() < 2) {
    e.reason = "the trajectory has fewer than 2 poses";
    return e;
  }
  Eigen::Vector3d down = Eigen::Vector3d::Zero();
  for (const auto& q : cameras.orientations) down += q.toRotationMatrix().col(1);
  const double agreement = down.norm() / static_cast<double>(cameras.orientations.size());
  const Eigen::Vector3d cams = agreement > 0 ? Eigen::Vector3d(-down.normalized()) : down;
  if (ground && path.size() >= 3) {
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (const auto& p : path.positions) mean += p;
    mean /= static_cast<double>(path.size());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (const auto& p : path.positions) cov += (p - mean) * (p - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    const Eigen::Vector3d l = es.eigenvalues();
    if (l[1] > 0 && l[0] < kUpPlaneRatio * l[1] && agreement >= kUpMinAgreement) {
      Eigen::Vector3d n = es.eigenvectors().col(0);
      if (n.dot(cams) < 0) n = -n;
      const double off = angle_deg(n, cams);
      if (off <= kUpMaxDisagreementDeg) {
        e.direction = n.normalized();
        e.source =
            "the path's plane (" + fmt("%.1f", off) + " degrees from the cameras' image-down axes)";
      }
    }
  }
  if (e.direction.isZero() && agreement >= kUpMinAgreement) {
    // Cameras pitch (a MAV's camera looks down ahead, a car's at the road) but hardly roll on
    // average: their image-right axes lie about level, so the normal of the plane they span is
    // up, when they turn enough to span one.
    Eigen::Matrix3d xx = Eigen::Matrix3d::Zero();
    for (const auto& q : cameras.orientations) {
      const Eigen::Vector3d x = q.toRotationMatrix().col(0);
      xx += x * x.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(xx);
    const Eigen::Vector3d l = es.eigenvalues();
    if (l[1] > 0 && l[0] < kUpPlaneRatio * l[1]) {
      Eigen::Vector3d n = es.eigenvectors().col(0);
      if (n.dot(cams) < 0) n = -n;
      const double off = angle_deg(n, cams);
      if (off <= kUpMaxDisagreementDeg) {
        e.direction = n.normalized();
        e.source = "the plane of the cameras' image-right axes (" + fmt("%.1f", off) +
                   " degrees from their image-down axes)";
      }
    }
  }
  if (e.direction.isZero()) {
    if (agreement < kUpMinAgreement) {
      e.reason = "the cameras' image-down axes disagree (their mean is " + fmt("%.2f", agreement) +
                 " long, under " + fmt("%.2f", kUpMinAgreement) + ")";
      return e;
    }
    e.direction = cams;
    e.source = "the cameras' image-down axes";
  }
  snap(e);
  if (e.angle_deg > kUpMaxAxisDeg) {
    e.reason = "the measured up is " + fmt("%.1f", e.angle_deg) +
               " degrees from the nearest axis " + std::string(to_string(e.axis)) + " (at most " +
               fmt("%.0f", kUpMaxAxisDeg) + ")";
    return e;
  }
  e.found = true;
  return e;
}

CameraHeightEstimate estimate_camera_height(const std::vector<Eigen::Vector3f>& points,
                                            const Trajectory& path, UpAxis up, double radius) {
  CameraHeightEstimate e;
  e.radius = radius;
  if (path.empty() || !(radius > 0) || !std::isfinite(radius)) {
    e.reason = "no path or no search radius";
    return e;
  }
  std::vector<Candidate> c;
  for (int widen = 0; widen <= 3; ++widen) {
    c = candidates(points, path, up, e.radius);
    if (c.size() >= kGroundMinPoints) break;
    if (widen < 3) e.radius *= 2;
  }
  e.candidates = c.size();
  if (c.size() < kGroundMinPoints) {
    e.reason = std::to_string(c.size()) + " map points lie below the path within " +
               fmt("%.3g", e.radius) + " of it (at least " + std::to_string(kGroundMinPoints) +
               " are needed)";
    return e;
  }
  Eigen::Vector3d m;
  if (!ground_plane(c, m, e.inliers) || !(m[2] > 0)) {
    e.reason = "no ground plane fits the map points under the path";
    return e;
  }
  e.camera_height = m[2];
  e.found = true;
  return e;
}

double median_speed(const Trajectory& path) {
  if (path.stamps.size() != path.size()) return -1;
  std::vector<double> s;
  for (std::size_t i = 1; i < path.size(); ++i) {
    const double dt = path.stamps[i] - path.stamps[i - 1];
    if (dt > 0) s.push_back((path.positions[i] - path.positions[i - 1]).norm() / dt);
  }
  if (s.empty()) return -1;
  std::nth_element(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(s.size() / 2), s.end());
  return s[s.size() / 2];
}

}  // namespace slampost
