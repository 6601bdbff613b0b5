// The rays' walks through the tetrahedra and their votes (Labatut et al. 2009): every facet a
// camera -> point ray crosses gets a free-space vote in the ray's direction, the camera's cell a
// source vote, the tetrahedron `behind` beyond the point a solid vote.
#include <cmath>
#include <limits>

#include "detail.hpp"

namespace slampost::mesh::detail {

Votes::Votes(const Tetrahedra& d)
    : facet(d.tets() * 4), outside(d.outside.size()), source(d.cells()), sink(d.cells()) {}

namespace {

/// Steps after which a walk is given up as lost (a ray crosses far fewer cells).
constexpr std::size_t kMaxSteps = 1u << 20;

double det3(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return a.dot(b.cross(c));
}

/// The face of tetrahedron t opposite vertex i: its three vertices in order.
std::array<std::uint32_t, 3> face_of(const Tetrahedra& d, std::size_t t, std::size_t i) {
  std::array<std::uint32_t, 3> f{};
  std::size_t k = 0;
  for (std::size_t j = 0; j < 4; ++j)
    if (j != i) f[k++] = d.vertex[t][j];
  return f;
}

struct Start {
  std::uint32_t cell = UINT32_MAX;     ///< the tetrahedron the ray enters from its point
  std::uint8_t face = 0;               ///< its face the ray leaves through (opposite the point)
  double exit = 0;                     ///< distance along the ray to that face
  std::uint32_t outside = UINT32_MAX;  ///< or: the outside cell it leaves the hull into at once
};

/// The tetrahedron around point p whose cone holds `dir` (the most interior one; ties: the
/// first incident), else the outside cell of a hull face through p that dir points out of.
Start start_cell(const Tetrahedra& d, std::uint32_t p, const Eigen::Vector3d& dir) {
  const Eigen::Vector3d& o = d.points[p];
  Start best;
  double best_score = -std::numeric_limits<double>::infinity(), best_out = 0;
  for (std::uint32_t k = d.incident_offsets[p]; k < d.incident_offsets[p + 1]; ++k) {
    const std::uint32_t t = d.incident[k];
    std::size_t i = 0;
    while (d.vertex[t][i] != p) ++i;
    const auto f = face_of(d, t, i);
    const Eigen::Vector3d a = d.points[f[0]] - o, b = d.points[f[1]] - o, c = d.points[f[2]] - o;
    const double det = det3(a, b, c);
    if (!(std::abs(det) > 1e-14 * a.norm() * b.norm() * c.norm())) continue;  // flat
    const Eigen::Vector3d x(det3(dir, b, c) / det, det3(a, dir, c) / det, det3(a, b, dir) / det);
    const double score = x.minCoeff();
    if (score > best_score && x.sum() > 0) {
      best_score = score;
      best.cell = t;
      best.face = static_cast<std::uint8_t>(i);
      best.exit = 1.0 / x.sum();
    }
    // A hull face of t through p (any face but i) that dir leaves the hull through.
    for (std::size_t j = 0; j < 4; ++j) {
      if (j == i || !d.is_outside(d.neighbor[t][j])) continue;
      const auto g = face_of(d, t, j);
      Eigen::Vector3d nrm =
          (d.points[g[1]] - d.points[g[0]]).cross(d.points[g[2]] - d.points[g[0]]);
      if (nrm.dot(d.points[d.vertex[t][j]] - d.points[g[0]]) > 0) nrm = -nrm;
      const double out = nrm.normalized().dot(dir);
      if (out > best_out) {
        best_out = out;
        best.outside = d.neighbor[t][j];
      }
    }
  }
  if (best_score < -1e-9 && best.outside != UINT32_MAX) best.cell = UINT32_MAX;
  return best;
}

struct End {
  std::uint32_t cell = UINT32_MAX;
  bool lost = true;
};

/// Walks from point p along unit `dir` for `length` (map units): calls cross(t, i) for every
/// face i of a tetrahedron t it leaves through, returns the cell it ends in.
template <class Cross>
End walk(const Tetrahedra& d, std::uint32_t p, const Eigen::Vector3d& dir, double length,
         Cross&& cross) {
  const Start s = start_cell(d, p, dir);
  if (s.cell == UINT32_MAX) return {s.outside, s.outside == UINT32_MAX};
  std::uint32_t cur = s.cell;
  std::size_t leave = s.face;
  double at = s.exit;
  const Eigen::Vector3d& o = d.points[p];
  for (std::size_t step = 0; step < kMaxSteps; ++step) {
    if (length <= at) return {cur, false};
    cross(cur, leave);
    const std::uint32_t next = d.neighbor[cur][leave];
    if (d.is_outside(next)) return {next, false};
    const std::size_t entry = d.back[cur][leave];
    cur = next;
    // The exit: the nearest plane, along the ray, of a face the ray points out of.
    double best = std::numeric_limits<double>::infinity();
    std::size_t best_face = 4;
    for (std::size_t k = 0; k < 4; ++k) {
      if (k == entry) continue;
      const auto f = face_of(d, cur, k);
      const Eigen::Vector3d& a = d.points[f[0]];
      Eigen::Vector3d nrm = (d.points[f[1]] - a).cross(d.points[f[2]] - a);
      if (nrm.dot(d.points[d.vertex[cur][k]] - a) > 0) nrm = -nrm;
      const double den = nrm.dot(dir);
      if (!(den > 0)) continue;
      const double sk = nrm.dot(a - o) / den;
      if (sk < best) {
        best = sk;
        best_face = k;
      }
    }
    if (best_face == 4) return {cur, true};
    leave = best_face;
    at = std::max(at, best);
  }
  return {cur, true};
}

}  // namespace

void cast_ray(const Tetrahedra& d, std::uint32_t point, const Eigen::Vector3d& camera,
              double behind, Votes& v) {
  const Eigen::Vector3d& p = d.points[point];
  const Eigen::Vector3d to_camera = camera - p;
  const double length = to_camera.norm();
  if (!(length > 0)) return;
  const Eigen::Vector3d dir = to_camera / length;
  const std::size_t T = d.tets();
  // Walking from the point to the camera: the ray (camera -> point) crossed from the next
  // cell into t through t's face i.
  const End cam = walk(d, point, dir, length, [&](std::uint32_t t, std::size_t i) {
    const std::uint32_t u = d.neighbor[t][i];
    if (d.is_outside(u))
      v.outside[u - T].fetch_add(1, std::memory_order_relaxed);
    else
      v.facet[u * 4 + d.back[t][i]].fetch_add(1, std::memory_order_relaxed);
  });
  if (cam.lost) {
    v.lost.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  v.source[cam.cell].fetch_add(1, std::memory_order_relaxed);
  const End solid = walk(d, point, -dir, behind, [](std::uint32_t, std::size_t) {});
  if (solid.lost) {
    v.lost.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  // Beyond the hull the solid vote is left out: an outside cell is solid by the unseen prior
  // only, so that the rays from a camera outside through a hole in the hull keep it open against
  // the solid votes of the hole's own border points.
  if (!d.is_outside(solid.cell)) v.sink[solid.cell].fetch_add(1, std::memory_order_relaxed);
}

}  // namespace slampost::mesh::detail
