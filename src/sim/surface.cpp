// The scene's surface as the simulator sees it: candidate corners (mesh corners and edges, or a
// cloud's points and their cells) and the visibility test of each keyframe.
#include "surface.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "slampost/core/error.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::sim::detail {

namespace {

/// Sample uniformly on triangle (a, b, c).
V3 on_triangle(Rng& r, const V3& a, const V3& b, const V3& c) {
  double u = r.uniform(), v = r.uniform();
  if (u + v > 1) {
    u = 1 - u;
    v = 1 - v;
  }
  return a + u * (b - a) + v * (c - a);
}

}  // namespace

/// Dense area-uniform samples of the mesh, `spacing` apart on average; per-triangle streams.
std::vector<V3> dense_samples(const TriangleMesh& m, double spacing, std::uint64_t seed,
                              std::vector<std::uint32_t>* tri_of, const Parallel& par) {
  const std::size_t T = m.triangles.size();
  std::vector<std::size_t> offset(T + 1, 0);
  for (std::size_t t = 0; t < T; ++t) {
    const auto& f = m.triangles[t];
    const double area =
        0.5 * (vtx(m, f[1]) - vtx(m, f[0])).cross(vtx(m, f[2]) - vtx(m, f[0])).norm();
    Rng r(stream_seed(seed, kReference, t, 1));
    offset[t + 1] =
        offset[t] + static_cast<std::size_t>(std::floor(area / (spacing * spacing) + r.uniform()));
  }
  if (offset[T] > 20'000'000)
    throw ParameterError("reference spacing too small: more than 20 million samples");
  std::vector<V3> out(offset[T]);
  if (tri_of) tri_of->resize(offset[T]);
  par.for_range(T, 256, [&](std::size_t b, std::size_t e) {
    for (std::size_t t = b; t < e; ++t) {
      Rng r(stream_seed(seed, kReference, t, 2));
      const auto& f = m.triangles[t];
      for (std::size_t k = offset[t]; k < offset[t + 1]; ++k) {
        out[k] = on_triangle(r, vtx(m, f[0]), vtx(m, f[1]), vtx(m, f[2]));
        if (tri_of) (*tri_of)[k] = static_cast<std::uint32_t>(t);
      }
    }
  });
  return out;
}

namespace {

/// Candidate image corners: area samples weighted by texture, plus samples along feature edges
/// (boundary edges and edges with a dihedral angle > 30 degrees).
std::vector<Candidate> mesh_candidates(const Scene& s, const SimParams& p, std::uint64_t seed,
                                       double* density_used) {
  const TriangleMesh& m = s.mesh;
  const std::size_t T = m.triangles.size();
  std::vector<Candidate> out;
  std::vector<V3> normal(T);
  // Small scenes (an external object scan) get at least min_candidates candidates.
  double weighted_area = 0;
  for (std::size_t t = 0; t < T; ++t) {
    const auto& f = m.triangles[t];
    weighted_area += 0.5 * (vtx(m, f[1]) - vtx(m, f[0])).cross(vtx(m, f[2]) - vtx(m, f[0])).norm() *
                     s.texture[t];
  }
  const double boost =
      weighted_area * p.candidate_density < static_cast<double>(p.min_candidates) &&
              weighted_area > 0
          ? static_cast<double>(p.min_candidates) / (weighted_area * p.candidate_density)
          : 1.0;
  *density_used = p.candidate_density * boost;
  for (std::size_t t = 0; t < T; ++t) {
    const auto& f = m.triangles[t];
    const V3 a = vtx(m, f[0]), b = vtx(m, f[1]), c = vtx(m, f[2]);
    const V3 n = (b - a).cross(c - a);
    normal[t] = n.norm() > 0 ? V3(n.normalized()) : V3::Zero();
    const double area = 0.5 * n.norm();
    const double tex = s.texture[t];
    Rng r(stream_seed(seed, kCandidate, t));
    const auto k = static_cast<std::size_t>(
        std::floor(area * p.candidate_density * boost * tex + r.uniform()));
    for (std::size_t i = 0; i < k; ++i)
      out.push_back(
          {on_triangle(r, a, b, c), static_cast<float>(tex), static_cast<std::int64_t>(t)});
  }
  // edges: key (min vertex, max vertex) -> first triangle, second triangle, count
  struct EdgeUse {
    std::uint32_t t0 = 0, t1 = 0;
    int count = 0;
  };
  std::unordered_map<std::uint64_t, EdgeUse> edges;
  edges.reserve(T * 3);
  auto key = [](std::uint32_t a, std::uint32_t b) {
    return (static_cast<std::uint64_t>(std::min(a, b)) << 32) | std::max(a, b);
  };
  for (std::size_t t = 0; t < T; ++t)
    for (int e = 0; e < 3; ++e) {
      EdgeUse& u = edges[key(m.triangles[t][e], m.triangles[t][(e + 1) % 3])];
      if (u.count == 0)
        u.t0 = static_cast<std::uint32_t>(t);
      else if (u.count == 1)
        u.t1 = static_cast<std::uint32_t>(t);
      ++u.count;
    }
  const double cos30 = std::cos(30.0 * kPi / 180.0);
  for (std::size_t t = 0; t < T; ++t)
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t ia = m.triangles[t][e], ib = m.triangles[t][(e + 1) % 3];
      const EdgeUse& u = edges[key(ia, ib)];
      if (u.t0 != t) continue;  // each edge once, from its first triangle
      const bool feature =
          u.count == 1 || u.count > 2 || std::abs(normal[u.t0].dot(normal[u.t1])) < cos30;
      if (!feature) continue;
      const V3 a = vtx(m, ia), b = vtx(m, ib);
      const auto& f = m.triangles[t];
      const V3 centroid = (vtx(m, f[0]) + vtx(m, f[1]) + vtx(m, f[2])) / 3.0;
      const double tex = s.texture[t];
      Rng r(stream_seed(seed, kEdge, t, static_cast<std::uint64_t>(e)));
      const auto k = static_cast<std::size_t>(
          std::floor((b - a).norm() * p.edge_density * boost * tex + r.uniform()));
      for (std::size_t i = 0; i < k; ++i) {
        const V3 q = a + r.uniform() * (b - a);
        const V3 in = centroid - q;  // nudge 1 mm into the triangle so it lies on it
        const V3 pt = q + in * std::min(1.0, 0.001 * p.length_scale / std::max(in.norm(), 1e-12));
        out.push_back({pt, static_cast<float>(tex * p.edge_weight), static_cast<std::int64_t>(t)});
      }
    }
  return out;
}

}  // namespace

namespace {

double cross2(const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return (a - o).x() * (b - o).y() - (a - o).y() * (b - o).x();
}

/// Convex hull (Andrew's monotone chain), counter-clockwise, collinear points dropped; empty
/// when the points span no area.
std::vector<Eigen::Vector2d> convex_hull(std::vector<Eigen::Vector2d> pts) {
  std::sort(pts.begin(), pts.end(), [](const auto& a, const auto& b) {
    return a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  });
  if (pts.size() < 3) return {};
  std::vector<Eigen::Vector2d> h(2 * pts.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && cross2(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (std::size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross2(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  h.resize(k - 1);
  if (h.size() < 3) h.clear();
  return h;
}

}  // namespace

ScanCells::ScanCells(const PointCloud& cloud, double spacing, const Parallel& par)
    : cloud_(cloud),
      tree_(cloud),
      reach_(cloud.size(), 0.5 * spacing),
      e1_(cloud.size()),
      e2_(cloud.size()),
      hull_(cloud.size()) {
  const std::size_t n = cloud.size();
  const std::size_t k = std::min<std::size_t>(kHull, n > 0 ? n - 1 : 0);
  const search::KnnResult nn =
      k > 0 ? search::knn_self(tree_, k, {true, par}) : search::KnnResult{};
  par.for_range(n, 256, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      const V3 q = cloud.positions[i].cast<double>(), nrm = cloud.normals[i].cast<double>();
      if (!(nrm.squaredNorm() > 1e-24) || !nrm.allFinite()) continue;
      e1_[i] = nrm.unitOrthogonal();
      e2_[i] = nrm.normalized().cross(e1_[i]);
      std::uint32_t first = 0;
      double d2 = 0;
      // an exact duplicate of a point with a smaller index has no cell
      if (k == 0 || !tree_.nearest(cloud.positions[i], &first, &d2) || first != i) continue;
      std::vector<Eigen::Vector2d> pts{Eigen::Vector2d::Zero()};
      for (auto j : nn.row_indices(i)) {
        const V3 d = cloud.positions[j].cast<double>() - q;
        pts.emplace_back(d.dot(e1_[i]), d.dot(e2_[i]));
      }
      hull_[i] = convex_hull(std::move(pts));
      for (const auto& c : hull_[i]) reach_[i] = std::max(reach_[i], c.norm());
      reach_[i] = std::min(reach_[i], 3 * spacing);
    }
  });
}

bool ScanCells::draw(std::size_t i, Rng& r, V3& x) const {
  const double rad = reach_[i] * std::sqrt(r.uniform()), th = 2 * kPi * r.uniform();
  const Eigen::Vector2d u(rad * std::cos(th), rad * std::sin(th));
  const auto& h = hull_[i];
  if (h.empty()) return false;
  for (std::size_t a = 0; a < h.size(); ++a)
    if (cross2(h[a], h[(a + 1) % h.size()], u) < 0) return false;
  x = cloud_.positions[i].cast<double>() + u.x() * e1_[i] + u.y() * e2_[i];
  std::uint32_t j = 0;
  double d2 = 0;
  return tree_.nearest(x.cast<float>(), &j, &d2) && j == i;
}

/// Candidate corners of the scene (mesh corners and edges, or a subsample of a cloud scene).
std::vector<Candidate> candidate_phase(const Scene& S, const SimParams& p, std::uint64_t seed,
                                       const Parallel& par, SimStats& stats, double& cloud_spacing,
                                       LazyScanCells& lazy) {
  if (!S.is_cloud()) return mesh_candidates(S, p, seed, &stats.candidate_density);
  const double sp = search::compute_spacing(S.cloud, par).median;
  cloud_spacing = sp;
  const std::size_t n = S.cloud.size();
  // Expected candidates per scan point; above 1 (a small scan), the extra ones lie in the
  // point's cell (ScanCells), as corners between the scan's samples. A draw outside the cell is
  // retried (the draws cover the whole hull, most land outside the cell), 1024 times at most; a
  // point with no cell (an exact duplicate, or on a line of points) keeps only itself.
  const double lambda =
      std::min(64.0, std::max(p.candidate_density * sp * sp * S.cloud_texture,
                              static_cast<double>(p.min_candidates) / static_cast<double>(n)));
  stats.candidate_density = sp > 0 ? lambda / (sp * sp) : 0.0;
  const double whole = std::floor(lambda), frac = lambda - whole;
  const ScanCells* cells = lambda > 1 ? &scan_cells(lazy, S.cloud, sp, par) : nullptr;
  std::vector<std::vector<V3>> at(n);
  par.for_range(n, 64, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      Rng r(stream_seed(seed, kCandidate, i));
      const auto count = static_cast<std::size_t>(whole) + (r.uniform() < frac ? 1 : 0);
      if (count == 0) continue;
      at[i].push_back(S.cloud.positions[i].cast<double>());
      V3 x;
      for (std::size_t c = 1; c < count; ++c)
        for (int t = 0; t < 1024 && cells && cells->has_cell(i); ++t)
          if (cells->draw(i, r, x)) {
            at[i].push_back(x);
            break;
          }
    }
  });
  std::vector<Candidate> cand;
  for (std::size_t i = 0; i < n; ++i)
    for (const V3& x : at[i])
      cand.push_back(
          {x, static_cast<float>(S.cloud_texture), -1, S.cloud.normals[i].cast<double>()});
  return cand;
}

Visibility visibility_phase(const Scene& S, const SimParams& p, const std::vector<Pose>& kp,
                            double cloud_spacing, const Parallel& par) {
  const Camera& cam = p.camera;
  Visibility v;
  v.cloud = S.is_cloud();
  v.kp = &kp;
  v.length_scale = p.length_scale;
  if (!v.cloud) {
    v.caster = RayCaster(S.mesh);
    return v;
  }
  const std::size_t K = kp.size();
  v.zb.resize(K);
  const double splat = 4.0 * cloud_spacing;
  par.for_range(K, 1, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      ZBuffer& z = v.zb[k];
      z.splat = splat;
      z.floor = 0.03 * p.length_scale;
      z.w = (cam.width + kZCell - 1) / kZCell;
      z.h = (cam.height + kZCell - 1) / kZCell;
      z.z.assign(static_cast<std::size_t>(z.w) * z.h, std::numeric_limits<float>::infinity());
      for (const auto& q : S.cloud.positions) {
        const Projection pr = project(cam, kp[k], q.cast<double>(), 1e-6, 1e30);
        if (!pr.ok) continue;
        // Each point is a square splat of half-width 4 x the cloud's median spacing, written
        // into every cell it overlaps (at most 8 cells either side): a surface sampled at that
        // spacing leaves no hole to see through.
        const double ru = cam.fx * splat / pr.z, rv = cam.fy * splat / pr.z;
        const int ci = static_cast<int>(pr.u) / kZCell, cj = static_cast<int>(pr.v) / kZCell;
        auto cell = [](double x) {
          return static_cast<int>(std::floor(std::clamp(x, -1e6, 1e6) / kZCell));
        };
        const int i0 = std::max({0, ci - 8, cell(pr.u - ru)});
        const int i1 = std::min({z.w - 1, ci + 8, cell(pr.u + ru)});
        const int j0 = std::max({0, cj - 8, cell(pr.v - rv)});
        const int j1 = std::min({z.h - 1, cj + 8, cell(pr.v + rv)});
        for (int j = j0; j <= j1; ++j)
          for (int i = i0; i <= i1; ++i) {
            float& d = z.z[static_cast<std::size_t>(j) * z.w + i];
            d = std::min(d, static_cast<float>(pr.z));
          }
      }
    }
  });
  return v;
}

}  // namespace slampost::sim::detail
