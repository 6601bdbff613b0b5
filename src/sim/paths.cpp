// The simulator's camera paths: the built-in scenes' paths, an orbit of a loaded scene, the
// keyframes of a path and its drifted estimate.
#include <algorithm>
#include <cmath>

#include "sim_detail.hpp"

namespace slampost::sim::detail {

std::vector<Pose> builtin_path(SceneKind kind, double rate, double duration, std::uint64_t seed,
                               bool obstacles) {
  Rng rng(seed);
  const double ph1 = 2 * kPi * rng.uniform(), ph2 = 2 * kPi * rng.uniform();
  const double ph3 = 2 * kPi * rng.uniform();
  double T = duration;
  if (T <= 0) {
    switch (kind) {
      case SceneKind::Office:
        T = 99.0;
        break;  // fr2_desk: 99 s
      case SceneKind::Corridor:
        T = 10.0;
        break;  // 10 m at 1 m/s
      case SceneKind::Street:
        T = 2.5;
        break;  // 10 m at 4 m/s
      case SceneKind::Lab:
        T = 60.0;
        break;
    }
  }
  const auto n = static_cast<std::size_t>(std::floor(T * rate)) + 1;
  std::vector<Pose> out;
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate, s = t / T;  // s in [0, 1]
    V3 pos, target;
    switch (kind) {
      case SceneKind::Office: {  // around the desk block, 1.15 turns
        const double th = ph1 + 2 * kPi * 1.15 * s;
        const double r = 1.55 + 0.15 * std::sin(3 * th + ph2);
        pos = {3.0 + r * std::cos(th), 2.5 + r * std::sin(th),
               1.35 + 0.12 * std::sin(2.3 * th + ph3)};
        target = {3.0 + 0.3 * std::sin(1.7 * th + ph2), 2.5 + 0.3 * std::cos(1.3 * th + ph3), 0.75};
        break;
      }
      case SceneKind::Corridor: {  // walking down the corridor, looking around a little
        // The walker steps to y 0.6 round the boxes (x 8-9, y >= 1.2), swaying less there.
        const double x = 3.0 + 10.0 * s, a = kCorridorBoxX0 - 2.2, b = kCorridorBoxX1 + 0.6;
        const double w = obstacles ? sidestep(x, a, b, 1.6) : 0.0;
        pos = {x, 1.2 - 0.6 * w + 0.15 * (1 - 0.7 * w) * std::sin(2 * kPi * t / 7.0 + ph1),
               1.5 + 0.03 * std::sin(2 * kPi * t / 1.1 + ph2)};
        const double yaw = (obstacles ? std::atan(-0.6 * sidestep_slope(x, a, b, 1.6)) : 0.0) +
                           0.35 * std::sin(2 * kPi * t / 5.0 + ph3);
        target = pos + V3(std::cos(yaw), std::sin(yaw), -0.05);
        break;
      }
      case SceneKind::Street: {  // a car in the middle of the right lane
        // The lane between the centre line (y = 0) and the parked cars (y < -2.0): the roof
        // camera on the car's centre line keeps the car's half-width (~0.9 m) from them.
        // It overtakes the van double-parked at x 19.5-22.5 (y -1.9..-0.8), out to y 0.5.
        const double x = 15.0 + 10.0 * s, a = kStreetVanX0 - 4.0, b = kStreetVanX1 + 0.5;
        const double w = obstacles ? sidestep(x, a, b, 3.5) : 0.0;
        const double turn = obstacles ? std::atan(1.5 * sidestep_slope(x, a, b, 3.5)) : 0.0;
        pos = {x, -1.0 + 1.5 * w + 0.05 * std::sin(2 * kPi * s + ph1), 1.6};
        const double yaw = turn + 0.03 * std::sin(2 * kPi * s + ph2);
        target = pos + V3(std::cos(yaw), std::sin(yaw), -0.02);
        break;
      }
      case SceneKind::Lab: {  // a quadrotor figure of eight, yawing slowly
        const double th = ph1 + 2 * kPi * t / 30.0;
        pos = {3.5 + 1.8 * std::sin(th), 3.0 + 1.2 * std::sin(th) * std::cos(th),
               1.1 + 0.35 * std::sin(0.7 * th + ph2)};
        const double yaw = th * 0.5 + 0.6 * std::sin(1.3 * th + ph3);
        target = V3(3.5, 3.0, 0.7) + 4.0 * V3(std::cos(yaw), std::sin(yaw), 0.0);
        break;
      }
    }
    out.push_back(look_at(pos, target));
  }
  return out;
}

std::vector<Pose> orbit_path(const V3& lo, const V3& hi, double rate, double duration,
                             double min_radius) {
  const V3 c = (lo + hi) / 2, e = hi - lo;
  int ax = 0;
  for (int k = 1; k < 3; ++k)
    if (e[k] < e[ax]) ax = k;
  const int a1 = (ax + 1) % 3, a2 = (ax + 2) % 3;
  const double r = std::max(min_radius, 0.75 * std::hypot(e[a1], e[a2]));
  const double T = duration > 0 ? duration : 30.0;
  const auto n = static_cast<std::size_t>(std::floor(T * rate)) + 1;
  std::vector<Pose> out;
  for (std::size_t i = 0; i < n; ++i) {
    const double th = 2 * kPi * static_cast<double>(i) / static_cast<double>(n);
    V3 p = c;
    p[a1] += r * std::cos(th);
    p[a2] += r * std::sin(th);
    p[ax] += 0.5 * e[ax] + 0.1 * r;
    Pose q = look_at(p, c);
    if (ax != 2) {  // look_at assumes z up; rebuild with the orbit axis as up
      const V3 f = (c - p).normalized();
      V3 up = V3::Zero();
      up[ax] = 1;
      const V3 x = f.cross(up).normalized();
      q.R.col(0) = x;
      q.R.col(1) = f.cross(x);
      q.R.col(2) = f;
    }
    out.push_back(q);
  }
  return out;
}

std::vector<std::size_t> keyframe_phase(const SimParams& p, const std::vector<Pose>& frames) {
  const std::size_t F = frames.size();
  std::vector<std::size_t> kfi;
  if (p.keyframes > 0) {
    const std::size_t n = std::min(p.keyframes, F);
    for (std::size_t i = 0; i < n; ++i)
      kfi.push_back(n == 1 ? 0 : (i * (F - 1) + (n - 1) / 2) / (n - 1));
    return kfi;
  }
  kfi.push_back(0);
  for (std::size_t f = 1; f < F; ++f) {
    const Pose& a = frames[kfi.back()];
    const Pose& b = frames[f];
    const double ang = Eigen::AngleAxisd(a.R.transpose() * b.R).angle();
    if ((b.c - a.c).norm() > p.keyframe_translation || ang > p.keyframe_rotation) kfi.push_back(f);
  }
  return kfi;
}

std::vector<Pose> drift_phase(const SimParams& p, const std::vector<Pose>& frames,
                              std::uint64_t seed) {
  const std::size_t F = frames.size();
  std::vector<Pose> est(F);
  est[0] = frames[0];
  for (std::size_t f = 1; f < F; ++f) {
    const Pose& a = frames[f - 1];
    const Pose& b = frames[f];
    const Eigen::Matrix3d dR = a.R.transpose() * b.R;
    const V3 dt = a.R.transpose() * (b.c - a.c);
    const double step = (b.c - a.c).norm() + 0.1 * p.length_scale * Eigen::AngleAxisd(dR).angle();
    Rng r(stream_seed(seed, kDrift, f));
    const V3 nt = normal3(r) * (p.drift_translation * std::sqrt(step));
    const V3 nr = normal3(r) * (p.drift_rotation * std::sqrt(step));
    const Eigen::Matrix3d Rn = dR * small_rotation(nr);
    const V3 tn = dt + nt;
    est[f].R = est[f - 1].R * Rn;
    est[f].c = est[f - 1].R * tn + est[f - 1].c;
  }
  return est;
}

}  // namespace slampost::sim::detail
