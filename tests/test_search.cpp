#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "../src/search/float_bound.hpp"
#include "slampost/core/error.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/search/kdtree.hpp"
#include "test_util.hpp"

using namespace slampost;
using search::KdTree;

namespace {

// The oracle: all points sorted by (squared distance computed exactly as the index does it,
// index).
std::vector<std::pair<double, std::uint32_t>> brute(const PointCloud& c, const Eigen::Vector3f& q) {
  std::vector<std::pair<double, std::uint32_t>> all(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) {
    double d = 0;
    for (int k = 0; k < 3; ++k) {
      const double diff = static_cast<double>(q[k]) - static_cast<double>(c.positions[i][k]);
      d += diff * diff;
    }
    all[i] = {d, static_cast<std::uint32_t>(i)};
  }
  std::sort(all.begin(), all.end());
  return all;
}

PointCloud make(const std::string& kind, std::size_t n, std::uint64_t seed) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::normal_distribution<float> nd(0.f, 0.01f);
  PointCloud c;
  if (kind == "uniform") return test::random_cloud(n, seed);
  if (kind == "clustered") {
    std::vector<Eigen::Vector3f> centres(8);
    for (auto& ce : centres) ce = {u(g), u(g), u(g)};
    for (std::size_t i = 0; i < n; ++i)
      c.positions.push_back(centres[i % 8] + Eigen::Vector3f(nd(g), nd(g), nd(g)));
  } else if (kind == "duplicates") {
    // Few distinct positions, many copies: exercises tie-breaking by index.
    std::vector<Eigen::Vector3f> base(n / 20 + 1);
    for (auto& b : base)
      b = {std::round(u(g) * 4) / 4, std::round(u(g) * 4) / 4, std::round(u(g) * 4) / 4};
    for (std::size_t i = 0; i < n; ++i) c.positions.push_back(base[g() % base.size()]);
  } else if (kind == "big_clusters") {
    // vSLAM maps: a few positions repeated hundreds of times among ordinary points (the tree
    // indexes each position once and expands its members).
    c = test::random_cloud(n, seed);
    for (std::size_t i = 0; i < n; ++i)
      if (i % 3 == 0)
        c.positions[i] =
            (i % 2) ? Eigen::Vector3f(0.25f, 0.25f, 0.25f) : Eigen::Vector3f(0.5f, 0.5f, 0.5f);
    if (n > 1) c.positions[n - 1] = {0.25f, 0.25f, 0.25f};
  } else if (kind == "one_position") {
    c.positions.assign(n, Eigen::Vector3f(1.f, 2.f, 3.f));
  } else if (kind == "far_outliers") {
    c = test::random_cloud(n, seed);
    for (std::size_t i = 0; i < n / 50 + 1; ++i)
      c.positions[i * 37 % n] = {u(g) * 1e4f, -u(g) * 1e4f, 5e3f};
  } else if (kind == "grid") {
    // Lattice points: many exact distance ties between distinct points.
    const int s = static_cast<int>(std::cbrt(static_cast<double>(n))) + 1;
    for (std::size_t i = 0; i < n; ++i)
      c.positions.emplace_back(static_cast<float>(i % s), static_cast<float>((i / s) % s),
                               static_cast<float>(i / (s * s)));
  }
  return c;
}

class SearchVsBruteForce : public ::testing::TestWithParam<std::string> {};

TEST_P(SearchVsBruteForce, KnnAndRadius) {
  for (std::size_t n : {1u, 3u, 40u, 1500u}) {
    const PointCloud c = make(GetParam(), n, 11 + n);
    const KdTree tree(c);
    std::vector<Eigen::Vector3f> queries(
        c.positions.begin(),
        c.positions.begin() + static_cast<std::ptrdiff_t>(std::min<std::size_t>(n, 200)));
    queries.push_back({0.5f, 0.5f, 0.5f});
    queries.push_back({-3.f, 7.f, 1e3f});
    for (std::size_t k : {1u, 2u, 5u, 10u, 50u}) {
      const search::KnnResult r1 = search::knn_batch(tree, queries, k, Parallel{1});
      const search::KnnResult r2 = search::knn_batch(tree, queries, k, Parallel{2});
      ASSERT_EQ(r1.indices, r2.indices);
      ASSERT_EQ(r1.sq_dists, r2.sq_dists);
      for (std::size_t q = 0; q < queries.size(); ++q) {
        const auto want = brute(c, queries[q]);
        const std::size_t m = std::min(k, n);
        ASSERT_EQ(r1.counts[q], m);
        std::uint32_t ni = 0;
        double nd = 0;
        ASSERT_TRUE(tree.nearest(queries[q], &ni, &nd));
        ASSERT_EQ(ni, want[0].second) << GetParam() << " n=" << n << " q=" << q;
        ASSERT_EQ(nd, want[0].first);
        for (std::size_t j = 0; j < m; ++j) {
          ASSERT_EQ(r1.indices[q * k + j], want[j].second)
              << GetParam() << " n=" << n << " k=" << k << " q=" << q << " j=" << j;
          ASSERT_EQ(r1.sq_dists[q * k + j], want[j].first);
        }
      }
      // Self queries exclude exactly the query index.
      const search::KnnResult s = search::knn_self(tree, k, {true, Parallel{2}});
      for (std::size_t q = 0; q < std::min<std::size_t>(n, 100); ++q) {
        auto want = brute(c, c.positions[q]);
        want.erase(std::find_if(want.begin(), want.end(), [&](auto& p) { return p.second == q; }));
        ASSERT_EQ(s.counts[q], std::min(k, n - 1));
        for (std::size_t j = 0; j < s.counts[q]; ++j)
          ASSERT_EQ(s.indices[q * k + j], want[j].second);
      }
    }
    const double scale = GetParam() == "grid" ? 10.0 : 1.0;
    for (double r : {0.0, 0.01, 0.05, 0.2}) {
      const double rr = r * scale;
      const search::RadiusResult a = search::radius_batch(tree, queries, rr, Parallel{1});
      const search::RadiusResult b = search::radius_batch(tree, queries, rr, Parallel{2});
      ASSERT_EQ(a.indices, b.indices);
      ASSERT_EQ(a.offsets, b.offsets);
      for (std::size_t q = 0; q < queries.size(); ++q) {
        const auto want = brute(c, queries[q]);
        std::vector<std::uint32_t> wi;
        for (auto& [d, i] : want)
          if (d <= rr * rr) wi.push_back(i);
        const auto got = a.row_indices(q);
        ASSERT_EQ(std::vector<std::uint32_t>(got.begin(), got.end()), wi)
            << GetParam() << " n=" << n << " r=" << rr;
        ASSERT_EQ(tree.radius_count(queries[q], rr), wi.size());
        ASSERT_EQ(tree.radius_count(queries[q], rr, 3), std::min<std::size_t>(wi.size(), 3));
      }
    }
  }
}

TEST_P(SearchVsBruteForce, NearestWhereWithMasks) {
  for (std::size_t n : {1u, 40u, 1500u}) {
    const PointCloud c = make(GetParam(), n, 5 + n);
    const KdTree tree(c);
    std::mt19937_64 g(n);
    for (int pattern = 0; pattern < 3; ++pattern) {
      std::vector<char> keep(n);
      for (std::size_t i = 0; i < n; ++i)
        keep[i] = pattern == 0 ? 1 : pattern == 1 ? (g() % 4 == 0) : (i % 2);
      for (std::size_t q = 0; q < std::min<std::size_t>(n, 150); ++q) {
        std::uint32_t idx = 0;
        double d2 = 0;
        const bool found = tree.nearest_where(c.positions[q], keep, &idx, &d2);
        const auto all = brute(c, c.positions[q]);
        const auto want =
            std::find_if(all.begin(), all.end(), [&](auto& p) { return keep[p.second] != 0; });
        ASSERT_EQ(found, want != all.end());
        if (found) {
          ASSERT_EQ(idx, want->second) << GetParam() << " n=" << n << " q=" << q;
          ASSERT_EQ(d2, want->first);
        }
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Clouds, SearchVsBruteForce,
                         ::testing::Values("uniform", "clustered", "duplicates", "big_clusters",
                                           "one_position", "far_outliers", "grid"));

// Clusters of identical points used to make every search visit the whole cluster (all tie at
// one distance): 40,000 copies took minutes. Now each position is indexed once; the results are
// the brute force's (checked on a sample) and the self k-NN of 60,000 points finishes at once.
TEST(Search, LargeClustersOfIdenticalPointsAreLinear) {
  PointCloud c = test::random_cloud(20000, 3);
  c.positions.resize(60000, Eigen::Vector3f(0.5f, 0.5f, 0.5f));
  const KdTree tree(c);
  const double t0 = test::cpu_seconds();
  const search::KnnResult s = search::knn_self(tree, 10, {true, Parallel{2}});
  EXPECT_LT(test::cpu_seconds() - t0, test::time_bound(20.0));
  for (std::size_t q : {0u, 19999u, 20000u, 45000u, 59999u}) {
    auto want = brute(c, c.positions[q]);
    want.erase(std::find_if(want.begin(), want.end(), [&](auto& p) { return p.second == q; }));
    ASSERT_EQ(s.counts[q], 10u);
    for (std::size_t j = 0; j < 10; ++j) {
      ASSERT_EQ(s.indices[q * 10 + j], want[j].second) << q;
      ASSERT_EQ(s.sq_dists[q * 10 + j], want[j].first);
    }
  }
  EXPECT_EQ(tree.radius_count(c.positions[30000], 0.0), 40000u);
  EXPECT_EQ(tree.radius_count(c.positions[30000], 0.0, 7), 7u);
}

}  // namespace

// The pruning bound steps one float up by its bit pattern: the same float std::nextafter gives,
// at zero, in the subnormal and normal ranges, at the top of the finite range and at infinity.
TEST(Search, WidenedFloatBoundIsTheNextFloatUp) {
  auto reference = [](double d2) {
    return std::max(std::nextafter(static_cast<float>(d2 * (1.0 + 1e-5)),
                                   std::numeric_limits<float>::infinity()),
                    1e-38f);
  };
  std::vector<double> values = {0.0,
                                1e-320,
                                1e-45,
                                1e-40,
                                1e-38,
                                1e-30,
                                1.0,
                                2.0,
                                3.0e38,
                                3.4028234e38,
                                1e39,
                                1e300,
                                std::numeric_limits<double>::max(),
                                std::numeric_limits<double>::infinity()};
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> e(-60.0, 60.0);
  for (int i = 0; i < 100000; ++i) values.push_back(std::pow(10.0, e(g)));
  for (double v : values) {
    const float got = slampost::search::detail::widen_float_bound(v), want = reference(v);
    ASSERT_EQ(std::bit_cast<std::uint32_t>(got), std::bit_cast<std::uint32_t>(want)) << v;
  }
}

TEST(Search, InclusiveRadiusBoundary) {
  PointCloud c;
  c.positions = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}};
  const KdTree tree(c);
  std::vector<std::uint32_t> idx;
  std::vector<double> d;
  tree.radius({0, 0, 0}, 1.0, idx, d);
  EXPECT_EQ(idx, (std::vector<std::uint32_t>{0, 1}));
  EXPECT_EQ(d, (std::vector<double>{0.0, 1.0}));
  EXPECT_THROW(tree.radius({0, 0, 0}, -1.0, idx, d), ParameterError);
  EXPECT_THROW(tree.radius({0, 0, 0}, std::nan(""), idx, d), ParameterError);
}

TEST(Search, EmptyCloud) {
  PointCloud c;
  const KdTree tree(c);
  std::uint32_t i;
  double d;
  EXPECT_EQ(tree.knn({0, 0, 0}, 5, &i, &d), 0u);
  EXPECT_FALSE(tree.nearest({0, 0, 0}, &i, &d));
  EXPECT_EQ(tree.radius_count({0, 0, 0}, 1.0), 0u);
  EXPECT_EQ(search::knn_self(tree, 3).queries(), 0u);
}

TEST(Search, HugeCoordinatesAreSearchedExactly) {
  // Squared float differences would overflow inside the tree: exhaustive search instead.
  PointCloud c;
  c.positions = {{0, 0, 0}, {1e20f, 0, 0}, {-3e38f, 0, 0}, {1, 0, 0}};
  const KdTree tree(c);
  std::uint32_t idx[4];
  double d[4];
  ASSERT_EQ(tree.knn({2e20f, 0, 0}, 4, idx, d), 4u);
  EXPECT_EQ(idx[0], 1u);
  EXPECT_EQ(idx[3], 2u);
  EXPECT_EQ(tree.radius_count({0, 0, 0}, 1.0), 2u);
}

// The cell grid's two-pass parallel sort: every point in the cell cell_of gives it, input order
// kept within a cell, and the same grid for any thread count. 200,000 points make several
// input chunks and buckets; a few far points are clamped into the border cells.
TEST(CellGrid, StableSortByCellForAnyThreadCount) {
  PointCloud c = test::random_cloud(200000, 21, 2.0f);
  for (int i = 0; i < 50; ++i) c.positions.push_back(c.positions[static_cast<std::size_t>(i * 13)]);
  c.positions.push_back({-50.f, 1.f, 1.f});
  c.positions.push_back({1.f, 80.f, -40.f});
  const Eigen::Vector3d lo(0, 0, 0), hi(2, 2, 2);
  const search::CellGrid a(c.positions, 0.021, 4 * c.size(), lo, hi, Parallel{1});
  const search::CellGrid b(c.positions, 0.021, 4 * c.size(), lo, hi, Parallel{2});
  ASSERT_EQ(a.cells(), b.cells());
  EXPECT_TRUE(std::equal(a.order.begin(), a.order.end(), b.order.begin(), b.order.end()));
  EXPECT_TRUE(std::equal(a.xs.begin(), a.xs.end(), b.xs.begin(), b.xs.end()));
  const auto d = a.dims();
  std::vector<char> seen(c.size(), 0);
  std::size_t total = 0;
  for (std::size_t cell = 0; cell < a.cells(); ++cell) {
    ASSERT_EQ(a.start(cell), b.start(cell));
    ASSERT_LE(a.start(cell), a.start(cell + 1));
    const auto ci = static_cast<std::int64_t>(cell);
    const std::array<std::int64_t, 3> want{ci % d[0], (ci / d[0]) % d[1], ci / (d[0] * d[1])};
    for (std::uint32_t s = a.start(cell); s < a.start(cell + 1); ++s) {
      const std::uint32_t i = a.order[s];
      ASSERT_LT(i, c.size());
      EXPECT_EQ(a.cell_of(c.positions[i]), want);
      EXPECT_EQ(Eigen::Vector3f(a.xs[s], a.ys[s], a.zs[s]), c.positions[i]);
      if (s > a.start(cell)) {
        EXPECT_LT(a.order[s - 1], i);
      }
      seen[i] = 1;
      ++total;
    }
  }
  EXPECT_EQ(total, c.size());
  EXPECT_EQ(std::count(seen.begin(), seen.end(), 1), static_cast<std::ptrdiff_t>(c.size()));
  // The block box gives the same clearance as block_clearance.
  const std::array<std::int64_t, 3> cc{40, 50, 60};
  const auto box = a.block_box(cc[0], cc[1], cc[2], 1);
  for (std::size_t i = 0; i < 2000; ++i) {
    const Eigen::Vector3f& p = c.positions[i * 97];
    EXPECT_EQ(box.clearance(p), a.block_clearance(p, cc[0], cc[1], cc[2], 1));
  }
}

// robust_bounds against sorting: the floor(q (m-1))-th and ceil((1-q)(m-1))-th smallest of
// each axis over the strided sample, on clouds where the fast path's subsample threshold holds
// (random), misleads (sorted coordinates, a few huge outliers, heavy ties) or is skipped (small).
TEST(CellGrid, RobustBoundsAreExactQuantiles) {
  auto oracle = [](const std::vector<Eigen::Vector3f>& p, double q) {
    const std::size_t n = p.size(), m = std::min<std::size_t>(n, 200000);
    const auto lo_i = static_cast<std::size_t>(std::floor(q * static_cast<double>(m - 1)));
    const auto hi_i = static_cast<std::size_t>(std::ceil((1.0 - q) * static_cast<double>(m - 1)));
    Eigen::Vector3d lo, hi;
    for (int a = 0; a < 3; ++a) {
      std::vector<float> v(m);
      for (std::size_t s = 0; s < m; ++s) v[s] = p[s * n / m][a];
      std::sort(v.begin(), v.end());
      lo[a] = v[lo_i];
      hi[a] = v[hi_i];
    }
    return std::pair{lo, hi};
  };
  std::vector<std::vector<Eigen::Vector3f>> clouds;
  clouds.push_back(test::random_cloud(300000, 5, 3.0f).positions);  // subsampled to 200k
  clouds.push_back(test::random_cloud(50000, 6, 1.0f).positions);
  clouds.push_back(test::random_cloud(1000, 7, 1.0f).positions);  // below the fast path
  std::vector<Eigen::Vector3f> sorted(100000);                    // strided sample = order
  for (std::size_t i = 0; i < sorted.size(); ++i)
    sorted[i] =
        Eigen::Vector3f(static_cast<float>(i), static_cast<float>(i % 7), -static_cast<float>(i));
  clouds.push_back(sorted);
  std::vector<Eigen::Vector3f> far = test::random_cloud(80000, 8, 1.0f).positions;
  for (std::size_t i = 0; i < far.size(); i += 500) far[i] = Eigen::Vector3f(1e9f, -1e9f, 1e9f);
  clouds.push_back(far);
  std::vector<Eigen::Vector3f> ties(90000, Eigen::Vector3f(1, 2, 3));  // all equal, then a few
  for (std::size_t i = 0; i < 30; ++i) ties[i * 3000] = Eigen::Vector3f(0, 5, 3);
  clouds.push_back(ties);
  // Extremes planted exactly where the subsample looks: its threshold then lies below the
  // wanted rank on both sides and the full selection must take over.
  std::vector<Eigen::Vector3f> planted = test::random_cloud(100000, 9, 1.0f).positions;
  for (std::size_t s = 0; s < 60; ++s)
    planted[s * planted.size() / 4096] = Eigen::Vector3f(-5.f - s, 5.f + s, 0.5f);
  for (std::size_t s = 60; s < 120; ++s)
    planted[s * planted.size() / 4096] = Eigen::Vector3f(5.f + s, -5.f - s, 0.5f);
  clouds.push_back(planted);
  for (const auto& p : clouds)
    for (const double q : {0.001, 0.0, 0.01, 0.2}) {
      const auto want = oracle(p, q);
      for (const int t : {1, 2}) {
        const auto got = search::robust_bounds(p, q, Parallel{t});
        EXPECT_EQ(got.first, want.first) << p.size() << " q " << q;
        EXPECT_EQ(got.second, want.second) << p.size() << " q " << q;
      }
    }
}

// Scale invariance down to denormal float distances: a cloud scaled by 2^-70 (exact in float)
// has squared distances around 1e-44, where float rounding is absolute and nanoflann's float
// bounds see zeros or a few denormal steps. The exact answers scale exactly: the same
// neighbours in the same order, squared distances times 2^-140, the same radius counts.
TEST(KdTree, ExactAtDenormalScales) {
  const PointCloud c = test::random_cloud(3000, 17, 1.0f);
  PointCloud tiny = c;
  for (auto& p : tiny.positions) p *= std::ldexp(1.0f, -70);
  const KdTree a(c), b(tiny);
  std::vector<std::uint32_t> ia(12), ib(12);
  std::vector<double> da(12), db(12);
  for (std::size_t i = 0; i < 300; ++i) {
    const std::size_t q = i * 10;
    ASSERT_EQ(a.knn(c.positions[q], 12, ia.data(), da.data()), 12u);
    ASSERT_EQ(b.knn(tiny.positions[q], 12, ib.data(), db.data()), 12u);
    EXPECT_EQ(ia, ib) << q;
    for (std::size_t j = 0; j < 12; ++j) EXPECT_EQ(db[j], std::ldexp(da[j], -140)) << q;
    EXPECT_EQ(a.radius_count(c.positions[q], 0.05),
              b.radius_count(tiny.positions[q], std::ldexp(0.05, -70)))
        << q;
  }
}
