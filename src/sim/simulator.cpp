#include "slampost/sim/simulator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <string>

#include "sim_detail.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/search/mesh_distance.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/sim/raycast.hpp"
#include "slampost/sim/shapes.hpp"
#include "surface.hpp"

namespace slampost::sim {

using namespace detail;

namespace {

/// The camera path (world, metres) and its stamps: a file, an orbit of a loaded scene, or the
/// built-in scene's path.
void trajectory_phase(SimParams& p, const Scene& S, const V3& mean_normal, std::uint64_t seed,
                      std::vector<Pose>& frames, std::vector<double>& stamps) {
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
      frames = scan_path(p.path, bb.min.cast<double>(), bb.max.cast<double>(), mean_normal, p);
    } else {
      frames =
          builtin_path(p.scene, p.frame_rate, p.duration, stream_seed(seed, kPath), p.obstacles);
    }
    for (std::size_t i = 0; i < frames.size(); ++i)
      stamps.push_back(1000.0 + static_cast<double>(i) / p.frame_rate);
  }
  if (p.trajectory_file.empty() && p.duration <= 0)
    p.duration = static_cast<double>(frames.size() - 1) / p.frame_rate;  // the path's length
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
  std::vector<std::size_t> n_detect(K, 0), n_in_view(K, 0);
  par.for_range(K, 1, [&](std::size_t b, std::size_t e) {
    for (std::size_t k = b; k < e; ++k) {
      std::vector<std::vector<std::pair<float, std::uint32_t>>> grid(
          static_cast<std::size_t>(cells));
      for (std::size_t i = 0; i < cand.size(); ++i) {
        const Projection pr = project(cam, kp[k], cand[i].p, p.min_depth, p.max_depth);
        if (!pr.ok) continue;
        ++n_in_view[k];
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
          if (!visible(k, cand[i].p, cand[i].n, pr)) continue;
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
  for (auto n : n_in_view) stats.in_view += n;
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
    const double dmin = std::max({10 * q.sigma, 0.03 * z, 0.02 * p.length_scale});
    for (int attempt = 0; attempt < 8; ++attempt) {
      double chi2 = 0;
      for (int d = 0; d < static_cast<int>(p.outlier_dof); ++d) chi2 += std::pow(r.normal(), 2);
      const double t = r.normal() / std::sqrt(std::max(chi2, 1e-12) / std::floor(p.outlier_dof));
      double delta = z * p.outlier_depth_scale * t;
      if (std::abs(delta) < dmin) delta = std::copysign(dmin + std::abs(delta), delta);
      if (z + delta < 0.5 * p.min_depth) delta = dmin + std::abs(delta);  // in front of the camera
      const V3 y = q.world + dir * delta;
      if (md && md->distance(y) < 5 * q.sigma + 0.01 * p.length_scale) continue;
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
                                   std::uint64_t seed, const Parallel& par, SimStats& stats) {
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
  stats.observed = ids.size();
  for (std::size_t j = 0; j < ids.size(); ++j) stats.triangulated += pts[j].keep ? 1 : 0;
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
      if (!md || md->distance(w) > 0.1 * p.length_scale) break;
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
    // frame_noise is metres; its rotational jitter is the same number in radians at scale 1
    const Eigen::Matrix3d Rf =
        est[f].R * small_rotation(normal3(r) * (p.frame_noise / p.length_scale));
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
  V3 mean_normal = V3::Zero();
  if (!p.scene_file.empty()) {
    if (p.preset.starts_with("scan-") && !std::filesystem::exists(p.scene_file))
      throw InputError("preset " + p.preset + " reads " + p.scene_file.string() +
                       ", which does not exist: set SLAMPOST_DATA to the shared data folder (the "
                       "one holding scans/), or run from beside it (../shared/data)");
    R.scene = load_scene(p.scene_file, p.scene_texture, par);
    if (p.scale_to_scene) scale_lengths(p, scene_diagonal(R.scene) / kScanReferenceDiagonal);
    if (R.scene.is_cloud()) {
      if (!R.scene.cloud.has_normals())
        R.scene.normals_source = estimate_cloud_normals(R.scene.cloud, par);
      for (const auto& n : R.scene.cloud.normals) mean_normal += n.cast<double>();
      mean_normal /= static_cast<double>(R.scene.cloud.size());
    } else {
      const TriangleMesh& m = R.scene.mesh;
      double area = 0;
      for (const auto& f : m.triangles) {
        const V3 a = vtx(m, f[0]), n = (vtx(m, f[1]) - a).cross(vtx(m, f[2]) - a);
        mean_normal += 0.5 * n;
        area += 0.5 * n.norm();
      }
      if (area > 0) mean_normal /= area;
    }
  } else {
    R.scene = make_scene(p.scene, stream_seed(seed, kLayout), p.obstacles);
  }
  const Scene& S = R.scene;
  R.stats.scene_normals = S.normals_source;

  std::vector<Pose> frames;
  std::vector<double> stamps;
  trajectory_phase(p, S, mean_normal, seed, frames, stamps);
  R.keyframe_frames = keyframe_phase(p, frames);
  std::vector<Pose> kp;
  for (std::size_t f : R.keyframe_frames) kp.push_back(frames[f]);

  double cloud_spacing = 0.0;
  LazyScanCells cells;
  const std::vector<Candidate> cand =
      candidate_phase(S, p, seed, par, R.stats, cloud_spacing, cells);
  const Visibility vis = visibility_phase(S, p, kp, cloud_spacing, par);
  const auto obs = detection_phase(p, cand, kp, vis, seed, par, R.stats);
  std::optional<search::MeshDistance> md;
  if (!S.is_cloud()) md.emplace(S.mesh);
  std::vector<Entry> entries = map_point_phase(p, cand, obs, kp, md, seed, par, R.stats);
  const std::size_t n_gross = gross_outlier_phase(p, kp, vis, md, seed, entries);
  const std::vector<Pose> est = drift_phase(p, frames, seed);
  R.transform = transform_phase(p, seed);
  output_phase(entries, frames, stamps, est, seed, R);
  reference_phase(S, kp, vis, cloud_spacing, cells, seed, par, R);
  statistics_phase(entries, cand.size(), n_gross, par, R);
  check_map_size(p, R.stats, scene_diagonal(S));
  R.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return R;
}

}  // namespace slampost::sim
