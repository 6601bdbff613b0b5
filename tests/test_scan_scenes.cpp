// Scan scenes (issue 24): the shared real scans on every path, at every scale; hidden surface
// never mapped; too few points an error with its reason.
#include <gtest/gtest.h>

#include <stdlib.h>
#include <sys/wait.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/random.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

using namespace slampost;
using V3 = Eigen::Vector3d;

namespace {

struct ScanCase {
  const char* preset;
  const char* file;
};
const ScanCase kScans[] = {{"scan-office", "scans/office1.pcd"},
                           {"scan-table", "scans/table_scene_mug_stereo_textured.pcd"},
                           {"scan-milk", "scans/milk.pcd"},
                           {"scan-bunny", "scans/bun0.pcd"}};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// Distance of x to the scan's surface: to the tangent plane of the nearest scan sample (its
/// normal from the file, else the plane of its 8 nearest samples), at most the distance to it.
double surface_distance(const search::KdTree& scan, const PointCloud& cloud, const V3& x) {
  std::uint32_t s;
  double d2;
  scan.nearest(x.cast<float>(), &s, &d2);
  const V3 q = cloud.positions[s].cast<double>();
  V3 nrm;
  if (cloud.has_normals()) {
    nrm = cloud.normals[s].cast<double>().normalized();
  } else {
    std::uint32_t idx[8];
    double dd[8];
    const std::size_t n = scan.knn(cloud.positions[s], 8, idx, dd);
    V3 mean = V3::Zero();
    for (std::size_t i = 0; i < n; ++i) mean += scan.points()[idx[i]].cast<double>();
    mean /= static_cast<double>(n);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      const V3 d = scan.points()[idx[i]].cast<double>() - mean;
      cov += d * d.transpose();
    }
    nrm = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
  }
  return std::min(std::abs((x - q).dot(nrm)), std::sqrt(d2));
}

/// The map back in the world by the simulator's own Sim(3) (drift left in).
std::vector<V3> map_in_world(const sim::SimResult& r) {
  std::vector<V3> out;
  const sim::Similarity& T = r.transform;
  for (const auto& p : r.map.positions)
    out.push_back(T.rotation.transpose() * (p.cast<double>() - T.translation) / T.scale);
  return out;
}

}  // namespace

// Every shared scan on every path: a map of at least min_map_points inliers whose median distance
// to the scan is within the configured noise, outliers farther; or, where the path cannot see
// the scan (a flythrough of a carton), the error that says why.
TEST(ScanScenes, EverySharedScanOnEveryPath) {
  SLAMPOST_REQUIRE_DATA("scans/office1.pcd");
  for (const ScanCase& sc : kScans) {
    const PointCloud scan = io::read_cloud(test::data_file(sc.file)).cloud;
    const search::KdTree tree(scan);
    for (const char* path : {"ring", "front", "flythrough"}) {
      SCOPED_TRACE(std::string(sc.preset) + " " + path);
      sim::SimParams p = sim::preset(sc.preset);
      p.scene_file = test::data_file(sc.file);
      p.path = sim::scan_path_from_string(path);
      sim::SimResult r;
      try {
        r = sim::simulate(p, Parallel{2});
      } catch (const InputError& e) {
        // Only a path that flies through a closed small object may fail, and it says why.
        EXPECT_EQ(std::string(path), "flythrough");
        EXPECT_NE(std::string(e.what()).find("min_map_points"), std::string::npos) << e.what();
        continue;
      }
      const auto& lab = r.map.find_attribute("is_outlier")->values;
      const std::vector<V3> w = map_in_world(r);
      std::vector<double> din, dout, sig;
      for (std::size_t i = 0; i < w.size(); ++i) {
        const double d = surface_distance(tree, scan, w[i]);
        if (lab[i]) {
          dout.push_back(d);
        } else {
          din.push_back(d);
          sig.push_back(r.sigma[i]);
        }
      }
      ASSERT_GE(din.size(), p.min_map_points);
      // The observing keyframes of every map point, as for the built-in presets.
      ASSERT_EQ(r.observer_offsets.size(), r.map.size() + 1);
      const auto& nobs = r.map.find_attribute("observations")->values;
      for (std::size_t i = 0; i < r.map.size(); ++i) {
        if (lab[i]) continue;
        ASSERT_EQ(r.observer_offsets[i + 1] - r.observer_offsets[i], nobs[i]) << "point " << i;
      }
      // sigma is the 3-D noise's standard deviation; the distance to the surface is one component
      // of it plus the drift of the path, so the median is well within sigma.
      const double s = median(sig), mi = median(din), mo = median(dout);
      EXPECT_LE(mi, s) << "inlier median " << mi << " noise " << s;
      EXPECT_GT(mo, 3 * mi) << "outlier median " << mo << " inlier median " << mi;
      std::printf(
          "  %-12s %-10s %6zu points %4zu keyframes  inlier median %.3g (noise %.3g)  "
          "outlier median %.3g  length scale %.3g\n",
          sc.preset, path, r.map.size(), r.keyframes.size(), mi, s, mo, r.params.length_scale);
    }
  }
}

// The same scan scaled by 0.01 and by 100 gives the same map scaled: the same number of points
// (within 1 %) at the scaled positions (98 % within 1e-4 of the diagonal).
TEST(ScanScenes, ScaleInvariance) {
  SLAMPOST_REQUIRE_DATA("scans/milk.pcd");
  for (const ScanCase& sc : {kScans[2], kScans[3], kScans[0]}) {
    SCOPED_TRACE(sc.preset);
    sim::SimParams p = sim::preset(sc.preset);
    p.scene_file = test::data_file(sc.file);
    p.scale = 1.0;  // monocular presets: the same map-frame scale for every size
    const sim::SimResult base = sim::simulate(p, Parallel{2});
    const PointCloud scan = io::read_cloud(p.scene_file).cloud;
    const double diag = (bounding_box(base.map).extent().cast<double>()).norm();
    for (double k : {0.01, 100.0}) {
      SCOPED_TRACE(k);
      PointCloud scaled;
      scaled.positions = scan.positions;
      for (auto& q : scaled.positions) q = (q.cast<double>() * k).cast<float>();
      scaled.normals = scan.normals;
      const auto dir = test::temp_dir();
      io::write_cloud(dir / "scaled.ply", scaled);
      sim::SimParams q = p;
      q.scene_file = dir / "scaled.ply";
      const sim::SimResult r = sim::simulate(q, Parallel{2});
      EXPECT_NEAR(r.params.length_scale, k * base.params.length_scale,
                  1e-5 * k * base.params.length_scale);
      const double n0 = static_cast<double>(base.map.size()),
                   n1 = static_cast<double>(r.map.size());
      EXPECT_LE(std::abs(n1 - n0), 0.01 * n0) << n0 << " vs " << n1;
      const search::KdTree t0(base.map);
      std::size_t close = 0;
      for (const auto& x : r.map.positions) {
        std::uint32_t i;
        double d2;
        t0.nearest((x.cast<double>() / k).cast<float>(), &i, &d2);
        if (std::sqrt(d2) <= 1e-4 * diag) ++close;
      }
      EXPECT_GE(static_cast<double>(close), 0.98 * n1) << close << " of " << n1;
    }
  }
}

// A surface hidden behind the scan from every keyframe is never mapped: a small patch behind a
// large wall, the front path in front of the wall.
TEST(ScanScenes, HiddenSurfaceIsNeverMapped) {
  PointCloud scene;
  Rng rng(7);
  for (int i = 0; i < 60000; ++i)  // the wall: 8 x 6 m at y = 2
    scene.positions.emplace_back(static_cast<float>(8 * rng.uniform()), 2.0f,
                                 static_cast<float>(6 * rng.uniform()));
  for (int i = 0; i < 20000; ++i)  // the hidden patch: 1 x 1 m at y = 3, behind its middle
    scene.positions.emplace_back(static_cast<float>(3.5 + rng.uniform()), 3.0f,
                                 static_cast<float>(2.5 + rng.uniform()));
  const auto dir = test::temp_dir();
  io::write_cloud(dir / "wall.ply", scene);
  sim::SimParams p = sim::preset("fr2-desk");
  p.scene_file = dir / "wall.ply";
  p.path = sim::ScanPath::Front;
  const sim::SimResult r = sim::simulate(p, Parallel{2});
  ASSERT_GE(r.map.size(), 500u);
  EXPECT_EQ(r.stats.scene_normals, "viewpoint");
  const auto& lab = r.map.find_attribute("is_outlier")->values;
  std::size_t on_wall = 0;
  for (std::size_t i = 0; i < r.map.size(); ++i) {
    if (lab[i]) continue;
    EXPECT_LT(r.surface[i].y(), 2.5) << "map point " << i << " is on the hidden patch";
    on_wall += r.surface[i].y() < 2.5;
  }
  EXPECT_GE(on_wall, 500u);
  for (const auto& q : r.reference.positions) EXPECT_LT(q.y(), 2.5f);
  // Every keyframe is on the wall's front side.
  for (const auto& c : r.keyframes_gt.positions) EXPECT_LT(c.y(), 2.0);
}

namespace {

/// Random points on the unit sphere, z >= zmin, their normals radial.
PointCloud sphere_scan(int n, double zmin, Rng& rng) {
  PointCloud scan;
  while (scan.size() < static_cast<std::size_t>(n)) {
    const double z = 2 * rng.uniform() - 1, th = 2 * std::numbers::pi * rng.uniform();
    const double s = std::sqrt(1 - z * z);
    if (z < zmin) continue;
    const V3 x(s * std::cos(th), s * std::sin(th), z);
    scan.positions.push_back(x.cast<float>());
    scan.normals.push_back(x.cast<float>());
  }
  return scan;
}

/// The scan point nearest to x by brute force (ties to the smaller index), as float coordinates.
std::size_t nearest_scan_point(const PointCloud& scan, const V3& x) {
  std::size_t best = 0;
  double bd = 1e300;
  const V3 xf = x.cast<float>().cast<double>();
  for (std::size_t i = 0; i < scan.size(); ++i) {
    const double d = (scan.positions[i].cast<double>() - xf).norm();
    if (d < bd) bd = d, best = i;
  }
  return best;
}

/// Distance of x to the tangent plane of its nearest scan point.
double off_tangent_plane(const PointCloud& scan, const V3& x) {
  const std::size_t i = nearest_scan_point(scan, x);
  const V3 q = scan.positions[i].cast<double>(), n = scan.normals[i].cast<double>();
  return std::abs((x - q).dot(n.normalized()));
}

sim::SimResult simulate_scan(const PointCloud& scan, const char* name, int threads) {
  const auto dir = test::temp_dir();
  io::write_cloud(dir / name, scan);
  sim::SimParams p = sim::preset("fr2-desk");
  p.scene_file = dir / name;
  p.gross_outlier_rate = 0;
  return sim::simulate(p, Parallel{threads});
}

}  // namespace

// A sparse scan's surface has no gaps between its points: 400 points on a unit sphere (exact
// normals, 4 reference spacings apart), scored against a brute-force nearest scan point. Every
// reference sample and every mapped surface point lies in its nearest scan point's cell (on that
// point's tangent plane), the reference is area-uniform at reference_spacing, and no spot of the
// sphere is farther from a reference sample than a sampling gap (discs of half the spacing left
// 4/5 of it uncovered); the same for 1 and 2 threads.
TEST(ScanScenes, ASparseScanHasNoGapsBetweenItsPoints) {
  Rng rng(11);
  const PointCloud scan = sphere_scan(400, -1, rng);
  const sim::SimResult r = simulate_scan(scan, "sparse.ply", 2);
  const double ref = r.params.reference_spacing;
  ASSERT_GT(r.reference_full.size(), 1000u);
  double worst = 0, cell = 0;
  for (const auto& x : r.reference_full.positions) {
    worst = std::max(worst, off_tangent_plane(scan, x.cast<double>()));
    const std::size_t i = nearest_scan_point(scan, x.cast<double>());
    cell = std::max(cell, (x - scan.positions[i]).cast<double>().norm());
  }
  EXPECT_LT(worst, 1e-5);
  const double area = 4 * std::numbers::pi;
  EXPECT_NEAR(static_cast<double>(r.reference_full.size()), area / (ref * ref),
              0.05 * area / (ref * ref));
  const auto& lab = r.map.find_attribute("is_outlier")->values;
  std::size_t inliers = 0;
  worst = 0;
  for (std::size_t i = 0; i < r.map.size(); ++i)
    if (!lab[i]) worst = std::max(worst, off_tangent_plane(scan, r.surface[i])), ++inliers;
  ASSERT_GT(inliers, 500u);
  EXPECT_LT(worst, 1e-5);
  // Gaps: 20,000 spots on the sphere against the reference samples. Area-uniform samples leave
  // a spot farther than 2.2 reference spacings with probability exp(-pi 2.2^2) ~ 2e-7 each; a
  // cell's plane lies off the sphere by at most cell^2 / 2 (cell: the farthest sample from its
  // scan point).
  const search::KdTree t(r.reference_full);
  double gap = 0;
  Rng probes(12);
  for (const auto& x : sphere_scan(20000, -1, probes).positions) {
    std::uint32_t j;
    double d2;
    t.nearest(x, &j, &d2);
    gap = std::max(gap, std::sqrt(d2));
  }
  EXPECT_LT(gap, 2.2 * ref + cell * cell / 2) << "reference spacing " << ref << ", cell " << cell;
  const sim::SimResult r1 = simulate_scan(scan, "sparse.ply", 1);
  EXPECT_EQ(r1.reference_full.positions, r.reference_full.positions);
  EXPECT_EQ(r1.map.positions, r.map.positions);
}

// A sparse scan's surface stops at its border: 400 points on the cap z >= 0.3 of a unit sphere.
// No reference sample and no mapped surface point lies farther from the pole than the farthest
// scan point (a point's cell is inside the hull of its neighbours; the discs of radius spacing / 2
// stuck out past the border by up to that radius).
TEST(ScanScenes, ASparseScanStopsAtItsBorder) {
  Rng rng(13);
  const PointCloud scan = sphere_scan(400, 0.3, rng);
  const sim::SimResult r = simulate_scan(scan, "cap.ply", 2);
  auto polar = [](const V3& x) { return std::atan2(std::hypot(x.x(), x.y()), x.z()); };
  double border = 0;
  for (const auto& x : scan.positions) border = std::max(border, polar(x.cast<double>()));
  ASSERT_GT(r.reference_full.size(), 1000u);
  double reach = 0;
  for (const auto& x : r.reference_full.positions) reach = std::max(reach, polar(x.cast<double>()));
  EXPECT_LE(reach, border + 1e-6);
  EXPECT_GT(reach, border - 0.05);  // and it reaches the border (the spacing is about 0.05)
  const auto& lab = r.map.find_attribute("is_outlier")->values;
  std::size_t inliers = 0;
  reach = 0;
  for (std::size_t i = 0; i < r.map.size(); ++i)
    if (!lab[i]) reach = std::max(reach, polar(r.surface[i])), ++inliers;
  ASSERT_GT(inliers, 300u);
  EXPECT_LE(reach, border + 1e-6);
}

// A scene whose lengths do not fit the cameras fails with the reason, never exits 0 empty.
TEST(ScanScenes, TooFewPointsSaysWhy) {
  PointCloud scene;
  Rng rng(3);
  for (int i = 0; i < 50000; ++i)  // a 40 m x 15 m facade
    scene.positions.emplace_back(static_cast<float>(40 * rng.uniform()), 0.0f,
                                 static_cast<float>(15 * rng.uniform()));
  const auto dir = test::temp_dir();
  io::write_cloud(dir / "facade.ply", scene);
  sim::SimParams p = sim::preset("fr2-desk");
  p.scene_file = dir / "facade.ply";
  p.scale_to_scene = false;  // 6 m of depth range in front of a 40 m facade
  try {
    (void)sim::simulate(p, Parallel{2});
    ADD_FAILURE() << "expected an InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("0 inlier points"), std::string::npos) << m;
    EXPECT_NE(m.find("depth range"), std::string::npos) << m;
    EXPECT_NE(m.find("--no-scene-scaling"), std::string::npos) << m;
  }
  // Scaled to the scene (the default), the same facade gives a map on the ring and front paths.
  p.scale_to_scene = true;
  for (auto path : {sim::ScanPath::Ring, sim::ScanPath::Front}) {
    p.path = path;
    const sim::SimResult r = sim::simulate(p, Parallel{2});
    EXPECT_GE(r.map.size() - r.stats.outliers, 500u);
    EXPECT_NEAR(r.params.length_scale, std::hypot(40.0, 15.0) / sim::kScanReferenceDiagonal, 0.05);
  }
}

// The CLI: --path picks the path, --no-scene-scaling takes lengths as metres (and then fails on
// a facade, exit 1 with the reason), scenario.json records how the scene was resolved.
TEST(ScanScenes, CliPathsScalingAndTheError) {
  PointCloud scene;
  Rng rng(11);
  for (int i = 0; i < 30000; ++i)
    scene.positions.emplace_back(static_cast<float>(30 * rng.uniform()), 0.0f,
                                 static_cast<float>(10 * rng.uniform()));
  const auto dir = test::temp_dir();
  io::write_cloud(dir / "facade.ply", scene);
  const std::string f = (dir / "facade.ply").string();
  std::string out;
  EXPECT_EQ(
      test::run_cli_merged(
          "simulate --scene " + f + " --no-scene-scaling --out " + (dir / "a").string(), &out),
      1);
  EXPECT_NE(out.find("depth range"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir / "a" / "map.ply"));
  ASSERT_EQ(test::run_cli_merged(
                "simulate --scene " + f + " --path front -q --out " + (dir / "b").string(), &out),
            0)
      << out;
  const std::string sj = io::read_file(dir / "b" / "scenario.json");
  EXPECT_NE(sj.find("\"path\": \"front\""), std::string::npos) << sj;
  EXPECT_NE(sj.find("\"length_scale\""), std::string::npos);
  EXPECT_NE(sj.find("\"normals\": \"viewpoint\""), std::string::npos);
  EXPECT_EQ(test::run_cli_merged(
                "simulate --scene " + f + " --path sideways --out " + (dir / "c").string(), &out),
            2);  // a parameter error
  EXPECT_NE(out.find("sideways"), std::string::npos) << out;
}

// A scan preset is a sweep dataset like any other (the data folder from SLAMPOST_DATA).
TEST(ScanScenes, ScanPresetInASweep) {
  SLAMPOST_REQUIRE_DATA("scans/milk.pcd");
  // the child process finds the data where this test does
  ::setenv("SLAMPOST_DATA", std::filesystem::absolute(test::data_dir()).c_str(), 1);
  const auto dir = test::temp_dir();
  io::write_file_atomic(dir / "s.yaml",
                        "datasets:\n  - preset: scan-milk\nchain:\n  - one-of: [none, "
                        "{statistical: {k: 10, std: [1.0, 2.0]}}]\nevaluate:\n  tau: 0.005\n");
  std::string out;
  ASSERT_EQ(
      test::run_cli_merged(
          "sweep " + (dir / "s.yaml").string() + " --out " + (dir / "o").string() + " -q", &out),
      0)
      << out;
  const std::string csv = io::read_file(dir / "o" / "results.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 4) << csv;  // header + 3 rows
  EXPECT_NE(csv.find("scan-milk/seed1/seg0"), std::string::npos);
}
