#include "slampost/search/mesh_distance.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"

namespace slampost::search {

double point_triangle_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                               const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  // Closest point on triangle (Ericson, Real-Time Collision Detection, 5.1.5).
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return ap.norm();
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return bp.norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return (p - (a + v * ab)).norm();
  }
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return cp.norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return (p - (a + w * ac)).norm();
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return (p - (b + w * (c - b))).norm();
  }
  const double denom = va + vb + vc;
  if (!(std::abs(denom) > 0)) {  // degenerate triangle: nearest of its edges
    auto seg = [&](const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
      const Eigen::Vector3d d = v - u;
      const double l2 = d.squaredNorm();
      const double t = l2 > 0 ? std::clamp((p - u).dot(d) / l2, 0.0, 1.0) : 0.0;
      return (p - (u + t * d)).norm();
    };
    return std::min({seg(a, b), seg(b, c), seg(a, c)});
  }
  const double v = vb / denom, w = vc / denom;
  return (p - (a + ab * v + ac * w)).norm();
}

struct MeshDistance::Impl {
  struct Node {
    Eigen::Vector3d lo, hi;
    std::uint32_t left = 0, right = 0;  // children (internal) or [first, first+count) (leaf)
    std::uint32_t first = 0, count = 0;
  };
  std::vector<Eigen::Vector3d> v;
  std::vector<std::array<std::uint32_t, 3>> tri;
  std::vector<Node> nodes;

  std::uint32_t build(std::uint32_t first, std::uint32_t count,
                      std::vector<Eigen::Vector3d>& centroids) {
    Node n;
    n.lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    n.hi = -n.lo;
    for (std::uint32_t i = first; i < first + count; ++i)
      for (auto k : tri[i]) {
        n.lo = n.lo.cwiseMin(v[k]);
        n.hi = n.hi.cwiseMax(v[k]);
      }
    const auto id = static_cast<std::uint32_t>(nodes.size());
    nodes.push_back(n);
    if (count <= 8) {
      nodes[id].first = first;
      nodes[id].count = count;
      return id;
    }
    int axis;
    (n.hi - n.lo).maxCoeff(&axis);
    const std::uint32_t mid = first + count / 2;
    // Deterministic median split on centroids (ties by index through the permutation).
    std::vector<std::uint32_t> perm(count);
    for (std::uint32_t i = 0; i < count; ++i) perm[i] = first + i;
    std::nth_element(perm.begin(), perm.begin() + (mid - first), perm.end(),
                     [&](std::uint32_t a, std::uint32_t b) {
                       return centroids[a][axis] < centroids[b][axis] ||
                              (centroids[a][axis] == centroids[b][axis] && a < b);
                     });
    std::vector<std::array<std::uint32_t, 3>> t2(count);
    std::vector<Eigen::Vector3d> c2(count);
    for (std::uint32_t i = 0; i < count; ++i) {
      t2[i] = tri[perm[i]];
      c2[i] = centroids[perm[i]];
    }
    std::copy(t2.begin(), t2.end(), tri.begin() + first);
    std::copy(c2.begin(), c2.end(), centroids.begin() + first);
    const std::uint32_t l = build(first, mid - first, centroids);
    const std::uint32_t r = build(mid, first + count - mid, centroids);
    nodes[id].left = l;
    nodes[id].right = r;
    return id;
  }

  static double box_dist2(const Node& n, const Eigen::Vector3d& p) {
    const Eigen::Vector3d d = (n.lo - p).cwiseMax(p - n.hi).cwiseMax(0.0);
    return d.squaredNorm();
  }

  double query(const Eigen::Vector3d& p) const {
    if (nodes.empty()) return std::numeric_limits<double>::infinity();
    double best = std::numeric_limits<double>::infinity();
    std::uint32_t stack[128];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
      const Node& n = nodes[stack[--sp]];
      if (box_dist2(n, p) >= best * best) continue;
      if (n.count > 0) {
        for (std::uint32_t i = n.first; i < n.first + n.count; ++i)
          best =
              std::min(best, point_triangle_distance(p, v[tri[i][0]], v[tri[i][1]], v[tri[i][2]]));
        continue;
      }
      const double dl = box_dist2(nodes[n.left], p), dr = box_dist2(nodes[n.right], p);
      // Push the farther child first so the nearer is searched first.
      if (dl < dr) {
        stack[sp++] = n.right;
        stack[sp++] = n.left;
      } else {
        stack[sp++] = n.left;
        stack[sp++] = n.right;
      }
    }
    return best;
  }
};

MeshDistance::MeshDistance(const TriangleMesh& mesh) : impl_(std::make_unique<Impl>()) {
  impl_->v.reserve(mesh.vertices.size());
  for (const auto& p : mesh.vertices.positions) impl_->v.push_back(p.cast<double>());
  for (const auto& t : mesh.triangles) {
    for (auto k : t)
      if (k >= impl_->v.size())
        throw InputError("mesh: triangle references vertex " + std::to_string(k) + " of " +
                         std::to_string(impl_->v.size()));
    impl_->tri.push_back(t);
  }
  if (impl_->tri.empty()) return;
  std::vector<Eigen::Vector3d> centroids(impl_->tri.size());
  for (std::size_t i = 0; i < impl_->tri.size(); ++i)
    centroids[i] =
        (impl_->v[impl_->tri[i][0]] + impl_->v[impl_->tri[i][1]] + impl_->v[impl_->tri[i][2]]) /
        3.0;
  impl_->build(0, static_cast<std::uint32_t>(impl_->tri.size()), centroids);
}
MeshDistance::~MeshDistance() = default;
MeshDistance::MeshDistance(MeshDistance&&) noexcept = default;
MeshDistance& MeshDistance::operator=(MeshDistance&&) noexcept = default;
double MeshDistance::distance(const Eigen::Vector3d& p) const {
  return impl_->query(p);
}

}  // namespace slampost::search
