#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "slampost/core/error.hpp"
#include "slampost/filters/labels.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/sim/shapes.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

// Brute-force oracle of PCL's statistical outlier removal.
std::vector<std::uint32_t> sor_oracle(const PointCloud& c, int k, double h,
                                      double* thr_out = nullptr) {
  const std::size_t n = c.size();
  std::vector<double> md(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::vector<std::pair<double, std::uint32_t>> d;
    for (std::size_t j = 0; j < n; ++j)
      if (j != i)
        d.push_back({(c.positions[i].cast<double>() - c.positions[j].cast<double>()).squaredNorm(),
                     static_cast<std::uint32_t>(j)});
    std::sort(d.begin(), d.end());
    const std::size_t m = std::min<std::size_t>(static_cast<std::size_t>(k), d.size());
    double s = 0;
    for (std::size_t j = 0; j < m; ++j) s += std::sqrt(d[j].first);
    md[i] = m ? s / static_cast<double>(m) : 0.0;
  }
  double sum = 0, sq = 0;
  for (double x : md) {
    sum += x;
    sq += x * x;
  }
  const double mean = sum / static_cast<double>(n);
  const double sd =
      std::sqrt((sq - sum * sum / static_cast<double>(n)) / (static_cast<double>(n) - 1));
  const double thr = mean + h * sd;
  if (thr_out) *thr_out = thr;
  std::vector<std::uint32_t> kept;
  for (std::size_t i = 0; i < n; ++i)
    if (md[i] <= thr) kept.push_back(static_cast<std::uint32_t>(i));
  return kept;
}

std::vector<std::uint32_t> ror_oracle(const PointCloud& c, double r, int b) {
  std::vector<std::uint32_t> kept;
  for (std::size_t i = 0; i < c.size(); ++i) {
    int cnt = 0;
    for (std::size_t j = 0; j < c.size(); ++j)
      if (j != i &&
          (c.positions[i].cast<double>() - c.positions[j].cast<double>()).squaredNorm() <= r * r)
        ++cnt;
    if (cnt >= b) kept.push_back(static_cast<std::uint32_t>(i));
  }
  return kept;
}

// A sparse-map-like room corner (three walls, 2 mm noise) with 5 % uniform outliers, positions
// only.
PointCloud planes_with_outliers(std::size_t points, std::uint64_t seed) {
  PointCloud c = test::noisy_planes(points, 0.002, 0.05, seed);
  c.attributes.clear();
  return c;
}

/// Mean distance of every point to its k nearest others, from the kd-tree (an independent
/// oracle for the statistical filter's kernel: the query itself is the one 0 among its k+1).
std::vector<double> kdtree_mean_distances(const PointCloud& c, const search::KdTree& tree, int k) {
  std::vector<double> want(c.size());
  std::vector<std::uint32_t> idx(static_cast<std::size_t>(k) + 1);
  std::vector<double> d(static_cast<std::size_t>(k) + 1);
  for (std::size_t i = 0; i < c.size(); ++i) {
    const std::size_t m = tree.knn(c.positions[i], idx.size(), idx.data(), d.data());
    double s = 0;
    for (std::size_t j = 0; j < m; ++j) s += std::sqrt(d[j]);
    want[i] = s / static_cast<double>(k);
  }
  return want;
}

/// How many of got differ from want by more than 1e-12 relative (the sums' order may differ).
std::size_t count_off(const std::vector<double>& got, const std::vector<double>& want) {
  std::size_t bad = got.size() == want.size() ? 0 : got.size() + want.size();
  for (std::size_t i = 0; i < std::min(got.size(), want.size()); ++i)
    bad += !(std::abs(got[i] - want[i]) <= 1e-12 * std::max(1.0, want[i]));
  return bad;
}

/// The last point kept is (x, y, z) to 1e-4, as PCL's unit test checks it.
void expect_last_kept(const PointCloud& c, const std::vector<std::uint32_t>& kept, double x,
                      double y, double z) {
  const Eigen::Vector3f p = c.positions[kept.back()];
  EXPECT_NEAR(p.x(), x, 1e-4);
  EXPECT_NEAR(p.y(), y, 1e-4);
  EXPECT_NEAR(p.z(), z, 1e-4);
}

}  // namespace

TEST(Filters, PclUnitTestNumbersOnBunny) {
  SLAMPOST_REQUIRE_DATA("scans/bun0.pcd");
  const PointCloud c = io::read_cloud(test::data_file("scans/bun0.pcd")).cloud;
  ASSERT_EQ(c.size(), 397u);
  filters::StatisticalParams sp;
  sp.k = 50;
  sp.std_mul = 1.0;
  const auto s = filters::statistical_outlier_removal(c, sp);
  ASSERT_EQ(s.kept.size(), 352u);
  expect_last_kept(c, s.kept, -0.034667, 0.15131, -0.00071029);
  EXPECT_NEAR(s.mean, 0.02443606, 1e-8);
  EXPECT_NEAR(s.stddev, 0.00433576, 1e-8);
  EXPECT_NEAR(s.threshold, 0.02877182, 1e-8);
  sp.negative = true;
  const auto neg = filters::statistical_outlier_removal(c, sp);
  ASSERT_EQ(neg.kept.size(), 45u);
  EXPECT_EQ(neg.kept, s.removed);
  expect_last_kept(c, neg.kept, -0.07793, 0.17516, -0.0444);

  filters::RadiusParams rp;
  rp.radius = 0.02;
  rp.min_neighbors = 14;
  const auto r = filters::radius_outlier_removal(c, rp);
  ASSERT_EQ(r.kept.size(), 307u);
  expect_last_kept(c, r.kept, -0.077893, 0.16039, -0.021299);
  rp.min_neighbors = 15;
  EXPECT_EQ(filters::radius_outlier_removal(c, rp).kept.size(), 274u);
}

TEST(Filters, MatchBruteForceAndAreThreadDeterministic) {
  PointCloud c = test::noisy_planes(1500, 0.003, 0.05, 3);
  for (int i = 0; i < 20; ++i)
    c.positions.push_back(c.positions[static_cast<std::size_t>(i * 7)]);  // exact duplicates
  c.attributes.clear();
  for (int k : {1, 5, 50}) {
    for (double h : {-0.5, 0.0, 1.0, 2.5}) {
      double thr = 0;
      const auto want = sor_oracle(c, k, h, &thr);
      filters::StatisticalParams sp;
      sp.k = k;
      sp.std_mul = h;
      sp.parallel = Parallel{1};
      const auto a = filters::statistical_outlier_removal(c, sp);
      sp.parallel = Parallel{2};
      const auto b = filters::statistical_outlier_removal(c, sp);
      EXPECT_EQ(a.kept, want) << "k=" << k << " h=" << h;
      EXPECT_NEAR(a.threshold, thr, 1e-12);
      EXPECT_EQ(a.kept, b.kept);
      EXPECT_EQ(a.mean_distances, b.mean_distances);
      EXPECT_EQ(a.threshold, b.threshold);
      EXPECT_EQ(a.kept.size() + a.removed.size(), c.size());
    }
  }
  for (double r : {0.01, 0.03, 0.1}) {
    for (int b : {0, 1, 4, 15}) {
      filters::RadiusParams rp;
      rp.radius = r;
      rp.min_neighbors = b;
      rp.parallel = Parallel{1};
      const auto x = filters::radius_outlier_removal(c, rp);
      rp.parallel = Parallel{2};
      const auto y = filters::radius_outlier_removal(c, rp);
      EXPECT_EQ(x.kept, ror_oracle(c, r, b)) << "r=" << r << " b=" << b;
      EXPECT_EQ(x.kept, y.kept);
    }
  }
}

TEST(Filters, TinyCloudsUseTheNeighboursThatExist) {
  PointCloud c;
  c.positions = {{0, 0, 0}, {1, 0, 0}, {0, 3, 0}};
  filters::StatisticalParams sp;
  sp.k = 50;
  const auto r = filters::statistical_outlier_removal(c, sp);
  EXPECT_NEAR(r.mean_distances[0], (1.0 + 3.0) / 2.0, 1e-12);
  EXPECT_EQ(r.kept, sor_oracle(c, 50, 1.0));
  PointCloud one;
  one.positions = {{1, 2, 3}};
  EXPECT_EQ(filters::statistical_outlier_removal(one, sp).kept.size(), 1u);
  EXPECT_TRUE(filters::statistical_outlier_removal(PointCloud{}, sp).kept.empty());
}

TEST(Filters, BadParameters) {
  PointCloud c = test::random_cloud(10, 1);
  filters::StatisticalParams sp;
  sp.k = 0;
  EXPECT_THROW(filters::statistical_outlier_removal(c, sp), ParameterError);
  sp.k = 5;
  sp.std_mul = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(filters::statistical_outlier_removal(c, sp), ParameterError);
  filters::RadiusParams rp;
  rp.radius = -1;
  EXPECT_THROW(filters::radius_outlier_removal(c, rp), ParameterError);
  rp.radius = 0.1;
  rp.min_neighbors = -2;
  EXPECT_THROW(filters::radius_outlier_removal(c, rp), ParameterError);
}

TEST(Filters, SharedPassesAnswerTheFilters) {
  PointCloud c = test::random_cloud(3000, 7);
  for (int i = 0; i < 10; ++i)
    c.positions.push_back(c.positions[static_cast<std::size_t>(i * 11)]);  // exact duplicates
  c.attributes.clear();
  filters::StatisticalScoreParams sc;
  sc.k = 8;
  sc.parallel = Parallel{2};
  const filters::StatisticalScores s = filters::statistical_scores(c, sc);
  for (double h : {-0.5, 0.0, 1.0, 3.0}) {
    filters::StatisticalParams sp;
    sp.k = 8;
    sp.std_mul = h;
    const auto ref = filters::statistical_outlier_removal(c, sp);
    EXPECT_EQ(s.mean_distances, ref.mean_distances);
    EXPECT_EQ(s.threshold(h), ref.threshold);
    EXPECT_EQ(s.inliers(h), ref.kept) << "h=" << h;
  }
  filters::RadiusNeighborParams np;
  np.max_radius = 0.1;
  np.max_neighbors = 6;
  np.parallel = Parallel{2};
  const filters::RadiusNeighbors t = filters::radius_neighbors(c, np);
  for (double r : {0.02, 0.05, 0.1})
    for (int b : {0, 1, 3, 6}) {
      filters::RadiusParams rp;
      rp.radius = r;
      rp.min_neighbors = b;
      const auto ref = filters::radius_outlier_removal(c, rp);
      EXPECT_EQ(t.inliers(r, b), ref.kept) << "r=" << r << " b=" << b;
      for (std::size_t i = 0; i < c.size(); i += 37)  // the point is not its own neighbour
        EXPECT_EQ(std::min<std::size_t>(t.count(i, r), static_cast<std::size_t>(b)),
                  ref.neighbor_counts[i]);
    }
  EXPECT_THROW(t.inliers(0.2, 1), ParameterError);
  EXPECT_THROW(t.inliers(0.05, 7), ParameterError);
  sc.k = 0;
  EXPECT_THROW(filters::statistical_scores(c, sc), ParameterError);
  np.max_radius = std::numeric_limits<double>::infinity();
  EXPECT_THROW(filters::radius_neighbors(c, np), ParameterError);
  EXPECT_TRUE(filters::statistical_scores(PointCloud{}, filters::StatisticalScoreParams{})
                  .mean_distances.empty());
}

TEST(Shapes, DeterministicPerSeedAndLabelled) {
  sim::ShapeParams p;
  p.points = 1000;
  p.noise = 0.01;
  p.outlier_fraction = 0.1;
  const PointCloud a = sim::sample_shape(p), b = sim::sample_shape(p);
  EXPECT_EQ(a.positions, b.positions);
  ASSERT_EQ(a.size(), 1100u);
  const Attribute* lab = a.find_attribute("is_outlier");
  ASSERT_NE(lab, nullptr);
  double on_sphere = 0;
  for (std::size_t i = 0; i < 1000; ++i)
    on_sphere = std::max(on_sphere, std::abs(a.positions[i].cast<double>().norm() - 1.0));
  EXPECT_LT(on_sphere, 0.06);  // 6 sigma
  EXPECT_EQ(lab->values[999], 0.0);
  EXPECT_EQ(lab->values[1000], 1.0);
  p.seed = 2;
  EXPECT_NE(sim::sample_shape(p).positions, a.positions);
}

TEST(Filters, DuplicateMergeFiltersUniquePositions) {
  PointCloud c = test::random_cloud(400, 9);
  for (int i = 0; i < 60; ++i)
    c.positions.push_back(
        c.positions[static_cast<std::size_t>(i % 5)]);  // 12 copies each of 5 points
  const auto rep = filters::duplicate_representatives(c);
  EXPECT_EQ(rep[400], 0u);
  EXPECT_EQ(rep[3], 3u);
  PointCloud u;
  u.positions.assign(c.positions.begin(), c.positions.begin() + 400);
  filters::StatisticalParams sp;
  sp.k = 10;
  sp.duplicates = filters::Duplicates::Merge;
  const auto m = filters::statistical_outlier_removal(c, sp);
  sp.duplicates = filters::Duplicates::Keep;
  const auto want = filters::statistical_outlier_removal(u, sp);
  EXPECT_EQ(m.kept, want.kept);
  EXPECT_EQ(m.merged.size(), 60u);
  EXPECT_EQ(m.kept.size() + m.removed.size(), c.size());
  EXPECT_EQ(m.mean_distances[400], m.mean_distances[0]);
  EXPECT_NEAR(m.threshold, want.threshold, 0);
  // With Keep the copies (mean distance ~0 for their first neighbours) distort the statistics.
  const auto k = filters::statistical_outlier_removal(c, sp);
  EXPECT_NE(k.threshold, want.threshold);
  filters::RadiusParams rp;
  rp.radius = 0.05;
  rp.min_neighbors = 3;
  rp.duplicates = filters::Duplicates::Merge;
  const auto rm = filters::radius_outlier_removal(c, rp);
  rp.duplicates = filters::Duplicates::Keep;
  EXPECT_EQ(rm.kept, filters::radius_outlier_removal(u, rp).kept);
}

TEST(Filters, VslamFilters) {
  PointCloud c = test::random_cloud(3000, 4, 10.f);
  auto& obs = c.add_attribute("observations", ScalarType::Int32);
  for (std::size_t i = 0; i < c.size(); ++i) obs.values[i] = static_cast<double>(i % 5);
  filters::ObservationParams op;
  op.min_observations = 3;
  const auto o = filters::observation_filter(c, op);
  EXPECT_EQ(o.kept.size(), 1200u);
  op.attribute = "nope";
  EXPECT_THROW(filters::observation_filter(c, op), InputError);

  Trajectory t;
  for (int i = 0; i < 30; ++i) t.push_back(i, {0.3 * i, 5.0, 5.0}, Eigen::Quaterniond::Identity());
  filters::TrajectoryDistanceParams tp;
  tp.max_distance = 2.0;
  tp.parallel = Parallel{2};
  const auto r = filters::trajectory_distance_filter(c, t, tp);
  std::vector<std::uint32_t> want;
  for (std::size_t i = 0; i < c.size(); ++i) {
    double best = 1e300;
    for (const auto& p : t.positions)
      best =
          std::min(best, (c.positions[i].cast<double>() - p.cast<float>().cast<double>()).norm());
    EXPECT_NEAR(r.distances[i], best, 1e-12);
    if (best <= 2.0) want.push_back(static_cast<std::uint32_t>(i));
  }
  EXPECT_EQ(r.kept, want);
  EXPECT_THROW(filters::trajectory_distance_filter(c, Trajectory{}, tp), InputError);
  tp.max_distance = -1;
  EXPECT_THROW(filters::trajectory_distance_filter(c, t, tp), ParameterError);

  auto& kf = c.add_attribute("first_keyframe", ScalarType::Int32);
  for (std::size_t i = 0; i < c.size(); ++i) kf.values[i] = static_cast<double>(i % 30);
  filters::ViewingDistanceParams vp;
  vp.max_distance = 4.0;
  const auto v = filters::viewing_distance_filter(c, t, vp);
  for (auto i : v.kept)
    EXPECT_LE((c.positions[i].cast<double>() - t.positions[i % 30]).norm(), 4.0);
  for (auto i : v.removed)
    EXPECT_GT((c.positions[i].cast<double>() - t.positions[i % 30]).norm(), 4.0);
  c.find_attribute("first_keyframe")->values[7] = 30;
  EXPECT_THROW(filters::viewing_distance_filter(c, t, vp), InputError);
}

/// Brute force: plain distance from q to the polyline through `t` (a point for one pose).
static double polyline_distance(const Eigen::Vector3d& q, const Trajectory& t) {
  double best = std::numeric_limits<double>::infinity();
  if (t.size() == 1) return (q - t.positions[0]).norm();
  for (std::size_t s = 0; s + 1 < t.size(); ++s) {
    const Eigen::Vector3d a = t.positions[s], ab = t.positions[s + 1] - a;
    const double L2 = ab.squaredNorm();
    const double u = L2 > 0 ? std::clamp((q - a).dot(ab) / L2, 0.0, 1.0) : 0.0;
    best = std::min(best, (q - (a + u * ab)).norm());
  }
  return best;
}

TEST(Filters, TrajectoryClearanceMatchesBruteForce) {
  PointCloud c = test::random_cloud(6000, 9, 10.f);
  // A winding path with one repeated pose (a zero-length segment) and one long jump.
  Trajectory t;
  for (int i = 0; i < 40; ++i)
    t.push_back(i, {0.25 * i, 5.0 + 2.0 * std::sin(0.3 * i), 5.0 + std::cos(0.2 * i)},
                Eigen::Quaterniond::Identity());
  t.push_back(40, t.positions.back(), Eigen::Quaterniond::Identity());
  t.push_back(41, {9.5, 9.5, 1.0}, Eigen::Quaterniond::Identity());
  for (const double clearance : {0.0, 0.4, 1.5}) {
    for (int threads : {1, 2}) {
      filters::TrajectoryClearanceParams p;
      p.clearance = clearance;
      p.parallel = Parallel{threads};
      const auto r = filters::trajectory_clearance_filter(c, t, p);
      std::vector<std::uint32_t> want;
      for (std::size_t i = 0; i < c.size(); ++i) {
        const double d = polyline_distance(c.positions[i].cast<double>(), t);
        if (d < clearance) {
          EXPECT_NEAR(r.distances[i], d, 1e-9);
        } else {
          EXPECT_TRUE(std::isinf(r.distances[i]));
        }
        if (d < clearance) want.push_back(static_cast<std::uint32_t>(i));
      }
      EXPECT_EQ(r.removed, want) << "clearance " << clearance;
      EXPECT_EQ(r.kept.size() + r.removed.size(), c.size());
      if (clearance == 1.5) {
        EXPECT_GT(want.size(), 100u);
      }
    }
  }
  // One pose: a ball.
  Trajectory one;
  one.push_back(0, {5, 5, 5}, Eigen::Quaterniond::Identity());
  filters::TrajectoryClearanceParams p;
  p.clearance = 2.0;
  for (const auto i : filters::trajectory_clearance_filter(c, one, p).removed)
    EXPECT_LT((c.positions[i].cast<double>() - Eigen::Vector3d(5, 5, 5)).norm(), 2.0);
  EXPECT_THROW(filters::trajectory_clearance_filter(c, Trajectory{}, p), InputError);
  p.clearance = -1;
  EXPECT_THROW(filters::trajectory_clearance_filter(c, t, p), ParameterError);
  p.clearance = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(filters::trajectory_clearance_filter(c, t, p), ParameterError);
}

TEST(Filters, FarAndHugeOutliersStayExactAndFast) {
  PointCloud c = test::random_cloud(20000, 8, 10.f);
  c.positions.push_back({1e5f, 0, 0});   // one far outlier must not stretch the grid's cells
  c.positions.push_back({3e38f, 0, 0});  // and huge finite coordinates must not overflow
  c.positions.push_back({-3e38f, 0, 0});
  filters::StatisticalParams sp;
  sp.k = 10;
  const auto r = filters::statistical_outlier_removal(c, sp);
  PointCloud u;
  u.positions.assign(c.positions.begin(), c.positions.begin() + 300);
  u.positions.push_back({1e5f, 0, 0});
  u.positions.push_back({3e38f, 0, 0});
  EXPECT_EQ(filters::statistical_outlier_removal(u, sp).kept, sor_oracle(u, 10, 1.0));
  // The two huge points dominate the statistics (PCL semantics): they, at least, are removed.
  for (std::size_t i = 20001; i < 20003; ++i)
    EXPECT_TRUE(
        std::binary_search(r.removed.begin(), r.removed.end(), static_cast<std::uint32_t>(i)));
  filters::RadiusParams rp;
  rp.radius = 0.5;
  rp.min_neighbors = 2;
  EXPECT_EQ(filters::radius_outlier_removal(u, rp).kept, ror_oracle(u, 0.5, 2));
}

// Clouds large enough for every stage of the statistical filter: the k-NN radius estimated on
// a hashed subsample, the cell-grid kernel, and the kd-tree fallback for sparse outliers (over
// the grid's sorted copy), or the plain kd-tree path when coordinates are huge. The mean
// distances must match an independent kd-tree oracle; the summation order may differ, so to
// within 1e-12 relative.
TEST(Filters, LargeCloudsMatchKdTreeOracleOnEveryPath) {
  PointCloud c = planes_with_outliers(38000, 11);
  for (int i = 0; i < 200; ++i)
    c.positions.push_back(c.positions[static_cast<std::size_t>(i * 31)]);
  const search::KdTree tree(c);
  for (int k : {8, 30, 50}) {
    const std::vector<double> want = kdtree_mean_distances(c, tree, k);
    for (int variant = 0; variant < 2; ++variant) {
      PointCloud v = c;
      std::vector<double> w = want;
      if (variant == 1) {
        // A point at 2e20 forces the plain path; it changes no other point's neighbours.
        const Eigen::Vector3f far(2e20f, 0.f, 0.f);
        std::vector<double> all;
        for (const auto& q : c.positions)
          all.push_back(std::sqrt((far.cast<double>() - q.cast<double>()).squaredNorm()));
        std::sort(all.begin(), all.end());
        double s = 0;
        for (int j = 0; j < k; ++j) s += all[static_cast<std::size_t>(j)];
        v.positions.push_back(far);
        w.push_back(s / static_cast<double>(k));
      }
      filters::StatisticalParams sp;
      sp.k = k;
      sp.parallel = Parallel{1};
      const auto a = filters::statistical_outlier_removal(v, sp);
      sp.parallel = Parallel{2};
      const auto b = filters::statistical_outlier_removal(v, sp);
      ASSERT_EQ(a.mean_distances.size(), v.size());
      EXPECT_EQ(count_off(a.mean_distances, w), 0u) << "variant " << variant << " k=" << k;
      EXPECT_EQ(a.mean_distances, b.mean_distances);
      EXPECT_EQ(a.kept, b.kept);
    }
  }
}

// Ties everywhere: on a lattice (quarter units, exact in float and double) many neighbours share
// each distance, so the (k+1)-th smallest sits inside a run of equal values, on either side of
// the kernel's pivot (the previous query's (k+1)-th distance, often exactly equal here). Half
// the clouds add uniform points so that the pivots also miss. Against the kd-tree oracle.
TEST(Filters, StatisticalLatticeTiesMatchKdTreeOracle) {
  for (int mixed = 0; mixed < 2; ++mixed) {
    PointCloud c;
    for (int z = 0; z < 24; ++z)
      for (int y = 0; y < 24; ++y)
        for (int x = 0; x < 24; ++x)
          c.positions.emplace_back(0.25f * static_cast<float>(x), 0.25f * static_cast<float>(y),
                                   0.25f * static_cast<float>(z));
    if (mixed) {
      const PointCloud u = test::random_cloud(6000, 17, 6.0f);
      c.positions.insert(c.positions.end(), u.positions.begin(), u.positions.end());
    }
    const search::KdTree tree(c);
    for (int k : {6, 18, 26, 50}) {
      filters::StatisticalParams sp;
      sp.k = k;
      sp.parallel = Parallel{1};
      const auto a = filters::statistical_outlier_removal(c, sp);
      sp.parallel = Parallel{2};
      const auto b = filters::statistical_outlier_removal(c, sp);
      EXPECT_EQ(count_off(a.mean_distances, kdtree_mean_distances(c, tree, k)), 0u)
          << "mixed " << mixed << " k=" << k;
      EXPECT_EQ(a.mean_distances, b.mean_distances);
      EXPECT_EQ(a.kept, b.kept);
    }
  }
}

// Scale invariance down to denormal float distances: the planes cloud scaled by 2^-70 (exact in
// float) has squared distances around 1e-46, below the smallest float, where the kd-tree's
// float pruning and the kernels' float pre-filters see zeros. Exact double distances scale by
// 2^-70 exactly, so every mean distance must be 2^-70 times the unscaled one (up to the order
// of its sum, which the pre-filters may change) and the kept sets must be the same.
TEST(Filters, StatisticalIsExactAtDenormalScales) {
  const PointCloud c = planes_with_outliers(20000, 13);
  PointCloud tiny = c;
  const float s = std::ldexp(1.0f, -70);
  for (auto& q : tiny.positions) q *= s;
  filters::StatisticalParams sp;
  sp.k = 30;
  sp.parallel = Parallel{2};
  const auto a = filters::statistical_outlier_removal(c, sp);
  const auto b = filters::statistical_outlier_removal(tiny, sp);
  ASSERT_EQ(a.mean_distances.size(), b.mean_distances.size());
  std::size_t bad = 0;
  for (std::size_t i = 0; i < a.mean_distances.size(); ++i)
    bad += !(std::abs(std::ldexp(b.mean_distances[i], 70) - a.mean_distances[i]) <=
             1e-12 * a.mean_distances[i]);
  EXPECT_EQ(bad, 0u);
  EXPECT_EQ(a.kept, b.kept);
}

// Many exact duplicates: blocks full of equal distances (the selection's equal-values split)
// and a kernel threshold of 0 must still give PCL's semantics, as the brute-force oracle.
TEST(Filters, HeavyDuplicatesMatchBruteForce) {
  PointCloud c = test::random_cloud(1500, 5, 1.0f);
  for (int i = 0; i < 3000; ++i) c.positions.push_back({0.5f, 0.5f, 0.5f});
  for (int i = 0; i < 300; ++i) c.positions.push_back(c.positions[static_cast<std::size_t>(i)]);
  for (int k : {10, 50}) {
    filters::StatisticalParams sp;
    sp.k = k;
    sp.parallel = Parallel{2};
    EXPECT_EQ(filters::statistical_outlier_removal(c, sp).kept, sor_oracle(c, k, 1.0)) << "k=" << k;
  }
}

// The issue-21 case: a real-size cloud plus 52,744 copies of one point (vSLAM maps have such
// clusters). The grid's cells would make the pass quadratic (8 s on office1 + zeros); the filter
// takes the kd-tree path, which indexes each position once. Checked against brute force on a
// sample of points, in and out of the cluster.
TEST(Filters, LargeIdenticalClusterIsFastAndExact) {
  PointCloud c = planes_with_outliers(100000, 21);
  c.positions.resize(c.size() + 52744, Eigen::Vector3f::Zero());
  filters::StatisticalParams sp;
  sp.k = 50;
  sp.parallel = Parallel{2};
  const double t0 = test::cpu_seconds();
  const auto r = filters::statistical_outlier_removal(c, sp);
  EXPECT_LT(test::cpu_seconds() - t0, test::time_bound(20.0));
  for (std::size_t i : {0u, 777u, 99999u, 105000u, 110000u, 152743u}) {
    std::vector<double> d;
    for (std::size_t j = 0; j < c.size(); ++j)
      if (j != i)
        d.push_back((c.positions[i].cast<double>() - c.positions[j].cast<double>()).squaredNorm());
    std::partial_sort(d.begin(), d.begin() + 50, d.end());
    double s = 0;
    for (int j = 0; j < 50; ++j) s += std::sqrt(d[static_cast<std::size_t>(j)]);
    EXPECT_NEAR(r.mean_distances[i], s / 50.0, 1e-12 * std::max(1.0, s / 50.0)) << i;
  }
}

// Label scores against a hand count (the filter commands, process and the sweep share them).
TEST(Filters, LabelScoresCountTheRemovedLabelledOutliers) {
  PointCloud c;
  for (int i = 0; i < 10; ++i) c.positions.emplace_back(static_cast<float>(i), 0.f, 0.f);
  EXPECT_FALSE(filters::score_removal(c, std::vector<std::uint32_t>{1, 2}).labelled);
  EXPECT_EQ(filters::count_labelled(c), 0u);
  Attribute& a = c.add_attribute("is_outlier", ScalarType::UInt8);
  for (int i : {1, 4, 7}) a.values[static_cast<std::size_t>(i)] = 1;
  const std::vector<std::uint32_t> removed{1, 2, 7, 9};
  const filters::LabelScores s = filters::score_removal(c, removed);
  EXPECT_TRUE(s.labelled);
  EXPECT_EQ(s.outliers, 3u);
  EXPECT_EQ(s.removed, 4u);
  EXPECT_EQ(s.removed_outliers, 2u);
  EXPECT_DOUBLE_EQ(s.precision, 0.5);
  EXPECT_DOUBLE_EQ(s.recall, 2.0 / 3.0);
  const filters::LabelScores none = filters::score_removal(c, std::vector<std::uint32_t>{});
  EXPECT_DOUBLE_EQ(none.precision, 1.0);
  EXPECT_DOUBLE_EQ(none.recall, 0.0);
  EXPECT_EQ(filters::count_labelled(c, removed), 2u);
}
