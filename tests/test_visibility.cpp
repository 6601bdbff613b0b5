// The visibility filter: a constructed wall with a point in front of it and one behind it, the
// ray counts against brute force over every (ray, point) pair, and any thread count.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/filters/visibility.hpp"
#include "slampost/sim/simulator.hpp"

using namespace slampost;

namespace {

/// Rays through each point by brute force: every ray, every other point, the same test.
std::vector<std::uint32_t> brute_force(const PointCloud& c, const std::vector<Eigen::Vector3d>& o,
                                       double tol, double margin) {
  std::vector<std::uint32_t> n(c.size(), 0);
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3d d = c.positions[i].cast<double>() - o[i];
    const double L = d.norm(), reach = L - margin;
    if (!(reach > 0)) continue;
    const Eigen::Vector3d dir = d / L;
    for (std::size_t q = 0; q < c.size(); ++q) {
      if (q == i) continue;
      const Eigen::Vector3d v = c.positions[q].cast<double>() - o[i];
      const double depth = v.dot(dir);
      if (depth > 0 && depth < reach && (v - depth * dir).squaredNorm() <= tol * tol) ++n[q];
    }
  }
  return n;
}

Trajectory poses(const std::vector<Eigen::Vector3d>& ps) {
  Trajectory t;
  for (std::size_t i = 0; i < ps.size(); ++i)
    t.push_back(static_cast<double>(i), ps[i], Eigen::Quaterniond::Identity());
  return t;
}

}  // namespace

// Two cameras look at a wall at z = 2. A point on both cameras' rays to wall points, at z = 1, is
// in space they looked through: removed. A point behind the wall (z = 3) is kept: no ray passes
// it. The wall's points are kept: each ray stops the margin before its own point.
TEST(Visibility, PointInFrontOfAWallIsRemovedPointBehindItKept) {
  PointCloud c;
  std::vector<double> kf;
  for (int i = -20; i <= 20; ++i)
    for (int j = -20; j <= 20; ++j) {
      c.positions.emplace_back(0.05f * static_cast<float>(i), 0.05f * static_cast<float>(j), 2.0f);
      kf.push_back(i < 0 ? 1 : 0);  // camera 1 (at x = 0.5) sees the wall's left half
    }
  const std::size_t front = c.size(), behind = c.size() + 1;
  c.positions.emplace_back(0.0f, 0.0f, 1.0f);  // on camera 0's ray to (0, 0, 2), camera 1's to
  kf.push_back(0);                             // (-0.5, 0, 2)
  c.positions.emplace_back(0.3f, 0.3f, 3.0f);
  kf.push_back(0);
  Attribute& a = c.add_attribute("first_keyframe", ScalarType::Int32);
  a.values = kf;
  const Trajectory cams = poses({{0, 0, 0}, {0.5, 0, 0}});
  filters::VisibilityParams p;
  p.tolerance = 0.01;
  p.margin = 0.1;
  p.min_rays = 2;
  const auto r = filters::visibility_filter(c, cams, p);
  EXPECT_EQ(r.removed, std::vector<std::uint32_t>{static_cast<std::uint32_t>(front)});
  EXPECT_EQ(r.rays_through[front], 2u);
  EXPECT_EQ(r.rays_through[behind], 0u);
  EXPECT_EQ(r.origin_from_attribute, c.size());
  // With one ray enough, the wall point behind which the far point was "seen" goes too.
  p.min_rays = 1;
  const auto r1 = filters::visibility_filter(c, cams, p);
  EXPECT_EQ(r1.removed.size(), 2u);
  EXPECT_FALSE(std::count(r1.removed.begin(), r1.removed.end(), behind));
  // The far point is isolated: with support required, its ray (through the wall) carves nothing.
  p.support_radius = 0.1;
  p.support_neighbors = 1;
  const auto rs = filters::visibility_filter(c, cams, p);
  EXPECT_EQ(rs.removed, std::vector<std::uint32_t>{static_cast<std::uint32_t>(front)});
  EXPECT_EQ(rs.unsupported, 2u);  // the front point and the far one
  p.support_neighbors = 0;
  // Without the attribute, each ray starts at the nearest camera.
  PointCloud plain;
  plain.positions = c.positions;
  const auto rn = filters::visibility_filter(plain, cams, p);
  EXPECT_EQ(rn.origin_from_nearest, c.size());
  EXPECT_EQ(rn.rays_through,
            brute_force(
                plain,
                [&] {
                  std::vector<Eigen::Vector3d> o;
                  for (const auto& q : plain.positions)
                    o.push_back((q.cast<double>() - cams.positions[0]).norm() <=
                                        (q.cast<double>() - cams.positions[1]).norm()
                                    ? cams.positions[0]
                                    : cams.positions[1]);
                  return o;
                }(),
                p.tolerance, p.margin));
}

// Random points and cameras, including points outside the cameras' box and tolerances that make
// the grid's cells large or small: the counts equal brute force, for 1 and 2 threads.
TEST(Visibility, RayCountsMatchBruteForceForAnyThreadCount) {
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (double tol : {0.002, 0.03, 0.2}) {
    PointCloud c;
    for (int i = 0; i < 1500; ++i)
      c.positions.emplace_back(static_cast<float>(u(g)), static_cast<float>(u(g)),
                               static_cast<float>(2 + u(g)));
    if (tol > 0.1) c.positions.emplace_back(40.0f, -30.0f, 9.0f);  // a long ray, a wide grid
    std::vector<Eigen::Vector3d> cams;
    for (int k = 0; k < 5; ++k) cams.emplace_back(u(g), u(g), -1 + 0.2 * u(g));
    Attribute& a = c.add_attribute("first_keyframe", ScalarType::Int32);
    std::vector<Eigen::Vector3d> o;
    for (std::size_t i = 0; i < c.size(); ++i) {
      a.values[i] = static_cast<double>(i % 5);
      o.push_back(cams[i % 5]);
    }
    filters::VisibilityParams p;
    p.tolerance = tol;
    p.margin = 0.05;
    p.min_rays = 1;
    p.parallel.threads = 1;
    const auto r1 = filters::visibility_filter(c, poses(cams), p);
    p.parallel.threads = 2;
    const auto r2 = filters::visibility_filter(c, poses(cams), p);
    EXPECT_EQ(r1.rays_through, brute_force(c, o, tol, p.margin)) << "tolerance " << tol;
    // Observer lists: a ray from each listed keyframe (here every point is seen by two).
    std::vector<std::uint32_t> offsets{0}, observers;
    std::vector<std::uint32_t> want(c.size(), 0);
    for (std::size_t i = 0; i < c.size(); ++i) {
      observers.push_back(static_cast<std::uint32_t>(i % 5));
      observers.push_back(static_cast<std::uint32_t>((i + 2) % 5));
      offsets.push_back(static_cast<std::uint32_t>(observers.size()));
    }
    for (int shift : {0, 2}) {
      std::vector<Eigen::Vector3d> os;
      for (std::size_t i = 0; i < c.size(); ++i) os.push_back(cams[(i + shift) % 5]);
      const auto b = brute_force(c, os, tol, p.margin);
      for (std::size_t i = 0; i < c.size(); ++i) want[i] += b[i];
    }
    p.observer_offsets = offsets;
    p.observers = observers;
    const auto rl = filters::visibility_filter(c, poses(cams), p);
    EXPECT_EQ(rl.rays_through, want) << "tolerance " << tol;
    EXPECT_EQ(rl.rays, 2 * c.size());
    EXPECT_EQ(rl.origin_from_lists, c.size());
    p.observer_offsets = {};
    p.observers = {};
    EXPECT_EQ(r1.rays_through, r2.rays_through);
    EXPECT_EQ(r1.removed, r2.removed);
    std::size_t through = 0;
    for (auto x : r1.rays_through) through += x;
    EXPECT_GT(through, 0u) << "tolerance " << tol;
  }
}

TEST(Visibility, BadInputIsRefused) {
  PointCloud c;
  c.positions = {{0, 0, 1}, {0, 0, 2}};
  const Trajectory cams = poses({{0, 0, 0}});
  filters::VisibilityParams p;
  p.tolerance = 0.01;
  EXPECT_THROW(filters::visibility_filter(c, Trajectory{}, p), InputError);
  p.tolerance = 0;
  EXPECT_THROW(filters::visibility_filter(c, cams, p), ParameterError);
  p.tolerance = 0.01;
  p.min_rays = 0;
  EXPECT_THROW(filters::visibility_filter(c, cams, p), ParameterError);
  p.min_rays = 1;
  Attribute& a = c.add_attribute("first_keyframe", ScalarType::Int32);
  a.values = {0, 3};
  try {
    filters::visibility_filter(c, cams, p);
    FAIL() << "a keyframe index beyond the trajectory was accepted";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(),
                 "visibility filter: point 1 has first_keyframe = 3.000000, expected a keyframe "
                 "index in 0..0");
  }
  const std::vector<std::uint32_t> offsets{0, 1, 3}, observers{0, 0, 1};
  p.observer_offsets = offsets;
  p.observers = observers;  // keyframe 1 does not exist
  EXPECT_THROW(filters::visibility_filter(c, cams, p), InputError);
  p.observer_offsets = std::span<const std::uint32_t>(offsets).first(2);  // too few offsets
  EXPECT_THROW(filters::visibility_filter(c, cams, p), ParameterError);
  p.observer_offsets = {};
  p.observers = {};
  // Points along a 2 km line and a micrometre tolerance: billions of grid steps, refused first.
  PointCloud line;
  for (int i = 1; i <= 400; ++i) line.positions.emplace_back(5.0f * static_cast<float>(i), 0, 0);
  p.tolerance = 1e-6;
  try {
    filters::visibility_filter(line, cams, p);
    FAIL() << "billions of steps were accepted";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("grid steps (more than 2e9)"), std::string::npos)
        << e.what();
  }
}

// The simulator lists every keyframe that observed a map point, as ORB-SLAM's MapPoint
// observations: ascending, the first one is first_keyframe, as many as `observations` (gross
// outliers: only the keyframe whose ray they lie on).
TEST(Visibility, SimulatorListsTheObservingKeyframes) {
  sim::SimParams sp = sim::preset("lab-flight");
  sp.seed = 2;
  const sim::SimResult s = sim::simulate(sp);
  const std::size_t n = s.map.size();
  ASSERT_EQ(s.observer_offsets.size(), n + 1);
  ASSERT_EQ(s.observer_offsets.back(), s.observers.size());
  const Attribute* first = s.map.find_attribute("first_keyframe");
  const Attribute* count = s.map.find_attribute("observations");
  std::size_t listed = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t b = s.observer_offsets[i], e = s.observer_offsets[i + 1];
    ASSERT_GT(e, b);
    EXPECT_EQ(s.observers[b], first->values[i]);
    for (std::uint32_t j = b + 1; j < e; ++j) EXPECT_LT(s.observers[j - 1], s.observers[j]);
    for (std::uint32_t j = b; j < e; ++j) EXPECT_LT(s.observers[j], s.keyframes.size());
    listed += (e - b) == count->values[i];
  }
  EXPECT_EQ(listed, n - s.stats.gross_outliers);
}

// Rays to another cloud's points (ray_ends, as an upsampler's free_space uses them): the counts
// equal brute force over every (ray, point) pair, none excluded as a ray's own, for 1 and 2
// threads; support is counted among the ray ends.
TEST(Visibility, RaysToAnotherCloudMatchBruteForce) {
  std::mt19937_64 g(17);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  PointCloud ends, queries;
  std::vector<double> kf;
  for (int i = 0; i < 400; ++i) {
    ends.positions.emplace_back(u(g), u(g), 2.0f + 0.05f * u(g));
    kf.push_back(i % 3);
  }
  ends.add_attribute("first_keyframe", ScalarType::Int32).values = kf;
  for (int i = 0; i < 3000; ++i) queries.positions.emplace_back(u(g), u(g), 2.2f * u(g));
  queries.positions.push_back(ends.positions[5]);  // a ray's own end point, never excluded
  const std::vector<Eigen::Vector3d> cams{{0.2, 0.5, 0}, {0.8, 0.5, 0}, {0.5, 0.1, 0.3}};
  const Trajectory traj = poses(cams);
  const double tol = 0.02, margin = 0.05;
  std::vector<std::uint32_t> expect(queries.size(), 0);
  for (std::size_t i = 0; i < ends.size(); ++i) {
    const Eigen::Vector3d o = cams[static_cast<std::size_t>(kf[i])];
    const Eigen::Vector3d d = ends.positions[i].cast<double>() - o;
    const double L = d.norm(), reach = L - margin;
    const Eigen::Vector3d dir = d / L;
    for (std::size_t q = 0; q < queries.size(); ++q) {
      const Eigen::Vector3d v = queries.positions[q].cast<double>() - o;
      const double depth = v.dot(dir);
      if (depth > 0 && depth < reach && (v - depth * dir).squaredNorm() <= tol * tol) ++expect[q];
    }
  }
  for (int threads : {1, 2}) {
    filters::VisibilityParams p;
    p.ray_ends = &ends;
    p.tolerance = tol;
    p.margin = margin;
    p.min_rays = 1;
    p.parallel = Parallel{threads};
    const auto r = filters::visibility_filter(queries, traj, p);
    EXPECT_EQ(r.rays_through, expect) << threads << " threads";
    EXPECT_EQ(r.rays, ends.size());
    EXPECT_EQ(r.kept.size() + r.removed.size(), queries.size());
    EXPECT_GT(r.removed.size(), 100u);
  }
  // Support among the ends: with more neighbours required than any end has, nothing carves.
  filters::VisibilityParams p;
  p.ray_ends = &ends;
  p.tolerance = tol;
  p.margin = margin;
  p.support_radius = 1e-6;
  p.support_neighbors = 1;
  const auto r = filters::visibility_filter(queries, traj, p);
  EXPECT_EQ(r.unsupported, ends.size());
  EXPECT_TRUE(r.removed.empty());
}
