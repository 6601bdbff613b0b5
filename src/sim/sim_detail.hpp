#pragma once
// Internal to src/sim: the simulator's shared pieces (independent random streams, camera poses,
// the built-in and orbit paths in paths.cpp).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <string>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/random.hpp"
#include "slampost/sim/scene.hpp"
#include "slampost/sim/simulator.hpp"

namespace slampost::sim::detail {

using V3 = Eigen::Vector3d;
using Quat = Eigen::Quaterniond;

inline constexpr double kPi = std::numbers::pi;

// Obstacles that the built-in paths go round (scene.cpp builds them, paths.cpp avoids them): a
// stack of boxes against the corridor's +y wall and a van double-parked in the street's right
// lane, both spanning x0..x1 (metres).
inline constexpr double kCorridorBoxX0 = 8.0, kCorridorBoxX1 = 9.0;
inline constexpr double kStreetVanX0 = 19.5, kStreetVanX1 = 22.5;

/// 0 before a, rising smoothly (smoothstep over `ramp`) to 1 at a + ramp, 1 up to b, falling to
/// 0 at b + ramp: the share of a sidestep done at x.
inline double sidestep(double x, double a, double b, double ramp) {
  auto smooth = [](double t) {
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    return t * t * (3 - 2 * t);
  };
  return smooth((x - a) / ramp) * (1 - smooth((x - b) / ramp));
}
/// Its slope d(sidestep)/dx.
inline double sidestep_slope(double x, double a, double b, double ramp) {
  const double h = 1e-4 * ramp;
  return (sidestep(x + h, a, b, ramp) - sidestep(x - h, a, b, ramp)) / (2 * h);
}

/// Seed of an independent stream: SplitMix64 finalizer over (seed, stream, index).
inline std::uint64_t mix(std::uint64_t x) {
  x ^= x >> 30;
  x *= 0xBF58476D1CE4E5B9ull;
  x ^= x >> 27;
  x *= 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
inline std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index = 0,
                                 std::uint64_t index2 = 0) {
  std::uint64_t h = mix(seed + 0x9E3779B97F4A7C15ull);
  h = mix(h ^ (stream * 0xD6E8FEB86659FD93ull));
  h = mix(h ^ (index + 0x632BE59BD9B4E019ull));
  return mix(h ^ (index2 * 0x9E3779B97F4A7C15ull + 1));
}
enum Stream : std::uint64_t {
  kLayout = 1,
  kPath,
  kCandidate,
  kScore,
  kMatch,
  kPoint,
  kGross,
  kDrift,
  kFrameNoise,
  kTransform,
  kReference,
  kEdge
};

struct Pose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // camera -> world
  V3 c = V3::Zero();                                // camera centre, world
};

inline Pose look_at(const V3& pos, const V3& target) {
  V3 f = (target - pos).normalized();
  V3 up(0, 0, 1);
  if (std::abs(f.dot(up)) > 0.99) up = V3(0, 1, 0);
  const V3 x = f.cross(up).normalized();
  const V3 y = f.cross(x);
  Pose p;
  p.R.col(0) = x;
  p.R.col(1) = y;
  p.R.col(2) = f;
  p.c = pos;
  return p;
}

inline Eigen::Matrix3d small_rotation(const V3& w) {
  const double a = w.norm();
  if (a < 1e-300) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

inline V3 normal3(Rng& r) {
  return {r.normal(), r.normal(), r.normal()};
}

/// The built-in path of a scene (world frame, camera -> world poses), at `rate` Hz.
/// The built-in scene's path; with `obstacles`, the corridor's and the street's go round them.
std::vector<Pose> builtin_path(SceneKind kind, double rate, double duration, std::uint64_t seed,
                               bool obstacles = false);

/// An orbit around a bounding box (axis = the smallest extent), looking at its centre, at a
/// radius of at least min_radius.
std::vector<Pose> orbit_path(const V3& lo, const V3& hi, double rate, double duration,
                             double min_radius);

/// Keyframes of the path `frames`: p.keyframes evenly spaced, else by motion (a frame past
/// p.keyframe_translation metres or p.keyframe_rotation radians from the last keyframe).
std::vector<std::size_t> keyframe_phase(const SimParams& p, const std::vector<Pose>& frames);

/// Drift: odometry random walk, T_est_f = T_est_{f-1} (T_{f-1}^-1 T_f) N_f; the estimated poses
/// of `frames` (paths.cpp).
std::vector<Pose> drift_phase(const SimParams& p, const std::vector<Pose>& frames,
                              std::uint64_t seed);

// Scan scenes (scan_scene.cpp).
/// The diagonal of the scene's bounding box.
double scene_diagonal(const Scene& s);
/// Multiplies every length of p by k (densities by 1/k^2 or 1/k, drift as a random walk) and
/// sets p.length_scale = k.
void scale_lengths(SimParams& p, double k);
/// PCA normals of k = 12 neighbours (the point included), oriented toward the origin (the
/// sensor of a single-viewpoint scan) or, when the origin lies inside the cloud's box, away from
/// the centroid. Returns "viewpoint" or "outward".
std::string estimate_cloud_normals(PointCloud& cloud, const Parallel& par);
/// The path past / through / around a scene's box [lo, hi] (mean_normal: the side a Front path
/// takes), at p.frame_rate for p.duration (0: 30 s).
std::vector<Pose> scan_path(ScanPath kind, const V3& lo, const V3& hi, const V3& mean_normal,
                            const SimParams& p);
/// Throws InputError saying why when the map has fewer than p.min_map_points inliers.
void check_map_size(const SimParams& p, const SimStats& st, double diagonal);

}  // namespace slampost::sim::detail
