// MLS against PCL's MovingLeastSquares (1.13) on the real scans (a tenth of the two large ones:
// tests/parity_util.hpp) and a noisy sphere: the same output counts for every method, the same
// smoothed points (NONE), and output-to-surface distances no worse than PCL's.
#include <gtest/gtest.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/surface/mls.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "parity_util.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/sim/shapes.hpp"
#include "slampost/upsample/mls.hpp"
#include "test_util.hpp"

using namespace slampost;
using upsample::Method;

namespace {

using MLS = pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointNormal>;

struct PclOut {
  std::vector<Eigen::Vector3f> points;
  std::vector<std::uint32_t> source;
};

/// PCL's output, without the outputs of inputs slampost calls degenerate (collinear or
/// coincident neighbours: PCL marks their fit invalid and outputs the unchanged point, or NaN
/// points, or nothing, depending on the method).
PclOut pcl_mls(const PointCloud& c, const upsample::MlsParams& p,
               const std::vector<char>& degenerate) {
  auto in = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  in->resize(c.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    (*in)[i] = pcl::PointXYZ(c.positions[i].x(), c.positions[i].y(), c.positions[i].z());
  MLS m;
  m.setInputCloud(in);
  m.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
  m.setSearchRadius(p.search_radius);
  m.setPolynomialOrder(p.order);
  m.setComputeNormals(true);
  switch (p.method) {
    case Method::None:
      m.setUpsamplingMethod(MLS::NONE);
      break;
    case Method::SampleLocalPlane:
      m.setUpsamplingMethod(MLS::SAMPLE_LOCAL_PLANE);
      m.setUpsamplingRadius(p.upsampling_radius);
      m.setUpsamplingStepSize(p.upsampling_step);
      break;
    case Method::RandomUniformDensity:
      m.setUpsamplingMethod(MLS::RANDOM_UNIFORM_DENSITY);
      m.setPointDensity(p.point_density);
      break;
    case Method::VoxelGridDilation:
      m.setUpsamplingMethod(MLS::VOXEL_GRID_DILATION);
      m.setDilationVoxelSize(static_cast<float>(p.voxel_size));
      m.setDilationIterations(p.dilation_iterations);
      break;
  }
  pcl::PointCloud<pcl::PointNormal> out;
  m.process(out);
  const auto src = m.getCorrespondingIndices();
  PclOut o;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const auto s = static_cast<std::uint32_t>(src->indices[i]);
    if (degenerate[s]) continue;
    o.points.emplace_back(out[i].x, out[i].y, out[i].z);
    o.source.push_back(s);
  }
  return o;
}

/// Mean point-to-plane distance from each point to the tangent plane of the nearest smoothed
/// input point (the local surface): independent of where on the surface the samples lie.
double mean_distance_to(const std::vector<Eigen::Vector3f>& pts, const search::KdTree& surface,
                        const PointCloud& smoothed) {
  double s = 0;
  std::size_t m = 0;
  for (const auto& q : pts) {
    if (!q.allFinite()) continue;  // PCL's random-uniform-density sometimes outputs NaN points
    ++m;
    std::uint32_t i = 0;
    double d2 = 0;
    surface.knn(q, 1, &i, &d2);
    s += std::abs(
        (q - smoothed.positions[i]).cast<double>().dot(smoothed.normals[i].cast<double>()));
  }
  return m == 0 ? 0.0 : s / static_cast<double>(m);
}

void compare(const PointCloud& c, const std::string& name, bool with_dilation) {
  const double sp = search::compute_spacing(c).median;
  upsample::MlsParams p;
  p.search_radius = 3 * sp;
  p.upsampling_radius = 1.5 * sp;
  p.upsampling_step = 0.5 * sp;
  p.point_density = 100;
  p.voxel_size = 0.5 * sp;
  p.dilation_iterations = 1;
  p = upsample::pcl_compatible(p);

  // NONE: the same points, in the same order.
  p.method = Method::None;
  p.compute_normals = true;
  const auto ours = upsample::mls(c, p);
  p.compute_normals = false;
  // Degenerate inputs: those with >= 3 neighbours that slampost did not fit.
  std::vector<char> degenerate(c.size(), 0), fitted(c.size(), 0);
  for (auto s : ours.source) fitted[s] = 1;
  // PCL outputs every input with >= 3 neighbours (NONE), so the inputs PCL outputs that
  // slampost did not fit are the degenerate ones.
  const PclOut all = pcl_mls(c, p, degenerate);
  for (auto s : all.source)
    if (!fitted[s]) degenerate[s] = 1;
  std::size_t n_deg = 0;
  for (char d : degenerate) n_deg += d;
  EXPECT_EQ(n_deg, ours.degenerate) << name;
  const PclOut theirs = pcl_mls(c, p, degenerate);
  ASSERT_EQ(ours.cloud.size(), theirs.points.size()) << name;
  EXPECT_EQ(ours.source, theirs.source) << name;
  std::size_t far = 0;
  double max_d = 0;
  for (std::size_t i = 0; i < theirs.points.size(); ++i) {
    const double d = (ours.cloud.positions[i] - theirs.points[i]).norm();
    max_d = std::max(max_d, d);
    far += d > 1e-3 * sp;
  }
  // Same neighbourhoods (RadiusRule::PclFloat) and the same planes (identical curvatures). The
  // few points that differ have about as many neighbours as the polynomial has coefficients
  // (6 for order 2): a nearly interpolating, ill-conditioned fit, where the sign convention of
  // the plane normal (slampost: Eigen's direct solver; PCL: pcl::eigen33) changes the rounding
  // enough to move the point (measured: 2 of 13,704 on milk; on the whole scans, as
  // bench/pcl_parity_full runs them, 7 of 209,280 on the mug scene, 6 of 254,456 on office1).
  EXPECT_LE(far, theirs.points.size() / 20000 + 3) << name << ": max difference " << max_d;

  // The smoothed cloud is the reference surface for the upsamplers' distances.
  const search::KdTree surface(ours.cloud);
  for (Method m :
       {Method::SampleLocalPlane, Method::RandomUniformDensity, Method::VoxelGridDilation}) {
    if (m == Method::VoxelGridDilation && !with_dilation) continue;
    p.method = m;
    const auto o = upsample::mls(c, p);
    const auto t = pcl_mls(c, p, degenerate).points;
    EXPECT_EQ(o.cloud.size(), t.size()) << name << " " << upsample::to_string(m);
    for (const auto& q : o.cloud.positions)
      ASSERT_TRUE(q.allFinite()) << name << " " << upsample::to_string(m);
    const double d_ours = mean_distance_to(o.cloud.positions, surface, ours.cloud);
    double d_pcl = mean_distance_to(t, surface, ours.cloud);
    // Random samples (a different generator from PCL's) vary by a few per cent between seeds,
    // and PCL seeds its generator from std::random_device on every call (surface/impl/mls.hpp),
    // so one PCL run is one draw: ours is compared with the worst of three (on the 397-point
    // bunny one draw's mean moved by more than 5 %).
    if (m == Method::RandomUniformDensity)
      for (int k = 0; k < 2; ++k)
        d_pcl = std::max(d_pcl,
                         mean_distance_to(pcl_mls(c, p, degenerate).points, surface, ours.cloud));
    const double tol = m == Method::RandomUniformDensity ? 1.05 : 1.01;
    // Within a thousandth of the spacing of the smoothed surface both lie on it: on office1
    // ours are 1.5e-7 (sample-local-plane) and 1.0e-6 (random-uniform-density) of a 7.8e-3
    // spacing, PCL's from 2.6e-7 to 3.6e-3 from one call to the next (measured 2026-12-25), so a
    // ratio alone failed one CI run in three.
    EXPECT_LE(d_ours, d_pcl * tol + 1e-3 * sp)
        << name << " " << upsample::to_string(m) << ": " << d_ours << " vs PCL " << d_pcl;
  }
}

}  // namespace

TEST(PclParityMls, RealScans) {
  SLAMPOST_REQUIRE_DATA("scans/bun0.pcd");
  // PCL's voxel dilation is single-threaded std::map work: run it on the two small scans only.
  for (auto [file, dilation] :
       {std::pair{"scans/bun0.pcd", true}, std::pair{"scans/milk.pcd", true},
        std::pair{"scans/table_scene_mug_stereo_textured.pcd", false},
        std::pair{"scans/office1.pcd", false}}) {
    const auto f = test::data_file(file);
    if (!std::filesystem::exists(f)) {
      ADD_FAILURE() << "missing " << f;
      continue;
    }
    compare(test::parity_scan(file), file, dilation);
  }
}

TEST(PclParityMls, NoisySphere) {
  sim::ShapeParams sp;
  sp.shape = sim::Shape::Sphere;
  sp.points = 20000;
  sp.noise = 0.003;
  sp.seed = 12;
  compare(sim::sample_shape(sp), "sphere", true);
}
