// The surface upsampler (upsample/surface.hpp): Poisson over a sparse sphere lands on the sphere
// (analytic surface), covers it, is trimmed far from the input, and is the same for any thread
// count; bad parameters and a build without Open3D are errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/surface.hpp"

using namespace slampost;

namespace {

/// n points on the unit sphere (uniform directions), noise-free, with viewpoints outside.
PointCloud sphere(std::size_t n, std::uint64_t seed, std::vector<Eigen::Vector3d>* views) {
  std::mt19937_64 g(seed);
  std::normal_distribution<double> nd;
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d d(nd(g), nd(g), nd(g));
    d.normalize();
    c.positions.push_back(d.cast<float>());
    if (views) views->push_back(3.0 * d);
  }
  return c;
}

upsample::SurfaceParams params_for(const PointCloud& c, const std::vector<Eigen::Vector3d>& v) {
  const double sp = search::compute_spacing(c).median;
  upsample::SurfaceParams p;
  p.depth = 7;
  p.max_distance = 2 * sp;
  p.spacing = 0.5 * sp;
  p.viewpoints = v;
  return p;
}

}  // namespace

TEST(Surface, ThePoissonPluginLoadsInABuildWithOpen3D) {
  // The other surface tests skip without the solver; in a build with Open3D a plugin that does
  // not load must fail here instead of skipping them all.
#ifdef SLAMPOST_EXPECT_OPEN3D
  EXPECT_TRUE(upsample::surface_available()) << "libslampost_poisson.so did not load";
#else
  GTEST_SKIP() << "built without Open3D";
#endif
}

TEST(Surface, PoissonOfASparseSphereLiesOnItAndCoversIt) {
  if (!upsample::surface_available()) GTEST_SKIP() << "built without Open3D";
  std::vector<Eigen::Vector3d> views;
  const PointCloud c = sphere(3000, 3, &views);
  upsample::SurfaceParams p = params_for(c, views);
  p.density_quantile = 0;  // the density trim takes its share anywhere on a uniform sphere
  const upsample::SurfaceResult r = upsample::surface(c, p);
  ASSERT_GT(r.cloud.size(), 4 * c.size());
  EXPECT_EQ(r.trimmed_by_density, 0u);
  EXPECT_GT(r.mesh_triangles, 0u);
  // On the sphere: within 1 % of the radius (depth 7 over a 2.2-wide box: cells of 0.017).
  double worst = 0;
  for (const auto& q : r.cloud.positions)
    worst = std::max(worst, std::abs(q.cast<double>().norm() - 1.0));
  EXPECT_LT(worst, 0.01);
  // It covers the sphere where the input supports it: every one of 2,000 other directions
  // within one input spacing of an input point has a sample within 1.5 input spacings (a
  // vertex trimmed at 2 spacings takes its triangles, about half a spacing, with it), and the
  // mean distance of all of them halves or better.
  const search::KdTree tree(r.cloud), input(c);
  const PointCloud probe = sphere(2000, 99, nullptr);
  const double sp = p.max_distance / 2;
  std::size_t supported = 0, covered = 0;
  double to_input = 0, to_output = 0;
  for (const auto& q : probe.positions) {
    std::uint32_t j;
    double di, d0;
    input.nearest(q, &j, &di);
    tree.nearest(q, &j, &d0);
    to_input += std::sqrt(di);
    to_output += std::sqrt(d0);
    if (std::sqrt(di) > sp) continue;
    ++supported;
    covered += std::sqrt(d0) <= 1.5 * sp;
  }
  EXPECT_GT(supported, 1000u);
  EXPECT_EQ(covered, supported);
  EXPECT_LT(to_output, 0.5 * to_input);
  // Inward normals (viewpoints inside) are the other side of the same surface: still on it.
  std::vector<Eigen::Vector3d> inside(views.size(), Eigen::Vector3d::Zero());
  upsample::SurfaceParams q = p;
  q.viewpoints = inside;
  const upsample::SurfaceResult ri = upsample::surface(c, q);
  ASSERT_GT(ri.cloud.size(), 4 * c.size());
  // The density trim removes the quantile's share of the vertices.
  q.viewpoints = views;
  q.density_quantile = 0.05;
  const upsample::SurfaceResult rd = upsample::surface(c, q);
  EXPECT_NEAR(static_cast<double>(rd.trimmed_by_density),
              0.05 * static_cast<double>(rd.mesh_vertices), 2.0);
}

TEST(Surface, TrimmedFarFromTheInputAndTheSameForAnyThreadCount) {
  if (!upsample::surface_available()) GTEST_SKIP() << "built without Open3D";
  // A hemisphere: Poisson closes it into a watertight surface; the closing cap lies far from
  // every input point and is trimmed.
  std::vector<Eigen::Vector3d> views;
  PointCloud full = sphere(6000, 5, &views), c;
  std::vector<Eigen::Vector3d> v;
  for (std::size_t i = 0; i < full.size(); ++i)
    if (full.positions[i].z() > 0) {
      c.positions.push_back(full.positions[i]);
      v.push_back(views[i]);
    }
  upsample::SurfaceParams p = params_for(c, v);
  p.parallel = Parallel{1};
  const upsample::SurfaceResult a = upsample::surface(c, p);
  EXPECT_GT(a.trimmed_by_distance, 0u);
  for (const auto& q : a.cloud.positions) EXPECT_GT(q.z(), -p.max_distance);
  p.parallel = Parallel{2};
  const upsample::SurfaceResult b = upsample::surface(c, p);
  EXPECT_EQ(a.cloud.positions, b.cloud.positions);
  EXPECT_EQ(a.kept_triangles, b.kept_triangles);
}

TEST(Surface, BadParametersAndInputsAreErrors) {
  std::vector<Eigen::Vector3d> views;
  const PointCloud c = sphere(200, 1, &views);
  upsample::SurfaceParams p = params_for(c, views);
  auto fails = [&](upsample::SurfaceParams q, const char* what) {
    try {
      (void)upsample::surface(c, q);
      ADD_FAILURE() << "expected an error about " << what;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  upsample::SurfaceParams q = p;
  q.depth = 0;
  fails(q, "depth");
  q = p;
  q.spacing = 0;
  fails(q, "spacing");
  q = p;
  q.max_distance = std::nan("");
  fails(q, "max_distance");
  q = p;
  q.density_quantile = 1;
  fails(q, "density_quantile");
  q = p;
  q.viewpoints = std::span<const Eigen::Vector3d>(views.data(), 10);
  fails(q, "viewpoints");
  PointCloud few;
  few.positions.assign(c.positions.begin(), c.positions.begin() + 5);
  q = p;
  q.viewpoints = {};
  EXPECT_THROW((void)upsample::surface(few, q), InputError);
  if (!upsample::surface_available()) fails(p, "Open3D");
}
