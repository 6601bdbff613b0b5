#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/memory.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/search/spacing.hpp"
#include "test_util.hpp"

using namespace slampost;

#if defined(SLAMPOST_TEST_ASAN)
// Under ASan, a huge malloc returns null (as without ASan) instead of aborting the test binary.
extern "C" const char* __asan_default_options() {
  return "allocator_may_return_null=1";
}
#endif

TEST(PointCloud, SelectKeepsEveryAttribute) {
  PointCloud c;
  for (int i = 0; i < 5; ++i) {
    c.positions.emplace_back(static_cast<float>(i), 0.f, 0.f);
    c.normals.emplace_back(0.f, 0.f, 1.f);
    c.colors.push_back({static_cast<std::uint8_t>(i), 2, 3});
  }
  auto& a = c.add_attribute("observations", ScalarType::Int32, 7.0);
  a.values[3] = 42;
  c.validate();
  const std::vector<std::uint32_t> idx{3, 1};
  const PointCloud s = c.select(idx);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s.positions[0].x(), 3.f);
  EXPECT_EQ(s.colors[1][0], 1);
  ASSERT_NE(s.find_attribute("observations"), nullptr);
  EXPECT_EQ(s.find_attribute("observations")->values[0], 42.0);
  EXPECT_EQ(s.find_attribute("observations")->type, ScalarType::Int32);
}

TEST(PointCloud, ValidateCatchesLengthMismatch) {
  PointCloud c;
  c.positions.resize(3);
  c.normals.resize(2);
  EXPECT_THROW(c.validate(), InputError);
}

TEST(PointCloud, RemoveNonFiniteCountsAndKeepsOrder) {
  PointCloud c;
  const float nan = std::numeric_limits<float>::quiet_NaN();
  c.positions = {
      {0, 0, 0}, {nan, 0, 0}, {1, 1, 1}, {0, std::numeric_limits<float>::infinity(), 0}, {2, 2, 2}};
  c.add_attribute("id", ScalarType::UInt32);
  for (std::size_t i = 0; i < c.size(); ++i) c.attributes[0].values[i] = static_cast<double>(i);
  EXPECT_EQ(c.remove_non_finite(), 2u);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.attributes[0].values, (std::vector<double>{0, 2, 4}));
}

TEST(PointCloud, BoundingBox) {
  PointCloud c;
  EXPECT_EQ(bounding_box(c).diagonal(), 0.0);
  c.positions = {{1, 2, 3}, {-1, 5, 0}};
  const BoundingBox b = bounding_box(c);
  EXPECT_EQ(b.min, Eigen::Vector3f(-1, 2, 0));
  EXPECT_EQ(b.max, Eigen::Vector3f(1, 5, 3));
  EXPECT_NEAR(b.diagonal(), std::sqrt(4.0 + 9.0 + 9.0), 1e-6);
}

TEST(Trajectory, PushNormalisesAndValidates) {
  Trajectory t;
  t.push_back(1.0, {0, 0, 0}, Eigen::Quaterniond(2, 0, 0, 0));
  t.push_back(2.0, {3, 4, 0}, Eigen::Quaterniond(1, 0, 0, 0));
  EXPECT_NEAR(t.orientations[0].norm(), 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(t.path_length(), 5.0);
  t.validate();
  t.stamps.pop_back();
  EXPECT_THROW(t.validate(), InputError);
}

TEST(Parallel, CoversEveryIndexOnceForAnyThreadCount) {
  for (int threads : {1, 2, 0}) {
    std::vector<std::atomic<int>> hit(10007);
    Parallel{threads}.for_range(hit.size(), 13, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) hit[i]++;
    });
    for (auto& h : hit) ASSERT_EQ(h.load(), 1);
  }
}

TEST(Spacing, MatchesBruteForce) {
  PointCloud c = test::random_cloud(2000, 5);
  c.positions.push_back(c.positions[10]);  // one exact duplicate pair
  std::vector<double> nn(c.size(), 1e300);
  for (std::size_t i = 0; i < c.size(); ++i)
    for (std::size_t j = 0; j < c.size(); ++j)
      if (i != j)
        nn[i] =
            std::min(nn[i], (c.positions[i].cast<double>() - c.positions[j].cast<double>()).norm());
  double sum = 0;
  for (double d : nn) sum += d;
  std::vector<double> s = nn;
  std::sort(s.begin(), s.end());
  const search::SpacingStats st = search::compute_spacing(c, Parallel{2});
  EXPECT_NEAR(st.mean, sum / static_cast<double>(nn.size()), 1e-12);
  EXPECT_NEAR(st.median, s[(s.size() - 1) / 2], 1e-12);
  EXPECT_EQ(st.min, 0.0);
  EXPECT_EQ(st.zero_distance, 2u);
  EXPECT_NEAR(st.max, s.back(), 1e-12);
}

TEST(Spacing, ParseLength) {
  EXPECT_DOUBLE_EQ(search::parse_length("0.05", "r").resolve(2.0), 0.05);
  const auto l = search::parse_length("3x", "r");
  EXPECT_TRUE(l.relative);
  EXPECT_DOUBLE_EQ(l.resolve(0.5), 1.5);
  EXPECT_THROW(search::parse_length("abc", "r"), ParameterError);
  EXPECT_THROW(search::parse_length("-1", "r"), ParameterError);
  EXPECT_THROW(search::parse_length("nan", "r"), ParameterError);
  EXPECT_THROW(search::parse_length("", "r"), ParameterError);
}

// An allocation that cannot succeed says how much it asked for; the stage runner and the CLI
// add what was running (Hostile.OutOfMemorySaysWhatAndHowMuch).
TEST(Memory, FailedAllocationsSayHowMuch) {
  try {
    (void)allocate_huge(std::size_t{1} << 52);
    FAIL() << "a 4.5 PB allocation succeeded";
  } catch (const OutOfMemory& e) {
    EXPECT_EQ(e.bytes(), std::size_t{1} << 52);
    EXPECT_STREQ(e.what(),
                 "out of memory: could not allocate ~4.5e+06 GB (4503599627370496 bytes) in one "
                 "block");
  }
  huge_vector<double> v;
  EXPECT_THROW(v.resize(std::size_t{1} << 50), OutOfMemory);
  EXPECT_TRUE(v.empty());
  EXPECT_STREQ(OutOfMemory(0, "running the voxel-grid-dilation stage on 9 points").what(),
               "out of memory while running the voxel-grid-dilation stage on 9 points");
#if !defined(SLAMPOST_TEST_ASAN)  // ASan's operator new aborts instead of throwing
  std::vector<double> w;
  try {
    resize_huge(w, std::size_t{1} << 50);
    FAIL() << "a 9 PB vector was allocated";
  } catch (const OutOfMemory& e) {
    EXPECT_EQ(e.bytes(), (std::size_t{1} << 50) * sizeof(double));
  }
#endif
}
