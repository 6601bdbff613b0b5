// upsample::trim_edges (edge_trim.hpp) against brute force and analytic cases, and the stage's
// trim_edges against the function.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/edge_trim.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

/// A square grid of n x n points h apart in the z = 0 plane, without those within `hole` of the
/// centre.
PointCloud grid_with_hole(int n, float h, float hole) {
  PointCloud c;
  const float mid = 0.5f * h * static_cast<float>(n - 1);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const float x = h * static_cast<float>(i), y = h * static_cast<float>(j);
      if (std::hypot(x - mid, y - mid) < hole) continue;
      c.positions.emplace_back(x, y, 0.0f);
    }
  return c;
}

/// The definition, by brute force over every support point.
upsample::EdgeTrimResult brute(const PointCloud& pts, const PointCloud& sup,
                               const upsample::EdgeTrimParams& p) {
  upsample::EdgeTrimResult r;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector3d q = pts.positions[i].cast<double>();
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    std::size_t n = 0;
    for (const auto& x : sup.positions)
      if ((x.cast<double>() - q).norm() <= p.radius) {
        s += x.cast<double>() - q;
        ++n;
      }
    const bool enough = n >= p.min_neighbors;
    const double off = enough ? (s / static_cast<double>(n)).norm() : -1.0;
    r.offset.push_back(enough ? static_cast<float>(off / p.radius) : -1.0f);
    (enough && off <= p.max_offset * p.radius ? r.kept : r.removed)
        .push_back(static_cast<std::uint32_t>(i));
  }
  return r;
}

}  // namespace

TEST(EdgeTrim, EqualsBruteForceForAnyThreadCount) {
  std::mt19937 g(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  PointCloud sup = grid_with_hole(30, 0.05f, 0.3f), pts;
  for (auto& x : sup.positions) x.z() = 0.01f * u(g);  // noise across the plane
  for (int i = 0; i < 3000; ++i)
    pts.positions.emplace_back(0.9f * u(g) + 0.7f, 0.9f * u(g) + 0.7f, 0.1f * u(g));
  upsample::EdgeTrimParams p;
  p.radius = 0.2;
  const auto want = brute(pts, sup, p);
  ASSERT_GT(want.kept.size(), 300u);
  ASSERT_GT(want.removed.size(), 300u);
  for (int threads : {1, 2}) {
    p.parallel = Parallel{threads};
    const auto got = upsample::trim_edges(pts, sup, p);
    EXPECT_EQ(got.kept, want.kept) << threads;
    EXPECT_EQ(got.removed, want.removed) << threads;
    ASSERT_EQ(got.offset.size(), want.offset.size());
    for (std::size_t i = 0; i < got.offset.size(); ++i)
      EXPECT_NEAR(got.offset[i], want.offset[i], 1e-6) << i;
  }
}

// On a plane sampled h apart with a hole: the hole's centre and the inside are kept, a straight
// edge of the plane is kept (offset about 4 / (3 pi) = 0.42), a point 2 h past it is not, nor a
// point with fewer than min_neighbors support points within the radius.
TEST(EdgeTrim, KeepsHolesAndEdgesDropsWhatLiesPastThem) {
  const float h = 0.01f;
  const PointCloud sup = grid_with_hole(101, h, 5.5f * h);  // 0 .. 1 m, a hole of 5.5 cm at 0.5
  PointCloud pts;
  pts.positions = {{0.5f, 0.5f, 0.0f},      // the hole's centre
                   {0.3f, 0.6f, 0.0f},      // inside
                   {0.0f, 0.5f, 0.0f},      // on the edge x = 0
                   {-0.02f, 0.5f, 0.0f},    // 2 h past it
                   {-0.03f, -0.03f, 0.0f},  // past the corner
                   {0.5f, 0.5f, 0.2f}};     // far above the plane: no support within the radius
  upsample::EdgeTrimParams p;
  p.radius = 7.5 * h;  // no lattice point at exactly the radius
  const auto r = upsample::trim_edges(pts, sup, p);
  EXPECT_EQ(r.kept, (std::vector<std::uint32_t>{0, 1, 2}));
  EXPECT_EQ(r.removed, (std::vector<std::uint32_t>{3, 4, 5}));
  EXPECT_NEAR(r.offset[0], 0.0, 1e-4);
  EXPECT_NEAR(r.offset[1], 0.0, 1e-4);
  // A half-disc's centroid (4 / (3 pi) of the radius for a continuous one; less here, since the
  // row on the edge itself counts).
  EXPECT_GT(r.offset[2], 0.35);
  EXPECT_LT(r.offset[2], 4.0 / (3.0 * M_PI));
  EXPECT_GT(r.offset[3], 0.45);
  EXPECT_EQ(r.offset[5], -1.0f);
  // A tighter offset drops the edge too; 1 keeps everything with support.
  p.max_offset = 0.3;
  EXPECT_EQ(upsample::trim_edges(pts, sup, p).kept, (std::vector<std::uint32_t>{0, 1}));
  p.max_offset = 1.0;
  EXPECT_EQ(upsample::trim_edges(pts, sup, p).kept, (std::vector<std::uint32_t>{0, 1, 2, 3, 4}));
}

TEST(EdgeTrim, EmptyInputsAndBadParameters) {
  const PointCloud sup = grid_with_hole(10, 0.1f, 0.0f), none;
  upsample::EdgeTrimParams p;
  p.radius = 0.3;
  EXPECT_TRUE(upsample::trim_edges(none, sup, p).kept.empty());
  const auto r = upsample::trim_edges(sup, none, p);  // no support: everything goes
  EXPECT_EQ(r.removed.size(), sup.size());
  for (double bad : {0.0, -1.0, std::nan(""), std::numeric_limits<double>::infinity()}) {
    p.radius = bad;
    EXPECT_THROW(upsample::trim_edges(sup, sup, p), ParameterError) << bad;
  }
  p.radius = 0.3;
  for (double bad : {-0.1, 1.5, std::nan("")}) {
    p.max_offset = bad;
    EXPECT_THROW(upsample::trim_edges(sup, sup, p), ParameterError) << bad;
  }
  p.max_offset = 0.45;
  p.min_neighbors = 0;
  EXPECT_THROW(upsample::trim_edges(sup, sup, p), ParameterError);
}

// The stage's trim_edges equals trim_edges on the stage's plain output with the input as the
// support, its lengths resolved against the input's spacing; free_space and the visibility
// filter with skip_without_keyframes are skipped (and say so) without keyframes.
TEST(EdgeTrim, TheStageEqualsTheFunctionAndSkipsWithoutKeyframes) {
  using namespace pipeline;
  PointCloud c = grid_with_hole(40, 0.02f, 0.15f);
  const Parallel par{2};
  Stage v = make_stage("voxel-grid-dilation", "here");
  v.set("search_radius", search::Length{4.0, true});
  v.set("iterations", 4.0);
  v.set("target_spacing", std::string("off"));  // the trim alone, against the function
  const StageResult plain = run_stage(v, c, {nullptr, par});
  v.set("trim_edges", true);
  v.set("edge_radius", search::Length{6.0, true});
  const StageResult trimmed = run_stage(v, c, {nullptr, par});
  upsample::EdgeTrimParams p;
  p.radius = 6 * search::compute_spacing(c, par).median;
  p.parallel = par;
  const auto want = upsample::trim_edges(plain.mls.cloud, c, p);
  ASSERT_GT(want.removed.size(), 0u);
  ASSERT_GT(want.kept.size(), c.size());
  EXPECT_EQ(trimmed.mls.cloud.positions, plain.mls.cloud.select(want.kept).positions);
  bool reported = false;
  for (const auto& [name, value] : trimmed.statistics)
    reported |= name == "edge_trimmed" && value == static_cast<double>(want.removed.size());
  EXPECT_TRUE(reported);
  // keep_input appends the input unchanged after the trim, each point its own source.
  v.set("keep_input", true);
  const StageResult kept = run_stage(v, c, {nullptr, par});
  std::vector<Eigen::Vector3f> want_pos = trimmed.mls.cloud.positions;
  want_pos.insert(want_pos.end(), c.positions.begin(), c.positions.end());
  EXPECT_EQ(kept.mls.cloud.positions, want_pos);
  ASSERT_EQ(kept.mls.source.size(), want_pos.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    EXPECT_EQ(kept.mls.source[trimmed.mls.cloud.size() + i], i);
  v.set("keep_input", false);
  // free_space without keyframes: an error, or skipped with skip_without_keyframes.
  v.set("free_space", true);
  EXPECT_THROW(run_stage(v, c, {nullptr, par}), ParameterError);
  v.set("skip_without_keyframes", true);
  const StageResult skipped = run_stage(v, c, {nullptr, par});
  EXPECT_EQ(skipped.mls.cloud.positions, trimmed.mls.cloud.positions);
  bool said = false;
  for (const auto& [name, value] : skipped.statistics)
    said |= name == "free_space_skipped_no_keyframes" && value == 1;
  EXPECT_TRUE(said);
  Stage vis = make_stage("visibility", "there");
  EXPECT_THROW(run_stage(vis, c, {nullptr, par}), ParameterError);
  vis.set("skip_without_keyframes", true);
  const StageResult vs = run_stage(vis, c, {nullptr, par});
  EXPECT_TRUE(vs.skipped);
  EXPECT_EQ(vs.filter.kept.size(), c.size());
}

#ifdef SLAMPOST_CLI
// `slampost upsample --trim-edges` writes what trim_edges keeps of the plain command's output.
TEST(EdgeTrim, TheUpsampleCommandTrimsAsTheFunction) {
  const auto dir = test::temp_dir();
  const PointCloud c = grid_with_hole(40, 0.02f, 0.15f);
  io::write_cloud(dir / "in.ply", c);
  const std::string common = (dir / "in.ply").string() + " --method voxel-grid-dilation " +
                             "--search-radius 4x --voxel-size 1x --iterations 4 --threads 2 ";
  std::string out;
  ASSERT_EQ(test::run_cli_merged("upsample " + common + (dir / "plain.ply").string(), &out), 0)
      << out;
  ASSERT_EQ(test::run_cli_merged("upsample " + common + (dir / "trimmed.ply").string() +
                                     " --trim-edges --edge-radius 6x",
                                 &out),
            0)
      << out;
  EXPECT_NE(out.find("past the edge trimmed"), std::string::npos) << out;
  const PointCloud plain = io::read_cloud(dir / "plain.ply").cloud;
  const PointCloud trimmed = io::read_cloud(dir / "trimmed.ply").cloud;
  upsample::EdgeTrimParams p;
  p.radius = 6 * search::compute_spacing(c, Parallel{1}).median;
  const auto want = upsample::trim_edges(plain, c, p);
  ASSERT_GT(want.removed.size(), 0u);
  EXPECT_EQ(trimmed.positions, plain.select(want.kept).positions);
}
#endif
