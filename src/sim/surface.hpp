#pragma once
// Internal to src/sim: the scene's surface as the simulator sees it: candidate corners, dense
// reference samples, and the visibility test (ray casting for meshes, a z-buffer of splats for
// clouds). Implemented in surface.cpp; the reference phase in reference.cpp.
#include <algorithm>
#include <cstdint>
#include <optional>
#include <vector>

#include "sim_detail.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/sim/raycast.hpp"
#include "slampost/sim/simulator.hpp"

namespace slampost::sim::detail {

struct Candidate {
  V3 p;
  float weight;
  std::int64_t tri;
  V3 n = V3::Zero();  ///< a cloud scene's normal (back-facing views are culled); mesh: zero
};

struct Projection {
  bool ok = false;
  double u = 0, v = 0, z = 0;
};

inline Projection project(const Camera& cam, const Pose& pose, const V3& p, double zmin,
                          double zmax) {
  const V3 pc = pose.R.transpose() * (p - pose.c);
  Projection r;
  if (!(pc.z() >= zmin && pc.z() <= zmax)) return r;
  r.u = cam.fx * pc.x() / pc.z() + cam.cx;
  r.v = cam.fy * pc.y() / pc.z() + cam.cy;
  r.z = pc.z();
  r.ok = r.u >= 0 && r.u < cam.width && r.v >= 0 && r.v < cam.height;
  return r;
}

/// Z-buffer of a dense cloud seen from one keyframe (cells of kZCell x kZCell pixels).
constexpr int kZCell = 4;
struct ZBuffer {
  int w = 0, h = 0;
  std::vector<float> z;
  double splat = 0;  ///< world radius of a splat
  double floor = 0;  ///< smallest depth tolerance (3 cm times the length scale)
  bool visible(const Projection& pr) const {
    const int i = static_cast<int>(pr.u) / kZCell, j = static_cast<int>(pr.v) / kZCell;
    const double tol = std::max(floor, 0.02 * pr.z) + 2 * splat;
    return pr.z <= z[static_cast<std::size_t>(j) * w + i] + tol;
  }
};

/// Whether a point is seen from a keyframe: ray casting against a mesh scene, a z-buffer of
/// splats (one per keyframe) for a cloud scene.
struct Visibility {
  bool cloud = false;
  RayCaster caster;
  std::vector<ZBuffer> zb;
  const std::vector<Pose>* kp = nullptr;
  double length_scale = 1.0;
  /// n: the point's normal (cloud scenes; a view from behind it is culled), or zero.
  bool operator()(std::size_t k, const V3& q, const V3& n, const Projection& pr) const {
    if (cloud) return n.dot((*kp)[k].c - q) > 0 && zb[k].visible(pr);
    const V3 d = q - (*kp)[k].c;
    const double dist = d.norm();
    const double eps = std::max(2e-3 * length_scale, 1e-4 * dist);
    return !caster.occluded((*kp)[k].c, d / dist, 1e-9, dist - eps);
  }
};

inline V3 vtx(const TriangleMesh& m, std::uint32_t i) {
  return m.vertices.positions[i].cast<double>();
}

/// Dense area-uniform samples of the mesh, `spacing` apart on average; per-triangle streams.
std::vector<V3> dense_samples(const TriangleMesh& m, double spacing, std::uint64_t seed,
                              std::vector<std::uint32_t>* tri_of, const Parallel& par);

/// The surface of a cloud scene between its points: point i's cell is the part of its tangent
/// plane where i is the nearest scan point (a Voronoi cell on the surface), inside the convex
/// hull of i and its 32 nearest other points projected on that plane, and at most 3 spacings
/// (the scan's median spacing) from i. The cells leave no gap between neighbouring points, as
/// discs of a fixed radius do where the scan is sparse. The hull keeps them inside a convex
/// border (a point there has neighbours on one side only); a concave notch or a hole narrower
/// than the hull, and less than 6 spacings across, is closed. A stray point's cell reaches 3
/// spacings at most.
/// Measured on 400 random points: a sphere is covered whole; a square is covered inside its
/// points' hull but for 2.4 % along the border, and nowhere outside it (16 neighbours left 2.4 %
/// of the sphere uncovered, 10 neighbours 14 %). On the bunny scan 0.1 % of the reference lay
/// farther than 3 spacings from every scan point before the cap.
class ScanCells {
 public:
  ScanCells(const PointCloud& cloud, double spacing, const Parallel& par);
  /// The radius of point i's draws: its farthest hull corner, at most 3 spacings (spacing / 2
  /// without a hull).
  double reach(std::size_t i) const { return reach_[i]; }
  /// False for an exact duplicate of a point with a smaller index, a point whose neighbours span
  /// no area (a line of points), and a point with a zero or non-finite normal.
  bool has_cell(std::size_t i) const { return !hull_[i].empty(); }
  /// One uniform draw on point i's tangent disc of radius reach(i); true (and x set) when it lies
  /// in i's cell (ties of the nearest point go to the smaller index, as in search::KdTree).
  bool draw(std::size_t i, Rng& r, V3& x) const;

 private:
  static constexpr std::size_t kHull = 32;  ///< neighbours whose hull bounds a cell
  const PointCloud& cloud_;
  search::KdTree tree_;
  std::vector<double> reach_;
  std::vector<V3> e1_, e2_;
  std::vector<std::vector<Eigen::Vector2d>> hull_;  ///< counter-clockwise, in (e1, e2)
};

/// A cloud scene's cells, built on first use: the candidates and the reference share them.
using LazyScanCells = std::optional<ScanCells>;
inline const ScanCells& scan_cells(LazyScanCells& cells, const PointCloud& cloud, double spacing,
                                   const Parallel& par) {
  if (!cells) cells.emplace(cloud, spacing, par);
  return *cells;
}

/// Candidate corners of the scene (mesh corners and edges, or the points of a cloud scene and
/// their cells); sets the density used in stats and the cloud's median spacing.
std::vector<Candidate> candidate_phase(const Scene& S, const SimParams& p, std::uint64_t seed,
                                       const Parallel& par, SimStats& stats, double& cloud_spacing,
                                       LazyScanCells& cells);

/// The visibility test of every keyframe (the z-buffers of a cloud scene built here).
Visibility visibility_phase(const Scene& S, const SimParams& p, const std::vector<Pose>& kp,
                            double cloud_spacing, const Parallel& par);

/// Reference: dense surface samples at p.reference_spacing (metres) into R.reference_full, and
/// those visible from at least one of the keyframe poses `kp` into R.reference;
/// R.stats.seconds_reference.
void reference_phase(const Scene& S, const std::vector<Pose>& kp, const Visibility& visible,
                     double cloud_spacing, LazyScanCells& lazy, std::uint64_t seed,
                     const Parallel& par, SimResult& R);

}  // namespace slampost::sim::detail
