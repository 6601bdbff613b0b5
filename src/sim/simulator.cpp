#include "slampost/sim/simulator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <string>
#include <unordered_map>

#include "sim_detail.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/search/mesh_distance.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/sim/raycast.hpp"
#include "slampost/sim/shapes.hpp"

namespace slampost::sim {

using namespace detail;

namespace {

struct Candidate {
  V3 p;
  float weight;
  std::int64_t tri;
};

struct Projection {
  bool ok = false;
  double u = 0, v = 0, z = 0;
};

Projection project(const Camera& cam, const Pose& pose, const V3& p, double zmin, double zmax) {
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
  bool visible(const Projection& pr) const {
    const int i = static_cast<int>(pr.u) / kZCell, j = static_cast<int>(pr.v) / kZCell;
    const double tol = std::max(0.03, 0.02 * pr.z) + 2 * splat;
    return pr.z <= z[static_cast<std::size_t>(j) * w + i] + tol;
  }
};

/// Sample uniformly on triangle (a, b, c).
V3 on_triangle(Rng& r, const V3& a, const V3& b, const V3& c) {
  double u = r.uniform(), v = r.uniform();
  if (u + v > 1) {
    u = 1 - u;
    v = 1 - v;
  }
  return a + u * (b - a) + v * (c - a);
}

V3 vtx(const TriangleMesh& m, std::uint32_t i) {
  return m.vertices.positions[i].cast<double>();
}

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
        const V3 pt = q + in * std::min(1.0, 0.001 / std::max(in.norm(), 1e-12));
        out.push_back({pt, static_cast<float>(tex * p.edge_weight), static_cast<std::int64_t>(t)});
      }
    }
  return out;
}

}  // namespace

namespace {

/// The camera path (world, metres) and its stamps: a file, an orbit of a loaded scene, or the
/// built-in scene's path.
void trajectory_phase(SimParams& p, const Scene& S, std::uint64_t seed, std::vector<Pose>& frames,
                      std::vector<double>& stamps) {
  if (!p.trajectory_file.empty()) {
    io::TrajectoryReadOptions o;
    o.format = io::TrajectoryFormat::Tum;
    const Trajectory t = io::read_trajectory(p.trajectory_file, o).trajectory;
    if (t.size() < 2) throw InputError(p.trajectory_file.string() + ": need at least 2 poses");
    for (std::size_t i = 0; i < t.size(); ++i) {
      frames.push_back({t.orientations[i].normalized().toRotationMatrix(), t.positions[i]});
      stamps.push_back(t.has_stamps() ? t.stamps[i] : static_cast<double>(i) / p.frame_rate);
    }
  } else {
    if (!p.scene_file.empty()) {
      const BoundingBox bb = bounding_box(S.is_cloud() ? S.cloud : S.mesh.vertices);
      frames = orbit_path(bb.min.cast<double>(), bb.max.cast<double>(), p.frame_rate, p.duration);
    } else {
      frames = builtin_path(p.scene, p.frame_rate, p.duration, stream_seed(seed, kPath));
    }
    for (std::size_t i = 0; i < frames.size(); ++i)
      stamps.push_back(1000.0 + static_cast<double>(i) / p.frame_rate);
  }
  if (p.trajectory_file.empty() && p.duration <= 0)
    p.duration = static_cast<double>(frames.size() - 1) / p.frame_rate;  // the path's length
}

/// Keyframes: by motion, or evenly spaced.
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

/// Candidate corners of the scene (mesh corners and edges, or a subsample of a cloud scene).
std::vector<Candidate> candidate_phase(const Scene& S, const SimParams& p, std::uint64_t seed,
                                       const Parallel& par, SimStats& stats,
                                       double& cloud_spacing) {
  if (!S.is_cloud()) return mesh_candidates(S, p, seed, &stats.candidate_density);
  std::vector<Candidate> cand;
  const double sp = search::compute_spacing(S.cloud, par).median;
  cloud_spacing = sp;
  const double n = static_cast<double>(S.cloud.size());
  const double prob = std::min(1.0, std::max(p.candidate_density * sp * sp * S.cloud_texture,
                                             static_cast<double>(p.min_candidates) / n));
  stats.candidate_density = sp > 0 ? prob / (sp * sp) : 0.0;
  for (std::size_t i = 0; i < S.cloud.size(); ++i) {
    Rng r(stream_seed(seed, kCandidate, i));
    if (r.uniform() < prob)
      cand.push_back(
          {S.cloud.positions[i].cast<double>(), static_cast<float>(S.cloud_texture), -1});
  }
  return cand;
}

/// Whether a point is seen from a keyframe: ray casting against a mesh scene, a z-buffer of
/// splats (one per keyframe) for a cloud scene.
struct Visibility {
  bool cloud = false;
  RayCaster caster;
  std::vector<ZBuffer> zb;
  const std::vector<Pose>* kp = nullptr;
  bool operator()(std::size_t k, const V3& q, const Projection& pr) const {
    if (cloud) return zb[k].visible(pr);
    const V3 d = q - (*kp)[k].c;
    const double dist = d.norm();
    const double eps = std::max(2e-3, 1e-4 * dist);
    return !caster.occluded((*kp)[k].c, d / dist, 1e-9, dist - eps);
  }
};

Visibility visibility_phase(const Scene& S, const Camera& cam, const std::vector<Pose>& kp,
                            double cloud_spacing, const Parallel& par) {
  Visibility v;
  v.cloud = S.is_cloud();
  v.kp = &kp;
  if (!v.cloud) {
    v.caster = RayCaster(S.mesh);
    return v;
  }
  const std::size_t K = kp.size();
  v.zb.resize(K);
  const double splat = 2.5 * cloud_spacing;
  par.for_range(K, 1, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      ZBuffer& z = v.zb[k];
      z.splat = splat;
      z.w = (cam.width + kZCell - 1) / kZCell;
      z.h = (cam.height + kZCell - 1) / kZCell;
      z.z.assign(static_cast<std::size_t>(z.w) * z.h, std::numeric_limits<float>::infinity());
      for (const auto& q : S.cloud.positions) {
        const Projection pr = project(cam, kp[k], q.cast<double>(), 1e-6, 1e30);
        if (!pr.ok) continue;
        // each point is a splat of radius 2.5 x the cloud's median spacing (at most 8 cells)
        const int rc =
            std::min(8, static_cast<int>(std::ceil(cam.fx * splat / pr.z / kZCell - 0.5)));
        const int ci = static_cast<int>(pr.u) / kZCell, cj = static_cast<int>(pr.v) / kZCell;
        for (int j = std::max(0, cj - rc); j <= std::min(z.h - 1, cj + rc); ++j)
          for (int i = std::max(0, ci - rc); i <= std::min(z.w - 1, ci + rc); ++i) {
            float& d = z.z[static_cast<std::size_t>(j) * z.w + i];
            d = std::min(d, static_cast<float>(pr.z));
          }
      }
    }
  });
  return v;
}

/// Feature detection per keyframe: the best-scoring visible candidates of each image cell, each
/// matched with probability match_rate. Returns the observing keyframes of every candidate.
std::vector<std::vector<std::uint32_t>> detection_phase(
    const SimParams& p, const std::vector<Candidate>& cand, const std::vector<Pose>& kp,
    const Visibility& visible, std::uint64_t seed, const Parallel& par, SimStats& stats) {
  const Camera& cam = p.camera;
  const std::size_t K = kp.size();
  std::vector<float> base_score(cand.size());
  for (std::size_t i = 0; i < cand.size(); ++i) {
    Rng r(stream_seed(seed, kScore, i));
    base_score[i] = cand[i].weight * static_cast<float>(r.uniform());
  }
  const int cells = p.grid_cols * p.grid_rows;
  const std::size_t quota =
      (p.features + static_cast<std::size_t>(cells) - 1) / static_cast<std::size_t>(cells);
  std::vector<std::vector<std::uint32_t>> detected(K);
  std::vector<std::size_t> n_detect(K, 0);
  par.for_range(K, 1, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      std::vector<std::vector<std::pair<float, std::uint32_t>>> grid(
          static_cast<std::size_t>(cells));
      for (std::size_t i = 0; i < cand.size(); ++i) {
        const Projection pr = project(cam, kp[k], cand[i].p, p.min_depth, p.max_depth);
        if (!pr.ok) continue;
        Rng r(stream_seed(seed, kScore, i, k + 1));
        const float sc = base_score[i] * static_cast<float>(std::exp(p.score_jitter * r.normal()));
        const int cx = std::min(p.grid_cols - 1, static_cast<int>(pr.u * p.grid_cols / cam.width));
        const int cy = std::min(p.grid_rows - 1, static_cast<int>(pr.v * p.grid_rows / cam.height));
        grid[static_cast<std::size_t>(cy * p.grid_cols + cx)].push_back(
            {sc, static_cast<std::uint32_t>(i)});
      }
      std::vector<std::uint32_t>& out = detected[k];
      std::size_t total = 0;
      for (auto& g : grid) {
        std::sort(g.begin(), g.end(), [](const auto& x, const auto& y) {
          return x.first > y.first || (x.first == y.first && x.second < y.second);
        });
        std::size_t got = 0, tried = 0;
        for (const auto& [sc, i] : g) {
          if (got >= quota || total >= p.features || tried >= 30 * quota) break;
          ++tried;
          const Projection pr = project(cam, kp[k], cand[i].p, p.min_depth, p.max_depth);
          if (!visible(k, cand[i].p, pr)) continue;
          ++got;
          ++total;
          Rng r(stream_seed(seed, kMatch, i, k + 1));
          if (r.uniform() < p.match_rate) out.push_back(i);
        }
      }
      std::sort(out.begin(), out.end());
      n_detect[k] = total;
    }
  });
  std::vector<std::vector<std::uint32_t>> obs(cand.size());
  for (std::size_t k = 0; k < K; ++k)
    for (auto i : detected[k]) obs[i].push_back(static_cast<std::uint32_t>(k));
  for (auto n : n_detect) stats.detections += n;
  return obs;
}

struct Pt {
  bool keep = false, outlier = false;
  V3 world, surface;
  double sigma = 0;
};

/// One triangulated map point of candidate i (observed by o): its noisy position, or a false
/// match along the ray; keep = false when the parallax is too small to triangulate.
Pt triangulate(const SimParams& p, const Candidate& c, std::uint32_t i,
               const std::vector<std::uint32_t>& o, const std::vector<Pose>& kp,
               const std::optional<search::MeshDistance>& md, std::uint64_t seed) {
  const Camera& cam = p.camera;
  const double cos_parallax = std::cos(p.min_parallax * kPi / 180.0);
  const double th_depth = 40.0 * p.baseline;  // ORB-SLAM2 ThDepth (close/far stereo points)
  Pt q;
  const V3 X = c.p;
  const Pose& ref = kp[o.front()];
  const V3 ray = X - ref.c;
  const double z = (ref.R.transpose() * ray).z();
  double b_tri = 0, min_cos = 1;
  for (auto k : o) {
    b_tri = std::max(b_tri, (kp[k].c - ref.c).norm());
    min_cos = std::min(min_cos, ray.normalized().dot((X - kp[k].c).normalized()));
  }
  const bool needs_parallax = p.sensor == Sensor::Monocular || z > th_depth;
  if (needs_parallax && min_cos > cos_parallax) return q;  // not triangulated
  const double bb =
      p.sensor == Sensor::Monocular ? b_tri : std::max(p.baseline, needs_parallax ? b_tri : 0.0);
  const double sd = p.sensor == Sensor::Monocular ? p.pixel_sigma : p.disparity_sigma;
  const double sz = z * z * sd / (cam.fx * std::max(bb, 1e-9));
  const double sl = z * p.pixel_sigma / cam.fx;
  const V3 dir = ray.normalized();
  V3 e1 = dir.unitOrthogonal(), e2 = dir.cross(e1);
  Rng r(stream_seed(seed, kPoint, i));
  q.keep = true;
  q.surface = X;
  q.sigma = std::sqrt(sz * sz + 2 * sl * sl);
  q.world = X + dir * (r.normal() * sz) + e1 * (r.normal() * sl) + e2 * (r.normal() * sl);
  if (r.uniform() < p.outlier_rate) {  // a false match: wrong depth along the ray
    const double dmin = std::max({10 * q.sigma, 0.03 * z, 0.02});
    for (int attempt = 0; attempt < 8; ++attempt) {
      double chi2 = 0;
      for (int d = 0; d < static_cast<int>(p.outlier_dof); ++d) chi2 += std::pow(r.normal(), 2);
      const double t = r.normal() / std::sqrt(std::max(chi2, 1e-12) / std::floor(p.outlier_dof));
      double delta = z * p.outlier_depth_scale * t;
      if (std::abs(delta) < dmin) delta = std::copysign(dmin + std::abs(delta), delta);
      if (z + delta < 0.5 * p.min_depth) delta = dmin + std::abs(delta);  // in front of the camera
      const V3 y = q.world + dir * delta;
      if (md && md->distance(y) < 5 * q.sigma + 0.01) continue;
      q.world = y;
      q.outlier = true;
      break;
    }
  }
  return q;
}

struct Entry {
  std::uint32_t kf;
  std::uint32_t obs;
  bool outlier;
  V3 world, surface;
  double sigma;
  std::int64_t tri;
  std::vector<std::uint32_t> observers;  ///< keyframes that observed it, ascending
};

/// Map points: candidates observed often enough, ordered by creating keyframe, triangulated.
std::vector<Entry> map_point_phase(const SimParams& p, const std::vector<Candidate>& cand,
                                   const std::vector<std::vector<std::uint32_t>>& obs,
                                   const std::vector<Pose>& kp,
                                   const std::optional<search::MeshDistance>& md,
                                   std::uint64_t seed, const Parallel& par) {
  std::vector<std::uint32_t> ids;
  for (std::size_t i = 0; i < cand.size(); ++i)
    if (obs[i].size() >= static_cast<std::size_t>(p.min_observations))
      ids.push_back(static_cast<std::uint32_t>(i));
  std::stable_sort(ids.begin(), ids.end(),
                   [&](auto a, auto b) { return obs[a].front() < obs[b].front(); });
  std::vector<Pt> pts(ids.size());
  par.for_range(ids.size(), 64, [&](std::size_t b, std::size_t e) {
    for (std::size_t j = b; j < e; ++j)
      pts[j] = triangulate(p, cand[ids[j]], ids[j], obs[ids[j]], kp, md, seed);
  });
  std::vector<Entry> entries;
  for (std::size_t j = 0; j < ids.size(); ++j)
    if (pts[j].keep)
      entries.push_back({obs[ids[j]].front(), static_cast<std::uint32_t>(obs[ids[j]].size()),
                         pts[j].outlier, pts[j].world, pts[j].surface, pts[j].sigma,
                         cand[ids[j]].tri, obs[ids[j]]});
  return entries;
}

/// Gross outliers: far away along random keyframe rays, appended; then every entry ordered by
/// its keyframe. Returns how many were added.
std::size_t gross_outlier_phase(const SimParams& p, const std::vector<Pose>& kp,
                                const Visibility& vis,
                                const std::optional<search::MeshDistance>& md, std::uint64_t seed,
                                std::vector<Entry>& entries) {
  const Camera& cam = p.camera;
  const std::size_t K = kp.size();
  const auto n_gross = static_cast<std::size_t>(
      std::llround(p.gross_outlier_rate * static_cast<double>(entries.size())));
  entries.reserve(entries.size() + n_gross);
  for (std::size_t g = 0; g < n_gross && K > 0; ++g) {
    Rng r(stream_seed(seed, kGross, g));
    const auto k = std::min(K - 1, static_cast<std::size_t>(r.uniform() * static_cast<double>(K)));
    const V3 pc((r.uniform() * cam.width - cam.cx) / cam.fx,
                (r.uniform() * cam.height - cam.cy) / cam.fy, 1.0);
    // beyond the surface the ray meets: 1.5 .. gross_distance x its distance
    const V3 dir = kp[k].R * pc.normalized();
    double base = 0.5 * p.max_depth;
    if (!vis.cloud) {
      const RayHit h = vis.caster.intersect(kp[k].c, dir, 1e-9, p.max_depth);
      if (h.hit) base = h.t;
    }
    V3 w = V3::Zero();
    for (int attempt = 0; attempt < 8; ++attempt) {
      w = kp[k].c + dir * (base * (1.5 + (p.gross_distance - 1.5) * r.uniform()));
      if (!md || md->distance(w) > 0.1) break;
    }
    entries.push_back(
        {static_cast<std::uint32_t>(k),
         static_cast<std::uint32_t>(p.min_observations + static_cast<int>(r.uniform() * 3)),
         true,
         w,
         V3::Zero(),
         0.0,
         -1,
         {static_cast<std::uint32_t>(k)}});
  }
  std::stable_sort(entries.begin(), entries.end(),
                   [](const Entry& a, const Entry& b) { return a.kf < b.kf; });
  return n_gross;
}

/// Drift: odometry random walk, T_est_f = T_est_{f-1} (T_{f-1}^-1 T_f) N_f.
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
    const double step = (b.c - a.c).norm() + 0.1 * Eigen::AngleAxisd(dR).angle();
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

/// The similarity transform of the map frame (scale random for monocular unless given).
Similarity transform_phase(SimParams& p, std::uint64_t seed) {
  Rng tr(stream_seed(seed, kTransform));
  Similarity Sx;
  if (p.scale > 0)
    Sx.scale = p.scale;
  else if (p.sensor == Sensor::Monocular)
    Sx.scale = std::exp(std::log(p.scale_min) +
                        tr.uniform() * (std::log(p.scale_max) - std::log(p.scale_min)));
  else
    Sx.scale = 1.0;
  if (p.random_pose) {
    Quat q(tr.normal(), tr.normal(), tr.normal(), tr.normal());
    Sx.rotation = q.normalized().toRotationMatrix();
    Sx.translation =
        V3(tr.uniform() * 2 - 1, tr.uniform() * 2 - 1, tr.uniform() * 2 - 1) * p.translation_range;
  }
  p.scale = Sx.scale;
  return Sx;
}

/// The map (drifted, in the map frame, with its attributes) and the four trajectories.
void output_phase(const std::vector<Entry>& entries, const std::vector<Pose>& frames,
                  const std::vector<double>& stamps, const std::vector<Pose>& est,
                  std::uint64_t seed, SimResult& R) {
  const SimParams& p = R.params;
  const Similarity& Sx = R.transform;
  const Quat Rq(Sx.rotation);
  const std::vector<std::size_t>& kfi = R.keyframe_frames;
  // D_f = T_est_f T_f^-1 maps the world into the drifted world.
  auto drift_apply = [&](std::size_t f, const V3& x) {
    const Eigen::Matrix3d D = est[f].R * frames[f].R.transpose();
    return V3(D * (x - frames[f].c) + est[f].c);
  };
  PointCloud& map = R.map;
  map.positions.reserve(entries.size());
  R.observer_offsets.assign(1, 0);
  for (const Entry& e : entries) {
    R.observers.insert(R.observers.end(), e.observers.begin(), e.observers.end());
    R.observer_offsets.push_back(static_cast<std::uint32_t>(R.observers.size()));
    map.positions.push_back(Sx.apply(drift_apply(kfi[e.kf], e.world)).cast<float>());
    R.map_world.push_back(e.world);
    R.surface.push_back(e.surface);
    R.source_triangle.push_back(e.tri);
    R.sigma.push_back(e.sigma);
  }
  {
    Attribute& a = map.add_attribute("is_outlier", ScalarType::UInt8);
    for (std::size_t j = 0; j < entries.size(); ++j) a.values[j] = entries[j].outlier ? 1 : 0;
  }
  {
    Attribute& a = map.add_attribute("observations", ScalarType::Int32);
    for (std::size_t j = 0; j < entries.size(); ++j) a.values[j] = entries[j].obs;
  }
  {
    Attribute& a = map.add_attribute("first_keyframe", ScalarType::Int32);
    for (std::size_t j = 0; j < entries.size(); ++j) a.values[j] = entries[j].kf;
  }
  for (Trajectory* t : {&R.groundtruth, &R.estimated, &R.keyframes, &R.keyframes_gt})
    t->source_format = "tum";
  R.groundtruth.frame = R.keyframes_gt.frame = "world";
  R.estimated.frame = R.keyframes.frame = "map";
  for (std::size_t f = 0; f < frames.size(); ++f) {
    R.groundtruth.push_back(stamps[f], frames[f].c, Quat(frames[f].R));
    Rng r(stream_seed(seed, kFrameNoise, f));
    const V3 c = est[f].c + normal3(r) * p.frame_noise;
    const Eigen::Matrix3d Rf = est[f].R * small_rotation(normal3(r) * p.frame_noise);
    R.estimated.push_back(stamps[f], Sx.apply(c), Rq * Quat(Rf));
  }
  for (std::size_t k = 0; k < kfi.size(); ++k) {
    const std::size_t f = kfi[k];
    R.keyframes_gt.push_back(stamps[f], frames[f].c, Quat(frames[f].R));
    R.keyframes.push_back(stamps[f], Sx.apply(est[f].c), Rq * Quat(est[f].R));
    R.estimated.positions[f] = Sx.apply(est[f].c);  // keyframes carry no per-frame jitter
    R.estimated.orientations[f] = (Rq * Quat(est[f].R)).normalized();
  }
}

/// Reference: dense surface samples, and those visible from at least one keyframe.
void reference_phase(const Scene& S, const std::vector<Pose>& kp, const Visibility& visible,
                     std::uint64_t seed, const Parallel& par, SimResult& R) {
  const SimParams& p = R.params;
  const Camera& cam = p.camera;
  const std::size_t K = kp.size();
  const auto t_ref = std::chrono::steady_clock::now();
  std::vector<V3> dense;
  if (!S.is_cloud())
    dense = dense_samples(S.mesh, p.reference_spacing, seed, nullptr, par);
  else
    for (const auto& q : S.cloud.positions) dense.push_back(q.cast<double>());
  std::vector<std::uint8_t> vis(dense.size(), 0);
  par.for_range(dense.size(), 1024, [&](std::size_t b, std::size_t e) {
    // neighbouring samples are usually seen by the same keyframe: try it first
    std::size_t last = 0;
    for (std::size_t i = b; i < e; ++i)
      for (std::size_t j = 0; j < K; ++j) {
        const std::size_t k = j == 0 ? last : (j <= last ? j - 1 : j);
        const Projection pr = project(cam, kp[k], dense[i], p.min_depth, p.max_depth);
        if (pr.ok && visible(k, dense[i], pr)) {
          vis[i] = 1;
          last = k;
          break;
        }
      }
  });
  for (std::size_t i = 0; i < dense.size(); ++i) {
    R.reference_full.positions.push_back(dense[i].cast<float>());
    if (vis[i]) R.reference.positions.push_back(dense[i].cast<float>());
  }
  R.stats.seconds_reference =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_ref).count();
}

void statistics_phase(const std::vector<Entry>& entries, std::size_t candidates,
                      std::size_t n_gross, const Parallel& par, SimResult& R) {
  SimStats& st = R.stats;
  st.frames = R.groundtruth.size();
  st.keyframes = R.keyframe_frames.size();
  st.candidates = candidates;
  st.points = R.map.size();
  double obs_sum = 0;
  V3 lo = V3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const Entry& e : entries) {
    st.outliers += e.outlier;
    obs_sum += e.obs;
    if (!e.outlier) {
      lo = lo.cwiseMin(e.world);
      hi = hi.cwiseMax(e.world);
    }
  }
  st.gross_outliers = n_gross;
  st.outlier_share =
      st.points ? static_cast<double>(st.outliers) / static_cast<double>(st.points) : 0.0;
  st.mean_observations = st.points ? obs_sum / static_cast<double>(st.points) : 0.0;
  st.median_spacing = search::compute_spacing(R.map, par).median;
  st.median_spacing_metric = st.median_spacing / R.transform.scale;
  st.extent = bounding_box(R.map).extent().cast<double>();
  if (st.points > st.outliers) st.extent_metric = hi - lo;
  st.path_length = R.groundtruth.path_length();
  st.reference_points = R.reference.size();
  st.reference_points_full = R.reference_full.size();
}

}  // namespace

SimResult simulate(const SimParams& params, const Parallel& par) {
  const auto t0 = std::chrono::steady_clock::now();
  validate(params);
  SimResult R;
  R.params = params;
  SimParams& p = R.params;
  const std::uint64_t seed = segment_seed(p.seed, p.segment);
  if (!p.scene_file.empty())
    R.scene = load_scene(p.scene_file, p.scene_texture);
  else
    R.scene = make_scene(p.scene, stream_seed(seed, kLayout));
  const Scene& S = R.scene;

  std::vector<Pose> frames;
  std::vector<double> stamps;
  trajectory_phase(p, S, seed, frames, stamps);
  R.keyframe_frames = keyframe_phase(p, frames);
  std::vector<Pose> kp;
  for (std::size_t f : R.keyframe_frames) kp.push_back(frames[f]);

  double cloud_spacing = 0.0;
  const std::vector<Candidate> cand = candidate_phase(S, p, seed, par, R.stats, cloud_spacing);
  const Visibility vis = visibility_phase(S, p.camera, kp, cloud_spacing, par);
  const auto obs = detection_phase(p, cand, kp, vis, seed, par, R.stats);
  std::optional<search::MeshDistance> md;
  if (!S.is_cloud()) md.emplace(S.mesh);
  std::vector<Entry> entries = map_point_phase(p, cand, obs, kp, md, seed, par);
  const std::size_t n_gross = gross_outlier_phase(p, kp, vis, md, seed, entries);
  const std::vector<Pose> est = drift_phase(p, frames, seed);
  R.transform = transform_phase(p, seed);
  output_phase(entries, frames, stamps, est, seed, R);
  reference_phase(S, kp, vis, seed, par, R);
  statistics_phase(entries, cand.size(), n_gross, par, R);
  R.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return R;
}

}  // namespace slampost::sim
