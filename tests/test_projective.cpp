// The study's projective correspondences (metrics/projective.hpp): constructed cases with exact
// answers, a brute-force pixel-by-pixel oracle, thread counts and the depth-image cache.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>

#include "slampost/core/error.hpp"
#include "slampost/metrics/projective.hpp"
#include "test_util.hpp"

using namespace slampost;
using metrics::evaluate_projective;
using metrics::ProjectiveParams;
using metrics::ProjectiveReference;
using slampost::test::looking_along_x;

namespace {

// A camera whose pixel-centre rays meet the plane 10 units ahead at multiples of 1/64, so every
// ground-truth point below is exact in float and in double.
PinholeCamera exact_camera() {
  PinholeCamera c;
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 640;
  c.cx = 320.5;
  c.cy = 240.5;
  return c;
}

// The plane x = 0 sampled every 1/64 over y in [-y_max, y_max], z in [-6, 6].
std::vector<Eigen::Vector3f> plane_x0(double y_max = 6.0) {
  std::vector<Eigen::Vector3f> p;
  for (int a = static_cast<int>(-y_max * 64); a <= static_cast<int>(y_max * 64); ++a)
    for (int b = -6 * 64; b <= 6 * 64; ++b)
      p.emplace_back(0.0f, static_cast<float>(a / 64.0), static_cast<float>(b / 64.0));
  return p;
}

// The ground-truth point of pixel (i, j) on the plane x = 0 (the camera above, depth 10).
Eigen::Vector3f ground_truth_of_pixel(int i, int j) {
  const double y_cam = (i + 0.5 - 320.5) / 640.0 * 10.0, z_cam = (j + 0.5 - 240.5) / 640.0 * 10.0;
  return {0.0f, static_cast<float>(-y_cam), static_cast<float>(-z_cam)};
}

ProjectiveParams exact_params() {
  ProjectiveParams p;
  p.camera = exact_camera();
  p.reference_spacing = 1.0 / 64;
  return p;
}

}  // namespace

TEST(Projective, APlaneShiftedAlongXGivesDxOfTheShiftAndNothingElse) {
  const ProjectiveParams p = exact_params();
  const ProjectiveReference ref(plane_x0(), looking_along_x(), p);
  ASSERT_TRUE(ref.cached());
  PointCloud map;
  std::size_t front = 0;
  for (int j = 3; j < 480; j += 7)
    for (int i = 2; i < 640; i += 7) {
      map.positions.push_back(ground_truth_of_pixel(i, j) + Eigen::Vector3f(0.01f, 0, 0));
      ++front;
    }
  // Points hidden behind the plane (depth 15 > 10 x 1.05), in other pixels.
  for (int j = 5; j < 480; j += 11)
    for (int i = 4; i < 640; i += 11)
      map.positions.push_back(1.5f * ground_truth_of_pixel(i, j) + Eigen::Vector3f(5, 0, 0));
  const metrics::ProjectiveResult r = evaluate_projective(map, ref);
  EXPECT_EQ(r.keyframes, 1u);
  EXPECT_EQ(r.map_points, map.size());
  EXPECT_EQ(r.correspondences, front);
  EXPECT_EQ(r.matched_map_points, front);
  EXPECT_NEAR(r.mean_abs[0], 0.01, 1e-9);
  EXPECT_NEAR(r.median_abs[0], 0.01, 1e-9);
  EXPECT_NEAR(r.rmse[0], 0.01, 1e-9);
  EXPECT_NEAR(r.mean_abs[1], 0.0, 1e-9);
  EXPECT_NEAR(r.mean_abs[2], 0.0, 1e-9);
  EXPECT_NEAR(r.mean_abs[3], 0.01, 1e-9);
  EXPECT_NEAR(r.deviation_pct[0], 100.0 * r.mean_abs[0] / r.reference_diagonal, 1e-12);
  EXPECT_DOUBLE_EQ(r.deviation_pct[1], 0.0);
  EXPECT_NEAR(r.matched_share, static_cast<double>(front) / static_cast<double>(map.size()), 1e-15);
}

TEST(Projective, HiddenPointsAndPixelsWithoutTruthGiveNoCorrespondence) {
  // Points far behind the plane.
  const ProjectiveReference ref(plane_x0(), looking_along_x(), exact_params());
  PointCloud hidden;
  for (int j = 0; j < 480; j += 5)
    for (int i = 0; i < 640; i += 5)
      hidden.positions.push_back(2.0f * ground_truth_of_pixel(i, j) + Eigen::Vector3f(10, 0, 0));
  const auto r = evaluate_projective(hidden, ref);
  EXPECT_EQ(r.correspondences, 0u);
  EXPECT_EQ(r.matched_map_points, 0u);
  EXPECT_EQ(r.mean_abs[3], 0.0);

  std::vector<Eigen::Vector3f> half;
  for (const auto& q : plane_x0())
    if (q.y() >= 0) half.push_back(q);
  const ProjectiveReference ref_half(half, looking_along_x(), exact_params());
  PointCloud map;
  for (int j = 10; j < 470; j += 20)
    for (int i = 10; i < 630; i += 20) map.positions.push_back(ground_truth_of_pixel(i, j));
  const auto rh = evaluate_projective(map, ref_half);
  // Columns up to the image centre see y >= 0 (the disc's reach, 3 spacings = 3 pixels at this
  // depth, adds none of the sampled columns).
  std::size_t left = 0;
  for (int j = 10; j < 470; j += 20)
    for (int i = 10; i < 630; i += 20) left += ground_truth_of_pixel(i, j).y() >= 0 ? 1 : 0;
  EXPECT_EQ(rh.correspondences, left);
  EXPECT_NEAR(rh.mean_abs[3], 0.0, 1e-12);
  // In front of the plane (a false match along the ray) counts: |D| is the distance.
  PointCloud front;
  front.positions.push_back(ground_truth_of_pixel(100, 100) - Eigen::Vector3f(2, 0, 0));
  const auto rf = evaluate_projective(front, ref);
  ASSERT_EQ(rf.correspondences, 1u);
  EXPECT_NEAR(rf.mean_abs[0], 2.0, 1e-6);
}

namespace {

// Tangent planes: the least-variance direction of each point and its 11 nearest others (brute
// force, nearest first, ties by index, as the kd-tree gives them), in float as the library keeps
// them.
std::vector<Eigen::Vector3d> brute_normals(const std::vector<Eigen::Vector3f>& ref) {
  std::vector<Eigen::Vector3d> normals(ref.size(), Eigen::Vector3d::Zero());
  std::vector<std::pair<float, std::size_t>> d;
  for (std::size_t a = 0; a < ref.size(); ++a) {
    d.clear();
    for (std::size_t b = 0; b < ref.size(); ++b)
      if (b != a) d.emplace_back((ref[a] - ref[b]).squaredNorm(), b);
    std::partial_sort(d.begin(), d.begin() + 11, d.end());
    d.resize(11);
    Eigen::Vector3d mean = ref[a].cast<double>();
    for (const auto& e : d) mean += ref[e.second].cast<double>();
    mean /= 12.0;
    Eigen::Matrix3d cov =
        (ref[a].cast<double>() - mean) * (ref[a].cast<double>() - mean).transpose();
    for (const auto& e : d) {
      const Eigen::Vector3d x = ref[e.second].cast<double>() - mean;
      cov += x * x.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
    if (es.eigenvalues()(1) > 0) normals[a] = es.eigenvectors().col(0).cast<float>().cast<double>();
  }
  return normals;
}

// The oracle: pixel by pixel, every reference point and every map point tried (the library
// goes point by point).
metrics::ProjectiveResult brute_force(const std::vector<Eigen::Vector3f>& ref,
                                      const std::vector<Eigen::Vector3d>& normals,
                                      const PointCloud& map, const Trajectory& kf,
                                      const ProjectiveParams& p, double spacing) {
  const PinholeCamera& c = p.camera;
  const double rho = p.splat_radius * spacing;
  std::vector<double> dx, dy, dz, dn;
  std::vector<char> matched(map.size(), 0);
  for (std::size_t k = 0; k < kf.size(); ++k) {
    const Eigen::Matrix3d R = kf.orientations[k].toRotationMatrix();
    const Eigen::Vector3d C = kf.positions[k];
    for (int j = 0; j < c.height; ++j)
      for (int i = 0; i < c.width; ++i) {
        float depth = std::numeric_limits<float>::infinity();
        const Eigen::Vector3d ray((i + 0.5 - c.cx) / c.fx, (j + 0.5 - c.cy) / c.fy, 1.0);
        for (std::size_t r = 0; r < ref.size(); ++r) {
          const Eigen::Vector3d pc = R.transpose() * (ref[r].cast<double>() - C);
          if (!(pc.z() > 0)) continue;
          const double u = c.fx * pc.x() / pc.z() + c.cx, v = c.fy * pc.y() / pc.z() + c.cy;
          // The ray meets the disc on the point's tangent plane (its normal from the oracle's
          // own neighbours), or, in the pixel the point falls in, the point's own depth.
          const Eigen::Vector3d nc = R.transpose() * normals[r];
          const double nr = nc.dot(ray);
          double t = -1;
          if (std::abs(nr) > 1e-12) {
            t = nc.dot(pc) / nr;
            if (!(t > 0) || (t * ray - pc).squaredNorm() > rho * rho) t = -1;
          }
          const bool own = u >= 0 && v >= 0 && std::floor(u) == i && std::floor(v) == j;
          if (t > 0)
            depth = std::min(depth, static_cast<float>(t));
          else if (own)
            depth = std::min(depth, static_cast<float>(pc.z()));
        }
        if (!(depth < std::numeric_limits<float>::infinity())) continue;
        std::size_t best = SIZE_MAX;
        float best_z = std::numeric_limits<float>::infinity();
        std::vector<std::size_t> all;
        for (std::size_t m = 0; m < map.size(); ++m) {
          const Eigen::Vector3d pc = R.transpose() * (map.positions[m].cast<double>() - C);
          if (!(pc.z() > 0)) continue;
          const double u = c.fx * pc.x() / pc.z() + c.cx, v = c.fy * pc.y() / pc.z() + c.cy;
          if (!(u >= 0 && u < c.width && v >= 0 && v < c.height)) continue;
          if (std::floor(u) != i || std::floor(v) != j) continue;
          if (!(pc.z() <= depth * (1 + p.depth_tolerance))) continue;
          all.push_back(m);
          if (static_cast<float>(pc.z()) < best_z) {
            best_z = static_cast<float>(pc.z());
            best = m;
          }
        }
        if (best == SIZE_MAX) continue;
        if (p.match == metrics::PixelMatch::Nearest) all = {best};
        for (std::size_t m : all) {
          const Eigen::Vector3d d =
              C + R * (static_cast<double>(depth) * ray) - map.positions[m].cast<double>();
          dx.push_back(std::abs(d.x()));
          dy.push_back(std::abs(d.y()));
          dz.push_back(std::abs(d.z()));
          dn.push_back(d.norm());
          matched[m] = 1;
        }
      }
  }
  metrics::ProjectiveResult r;
  r.correspondences = dx.size();
  for (char m : matched) r.matched_map_points += static_cast<std::size_t>(m);
  const std::vector<double>* all[4] = {&dx, &dy, &dz, &dn};
  for (int a = 0; a < 4; ++a) {
    double s = 0;
    for (double v : *all[a]) s += v;
    r.mean_abs[a] = all[a]->empty() ? 0 : s / static_cast<double>(all[a]->size());
  }
  return r;
}

struct RandomScene {
  std::vector<Eigen::Vector3f> ref;
  PointCloud map;
  Trajectory kf;
};

// A small room (a floor and two walls, sampled at random) seen by three cameras, and a noisy map
// with points in front, behind and outside the room.
RandomScene random_scene(std::uint32_t seed, std::size_t map_points) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<float> u01(0, 1);
  std::normal_distribution<float> noise(0, 0.03f);
  RandomScene s;
  for (int n = 0; n < 1500; ++n) {
    s.ref.emplace_back(4 * u01(g) - 2, 4 * u01(g) - 2, 0.0f);  // floor
    s.ref.emplace_back(2.0f, 4 * u01(g) - 2, 2 * u01(g));      // wall x = 2
    s.ref.emplace_back(4 * u01(g) - 2, 2.0f, 2 * u01(g));      // wall y = 2
  }
  for (std::size_t n = 0; n < map_points; ++n) {
    Eigen::Vector3f q = s.ref[static_cast<std::size_t>(g() % s.ref.size())];
    q += Eigen::Vector3f(noise(g), noise(g), noise(g));
    if (n % 17 == 0) q *= 1.6f;  // outside the room
    if (n % 23 == 0) q *= 0.5f;  // in front of the surface
    s.map.positions.push_back(q);
  }
  for (int k = 0; k < 3; ++k) {
    const Eigen::Vector3d c(-1.5 + 0.3 * k, -1.5 + 0.2 * k, 1.0 + 0.1 * k);
    const Eigen::Vector3d f = (Eigen::Vector3d(2, 2, 0.5) - c).normalized();
    const Eigen::Vector3d x = f.cross(Eigen::Vector3d::UnitZ()).normalized();
    const Eigen::Vector3d y = f.cross(x);
    Eigen::Matrix3d R;
    R << x, y, f;
    s.kf.push_back(k, c, Eigen::Quaterniond(R));
  }
  return s;
}

}  // namespace

TEST(Projective, MatchesAPixelByPixelBruteForce) {
  const RandomScene s = random_scene(7, 1200);
  ProjectiveParams p;
  p.camera.width = 40;
  p.camera.height = 30;
  p.camera.fx = p.camera.fy = 30;
  p.camera.cx = 20;
  p.camera.cy = 15;
  p.depth_tolerance = 0.05;
  const std::vector<Eigen::Vector3d> normals = brute_normals(s.ref);
  for (auto match : {metrics::PixelMatch::Nearest, metrics::PixelMatch::Every})
    for (double splat : {0.5, 1.5, 4.0}) {
      p.splat_radius = splat;
      p.match = match;
      const ProjectiveReference ref(s.ref, s.kf, p);
      const auto r = evaluate_projective(s.map, ref);
      const auto b = brute_force(s.ref, normals, s.map, s.kf, p, ref.spacing());
      const std::string what = std::string(to_string(match)) + ", splat " + std::to_string(splat);
      ASSERT_GT(b.correspondences, 100u) << what;
      EXPECT_EQ(r.correspondences, b.correspondences) << what;
      EXPECT_EQ(r.matched_map_points, b.matched_map_points) << what;
      for (int a = 0; a < 4; ++a) EXPECT_NEAR(r.mean_abs[a], b.mean_abs[a], 1e-12) << a << what;
    }
}

TEST(Projective, ThreadsAndTheCacheGiveIdenticalResults) {
  const RandomScene s = random_scene(11, 20000);
  ProjectiveParams p;  // the default 640 x 480 camera
  nlohmann::ordered_json first;
  for (int threads : {1, 2}) {
    for (std::size_t cache : {std::size_t{1} << 30, std::size_t{0}}) {
      p.parallel.threads = threads;
      p.max_cache_bytes = cache;
      const ProjectiveReference ref(s.ref, s.kf, p);
      EXPECT_EQ(ref.cached(), cache > 0);
      metrics::ProjectiveResult r = evaluate_projective(s.map, ref);
      EXPECT_GT(r.correspondences, 1000u);
      r.seconds = 0;
      nlohmann::ordered_json j = r;
      if (first.is_null())
        first = j;
      else
        EXPECT_EQ(j.dump(), first.dump()) << threads << " threads, cache " << cache;
    }
  }
  // Without the medians: the same counts and means, medians 0.
  p.medians = false;
  const ProjectiveReference ref(s.ref, s.kf, p);
  metrics::ProjectiveResult r = evaluate_projective(s.map, ref);
  nlohmann::ordered_json j = r;
  EXPECT_EQ(j["correspondences"], first["correspondences"]);
  EXPECT_EQ(j["matched_map_points"], first["matched_map_points"]);
  EXPECT_EQ(j["mean_abs"], first["mean_abs"]);
  EXPECT_EQ(j["rmse"], first["rmse"]);
  EXPECT_EQ(r.median_abs[3], 0.0);
}

TEST(Projective, APixelWithTwoPointsMatchesTheNearestOrEvery) {
  // Two map points on one pixel's ray, 0.1 and 0.3 behind the plane (depth 10): the nearest gives
  // one correspondence of 0.1 (in x, the viewing axis); every gives two, of mean 0.2.
  ProjectiveParams p = exact_params();
  const Eigen::Vector3f g = ground_truth_of_pixel(200, 100);
  PointCloud map;
  for (double behind : {0.3, 0.1}) {
    const Eigen::Vector3d ray = (g.cast<double>() - Eigen::Vector3d(-10, 0, 0)) / 10.0;
    map.positions.push_back((Eigen::Vector3d(-10, 0, 0) + (10 + behind) * ray).cast<float>());
  }
  const auto near = evaluate_projective(map, ProjectiveReference(plane_x0(), looking_along_x(), p));
  EXPECT_EQ(near.match, metrics::PixelMatch::Nearest);
  EXPECT_EQ(near.correspondences, 1u);
  EXPECT_EQ(near.matched_map_points, 1u);
  EXPECT_NEAR(near.mean_abs[0], 0.1, 1e-6);  // along x, the axis (|D| is along the ray)
  p.match = metrics::PixelMatch::Every;
  const auto every =
      evaluate_projective(map, ProjectiveReference(plane_x0(), looking_along_x(), p));
  EXPECT_EQ(every.correspondences, 2u);
  EXPECT_EQ(every.matched_map_points, 2u);
  EXPECT_NEAR(every.mean_abs[0], 0.2, 1e-6);
  EXPECT_EQ(metrics::pixel_match_from_string("every"), metrics::PixelMatch::Every);
  EXPECT_THROW(metrics::pixel_match_from_string("all"), ParameterError);
}

TEST(Projective, RefusesBadParametersAndEmptyInputs) {
  const auto ref = plane_x0(1.0);
  const Trajectory kf = looking_along_x();
  ProjectiveParams p = exact_params();
  p.camera.fx = 0;
  EXPECT_THROW(ProjectiveReference(ref, kf, p), ParameterError);
  p = exact_params();
  p.depth_tolerance = -1;
  EXPECT_THROW(ProjectiveReference(ref, kf, p), ParameterError);
  p = exact_params();
  p.splat_radius = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ProjectiveReference(ref, kf, p), ParameterError);
  EXPECT_THROW(ProjectiveReference({}, kf, exact_params()), InputError);
  EXPECT_THROW(ProjectiveReference(ref, Trajectory{}, exact_params()), InputError);
  ProjectiveParams q = exact_params();
  q.reference_spacing = 0;
  const std::vector<Eigen::Vector3f> one_spot(10, Eigen::Vector3f(1, 2, 3));
  EXPECT_THROW(ProjectiveReference(one_spot, kf, q), InputError);
  const ProjectiveReference good(ref, kf, exact_params());
  const auto r = evaluate_projective(PointCloud{}, good);
  EXPECT_EQ(r.correspondences, 0u);
  EXPECT_EQ(r.matched_share, 0.0);
}
