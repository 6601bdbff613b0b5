#include "slampost/sim/raycast.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"

namespace slampost::sim {

bool intersect_triangle(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                        const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                        const Eigen::Vector3d& c, double t_min, double t_max, double& t, double& u,
                        double& v) {
  const Eigen::Vector3d e1 = b - a, e2 = c - a;
  const Eigen::Vector3d p = d.cross(e2);
  const double det = e1.dot(p);
  const double scale = e1.norm() * e2.norm() * d.norm();
  if (!(std::abs(det) > 1e-14 * scale)) return false;  // parallel or degenerate
  const double inv = 1.0 / det;
  const Eigen::Vector3d s = o - a;
  const double uu = s.dot(p) * inv;
  if (uu < 0.0 || uu > 1.0) return false;
  const Eigen::Vector3d q = s.cross(e1);
  const double vv = d.dot(q) * inv;
  if (vv < 0.0 || uu + vv > 1.0) return false;
  const double tt = e2.dot(q) * inv;
  if (!(tt > t_min && tt < t_max)) return false;
  t = tt;
  u = uu;
  v = vv;
  return true;
}

RayCaster::RayCaster(const TriangleMesh& mesh) {
  const auto& V = mesh.vertices.positions;
  tris_.reserve(mesh.triangles.size());
  std::vector<Eigen::Vector3d> centroids;
  centroids.reserve(mesh.triangles.size());
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& f = mesh.triangles[i];
    for (auto k : f)
      if (k >= V.size())
        throw InputError("triangle " + std::to_string(i) + " references vertex " +
                         std::to_string(k) + " of " + std::to_string(V.size()));
    Tri t{V[f[0]].cast<double>(), V[f[1]].cast<double>(), V[f[2]].cast<double>()};
    centroids.push_back((t.a + t.b + t.c) / 3.0);
    tris_.push_back(t);
  }
  order_.resize(tris_.size());
  for (std::uint32_t i = 0; i < order_.size(); ++i) order_[i] = i;
  if (!tris_.empty()) {
    nodes_.reserve(2 * tris_.size() / 4 + 2);
    build(0, static_cast<std::uint32_t>(tris_.size()), centroids);
  }
}

std::uint32_t RayCaster::build(std::uint32_t begin, std::uint32_t end,
                               const std::vector<Eigen::Vector3d>& centroids) {
  const auto id = static_cast<std::uint32_t>(nodes_.size());
  nodes_.push_back({});
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo, clo = lo, chi = -lo;
  for (std::uint32_t i = begin; i < end; ++i) {
    const Tri& t = tris_[order_[i]];
    lo = lo.cwiseMin(t.a).cwiseMin(t.b).cwiseMin(t.c);
    hi = hi.cwiseMax(t.a).cwiseMax(t.b).cwiseMax(t.c);
    clo = clo.cwiseMin(centroids[order_[i]]);
    chi = chi.cwiseMax(centroids[order_[i]]);
  }
  nodes_[id].lo = lo;
  nodes_[id].hi = hi;
  int axis = 0;
  const Eigen::Vector3d ext = chi - clo;
  if (ext.y() > ext[axis]) axis = 1;
  if (ext.z() > ext[axis]) axis = 2;
  if (end - begin <= 4 || !(ext[axis] > 0)) {
    nodes_[id].first = begin;
    nodes_[id].count = end - begin;
    return id;
  }
  const std::uint32_t mid = begin + (end - begin) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                   [&](std::uint32_t x, std::uint32_t y) {
                     const double cx = centroids[x][axis], cy = centroids[y][axis];
                     return cx < cy || (cx == cy && x < y);
                   });
  build(begin, mid, centroids);
  const std::uint32_t right = build(mid, end, centroids);
  nodes_[id].first = right;
  nodes_[id].count = 0;
  return id;
}

namespace {
bool hit_box(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, const Eigen::Vector3d& o,
             const Eigen::Vector3d& inv, double t_min, double t_max) {
  for (int k = 0; k < 3; ++k) {
    double t0 = (lo[k] - o[k]) * inv[k], t1 = (hi[k] - o[k]) * inv[k];
    if (std::isnan(t0) || std::isnan(t1)) {  // 0 * inf: origin on the slab plane
      if (o[k] < lo[k] || o[k] > hi[k]) return false;
      continue;
    }
    if (t0 > t1) std::swap(t0, t1);
    t_min = std::max(t_min, t0);
    t_max = std::min(t_max, t1);
    if (t_min > t_max) return false;
  }
  return true;
}
}  // namespace

template <bool AnyHit>
RayHit RayCaster::traverse(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                           double t_max) const {
  RayHit best;
  if (nodes_.empty()) return best;
  const Eigen::Vector3d inv(1.0 / d.x(), 1.0 / d.y(), 1.0 / d.z());
  std::uint32_t stack[128];
  int sp = 0;
  stack[sp++] = 0;
  double limit = t_max;
  while (sp > 0) {
    const Node& n = nodes_[stack[--sp]];
    // Boxes are grown slightly so that hits on a box face are not lost to rounding.
    const Eigen::Vector3d pad = (n.hi - n.lo) * 1e-9 + Eigen::Vector3d::Constant(1e-12);
    if (!hit_box(n.lo - pad, n.hi + pad, o, inv, t_min, limit)) continue;
    if (n.count > 0) {
      for (std::uint32_t i = n.first; i < n.first + n.count; ++i) {
        const Tri& tr = tris_[order_[i]];
        double t, u, v;
        if (intersect_triangle(o, d, tr.a, tr.b, tr.c, t_min, limit, t, u, v)) {
          if (t < best.t || (t == best.t && order_[i] < best.triangle)) {
            best = {true, t, order_[i], u, v};
            limit = std::nextafter(t, std::numeric_limits<double>::infinity());
          }
          if constexpr (AnyHit) return best;
        }
      }
    } else {
      const auto self = static_cast<std::uint32_t>(&n - nodes_.data());
      if (sp + 2 > 128) throw Error("ray caster: BVH deeper than 64 levels");
      stack[sp++] = n.first;
      stack[sp++] = self + 1;
    }
  }
  return best;
}

RayHit RayCaster::intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                            double t_max) const {
  return traverse<false>(o, d, t_min, t_max);
}

bool RayCaster::occluded(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double t_min,
                         double t_max) const {
  return traverse<true>(o, d, t_min, t_max).hit;
}

RayHit intersect_brute_force(const TriangleMesh& mesh, const Eigen::Vector3d& o,
                             const Eigen::Vector3d& d, double t_min, double t_max) {
  RayHit best;
  const auto& V = mesh.vertices.positions;
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const auto& f = mesh.triangles[i];
    double t, u, v;
    if (intersect_triangle(o, d, V[f[0]].cast<double>(), V[f[1]].cast<double>(),
                           V[f[2]].cast<double>(), t_min, t_max, t, u, v) &&
        t < best.t)
      best = {true, t, static_cast<std::uint32_t>(i), u, v};
  }
  return best;
}

}  // namespace slampost::sim
