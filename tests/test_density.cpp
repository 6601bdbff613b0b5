// Output density by target (upsample/density.hpp, an upsampler's target_spacing): added points
// only where the input is sparser than the target, at most the cap per cell, the same for any
// thread count; the stage parameter's values and errors; a dense input through an upsampler
// passes nearly unchanged while a sparse one is upsampled as before.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/upsample/density.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

PointCloud random_points(std::size_t n, double extent, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, static_cast<float>(extent));
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) c.positions.emplace_back(u(rng), u(rng), u(rng));
  return c;
}

/// A plane z = 0.01 sin(x) over [0, size]^2 sampled every `step`, jittered by a tenth of it.
PointCloud wavy_plane(double size, double step, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> j(-0.1 * step, 0.1 * step);
  PointCloud c;
  const int k = static_cast<int>(std::lround(size / step));
  for (int x = 0; x <= k; ++x)
    for (int y = 0; y <= k; ++y) {
      const double px = x * step + j(rng), py = y * step + j(rng);
      c.positions.emplace_back(px, py, 0.01 * std::sin(px));
    }
  return c;
}

}  // namespace

TEST(Density, AddedPointsNearAnExistingOneGoExactlyAsBruteForceSays) {
  const PointCloud added = random_points(3000, 1.0, 1), existing = random_points(500, 1.0, 2);
  const double t = 0.05;
  upsample::DensityParams p;
  p.spacing = t;
  p.existing = &existing;
  const upsample::DensityResult r = upsample::thin_to_spacing(added, p);
  std::vector<std::uint32_t> expected;
  for (std::size_t i = 0; i < added.size(); ++i) {
    bool near = false;
    for (const auto& e : existing.positions)
      near = near || (added.positions[i].cast<double>() - e.cast<double>()).norm() < t;
    if (!near) expected.push_back(static_cast<std::uint32_t>(i));
  }
  EXPECT_EQ(r.kept, expected);
  EXPECT_EQ(r.near_existing, added.size() - expected.size());
  EXPECT_EQ(r.over_cap, 0u);  // 3000 points in 20^3 cells: no cell holds 64
  EXPECT_GT(r.near_existing, 300u);
  EXPECT_LT(r.near_existing, 2000u);
}

TEST(Density, APileUpKeepsTheFirstPointsOfItsCellUpToTheCap) {
  // 200 points inside one cell of edge t (t = 0.1, the box [0, 1]^3 spans 10^3 cells), then 5
  // elsewhere: the first max_per_cell of the pile stay, in input order.
  PointCloud pts;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.52f, 0.58f);
  for (int i = 0; i < 200; ++i) pts.positions.emplace_back(u(rng), u(rng), u(rng));
  for (int i = 0; i < 5; ++i) pts.positions.emplace_back(0.05f + 0.2f * i, 0.05f, 0.95f);
  pts.positions.emplace_back(0.0f, 0.0f, 0.0f);
  pts.positions.emplace_back(1.0f, 1.0f, 1.0f);
  upsample::DensityParams p;
  p.spacing = 0.1;
  p.max_per_cell = 10;
  const upsample::DensityResult r = upsample::thin_to_spacing(pts, p);
  ASSERT_EQ(r.kept.size(), 10u + 7u);
  for (std::uint32_t i = 0; i < 10; ++i) EXPECT_EQ(r.kept[i], i);
  EXPECT_EQ(r.kept[10], 200u);
  EXPECT_EQ(r.over_cap, 190u);
}

TEST(Density, TheSameForAnyThreadCount) {
  const PointCloud added = random_points(60000, 1.0, 4), existing = random_points(20000, 1.0, 5);
  upsample::DensityParams p;
  p.spacing = 0.02;
  p.existing = &existing;
  p.max_per_cell = 1;
  p.parallel.threads = 1;
  const upsample::DensityResult a = upsample::thin_to_spacing(added, p);
  p.parallel.threads = 2;
  const upsample::DensityResult b = upsample::thin_to_spacing(added, p);
  EXPECT_EQ(a.kept, b.kept);
  EXPECT_GT(a.over_cap, 0u);
}

TEST(Density, ASpacingThatIsNotPositiveIsRefused) {
  const PointCloud pts = random_points(10, 1.0, 6);
  upsample::DensityParams p;
  for (const double t : {0.0, -1.0, std::nan("")}) {
    p.spacing = t;
    EXPECT_THROW(upsample::thin_to_spacing(pts, p), ParameterError) << t;
  }
}

TEST(Density, MedianViewingDistanceIsTheMedianOfTheNearestViewpoint) {
  const PointCloud pts = random_points(1001, 2.0, 7), views = random_points(13, 2.0, 8);
  std::vector<double> d;
  for (const auto& q : pts.positions) {
    double best = 1e300;
    for (const auto& v : views.positions)
      best = std::min(best, (q.cast<double>() - v.cast<double>()).norm());
    d.push_back(best);
  }
  std::nth_element(d.begin(), d.begin() + 500, d.end());
  EXPECT_NEAR(upsample::median_viewing_distance(pts.positions, views.positions, Parallel{2}),
              d[500], 1e-6);
  EXPECT_EQ(upsample::median_viewing_distance(pts.positions, {}, Parallel{1}), 0.0);
}

TEST(DensityStage, TargetSpacingValuesAndErrors) {
  pipeline::Stage s = pipeline::make_stage("sample-local-plane", "t.yaml:3");
  EXPECT_EQ(s.text("target_spacing"), "auto");
  for (const char* ok : {"auto", "off", "0.01", "0.3x"})
    EXPECT_NO_THROW(s.set("target_spacing", std::string(ok))) << ok;
  for (const char* bad : {"0", "-0.1", "0x", "-2x", "fine"}) {
    const std::string e = test::error_of([&] { s.set("target_spacing", std::string(bad)); });
    EXPECT_NE(e.find("t.yaml:3"), std::string::npos) << e;
    EXPECT_NE(e.find("target_spacing"), std::string::npos) << e;
  }
  // In a chain: refused when the file is read, before any work, with its line.
  const std::string e = test::error_of([] {
    pipeline::parse_config(
        "chain:\n  - statistical: {k: 8}\n"
        "  - voxel-grid-dilation: {target_spacing: 0}\n",
        "c.yaml");
  });
  EXPECT_NE(e.find("c.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("must be > 0"), std::string::npos) << e;
}

TEST(DensityStage, ADenseInputPassesNearlyUnchangedASparseOneIsUpsampled) {
  // The same surface sampled densely (spacing 2 mm) and sparsely (2 cm), both upsampled by
  // sample-local-plane with keep_input and a target of 5 mm: the dense one gains under 2 %, and
  // no added point lies within 5 mm of an input point; the sparse one is still upsampled, losing
  // only the samples within 5 mm of an input point (about pi 5^2 / 20^2 = 20 % of the plane, and
  // each disc's centre sample, on its own point).
  auto run = [](const PointCloud& in, const std::string& target) {
    pipeline::Stage s = pipeline::make_stage("sample-local-plane");
    s.set("search_radius", search::Length{4.0, true});
    s.set("upsampling_radius", search::Length{1.5, true});
    s.set("step", search::Length{0.5, true});
    s.set("keep_input", true);
    s.set("target_spacing", target);
    pipeline::StageContext ctx;
    ctx.parallel.threads = 2;
    return pipeline::run_stage(s, in, ctx);
  };
  const PointCloud dense = wavy_plane(0.3, 0.002, 9), sparse = wavy_plane(0.3, 0.02, 10);
  const pipeline::StageResult d = run(dense, "0.005");
  const std::size_t added = d.mls.cloud.size() - dense.size();
  EXPECT_LT(static_cast<double>(added), 0.02 * static_cast<double>(dense.size())) << added;
  const pipeline::StageResult d_off = run(dense, "off");
  EXPECT_GT(d_off.mls.cloud.size(), 10 * dense.size());
  // Brute force: the added points (before the appended input) keep 5 mm from every input point.
  for (std::size_t i = 0; i < added; ++i)
    for (const auto& q : dense.positions)
      ASSERT_GE((d.mls.cloud.positions[i] - q).norm(), 0.005f * (1 - 1e-6f)) << i;
  const pipeline::StageResult s = run(sparse, "0.005"), s_off = run(sparse, "off");
  EXPECT_GT(s.mls.cloud.size(), 5 * sparse.size());
  const double added_sparse = static_cast<double>(s.mls.cloud.size() - sparse.size()),
               added_off = static_cast<double>(s_off.mls.cloud.size() - sparse.size());
  EXPECT_GT(added_sparse, 0.65 * added_off);
  EXPECT_LT(added_sparse, 0.85 * added_off);
}
