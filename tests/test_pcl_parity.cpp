// Parity with PCL 1.13 (built only when PCL is installed): identical kept index sets for the
// statistical and radius outlier filters on the real scans (a tenth of the two large ones:
// tests/parity_util.hpp) and on random clouds with outliers.
#include <gtest/gtest.h>
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <vector>

#include "parity_util.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/sim/shapes.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const PointCloud& c) {
  auto p = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  p->resize(c.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    (*p)[i] = pcl::PointXYZ(c.positions[i].x(), c.positions[i].y(), c.positions[i].z());
  p->width = static_cast<std::uint32_t>(c.size());
  p->height = 1;
  p->is_dense = true;
  return p;
}

/// The indices that the PCL filter Filter keeps of c, setup(f) setting its parameters.
template <class Filter, class Setup>
std::vector<std::uint32_t> pcl_kept(const PointCloud& c, Setup setup) {
  Filter f;
  f.setInputCloud(to_pcl(c));
  setup(f);
  pcl::Indices idx;
  f.filter(idx);
  return {idx.begin(), idx.end()};
}

std::vector<std::uint32_t> pcl_sor(const PointCloud& c, int k, double h) {
  return pcl_kept<pcl::StatisticalOutlierRemoval<pcl::PointXYZ>>(c, [&](auto& f) {
    f.setMeanK(k);
    f.setStddevMulThresh(h);
  });
}

std::vector<std::uint32_t> pcl_ror(const PointCloud& c, double r, int b) {
  return pcl_kept<pcl::RadiusOutlierRemoval<pcl::PointXYZ>>(c, [&](auto& f) {
    f.setRadiusSearch(r);
    f.setMinNeighborsInRadius(b);
  });
}

std::size_t sym_diff(const std::vector<std::uint32_t>& a, const std::vector<std::uint32_t>& b) {
  std::vector<std::uint32_t> d;
  std::set_symmetric_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(d));
  return d.size();
}

void compare(const PointCloud& c, const std::string& name, double radius) {
  for (auto [k, h] : {std::pair{50, 1.0}, std::pair{10, 0.5}, std::pair{30, 2.0}}) {
    filters::StatisticalParams sp;
    sp.k = k;
    sp.std_mul = h;
    const auto ours = filters::statistical_outlier_removal(c, sp).kept;
    const auto theirs = pcl_sor(c, k, h);
    EXPECT_EQ(sym_diff(ours, theirs), 0u) << name << " statistical k=" << k << " h=" << h << ": "
                                          << ours.size() << " vs PCL " << theirs.size();
  }
  for (int b : {1, 5, 15}) {
    filters::RadiusParams rp;
    rp.radius = radius;
    rp.min_neighbors = b;
    const auto ours = filters::radius_outlier_removal(c, rp).kept;
    const auto theirs = pcl_ror(c, radius, b);
    EXPECT_EQ(sym_diff(ours, theirs), 0u) << name << " radius r=" << radius << " b=" << b << ": "
                                          << ours.size() << " vs PCL " << theirs.size();
  }
}

}  // namespace

TEST(PclParity, RealScans) {
  SLAMPOST_REQUIRE_DATA("scans/bun0.pcd");
  for (auto [file, r] : {std::pair{"scans/bun0.pcd", 0.02}, std::pair{"scans/milk.pcd", 0.005},
                         std::pair{"scans/office1.pcd", 0.03},
                         std::pair{"scans/table_scene_mug_stereo_textured.pcd", 0.01}}) {
    compare(test::parity_scan(file), file, r);
  }
}

TEST(PclParity, RandomCloudsWithOutliers) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    sim::ShapeParams p;
    p.shape = seed == 1 ? sim::Shape::Sphere : sim::Shape::Planes;
    p.points = 20000;
    p.noise = 0.003;
    p.outlier_fraction = 0.05;
    p.seed = seed;
    compare(sim::sample_shape(p), "random seed " + std::to_string(seed), 0.03);
  }
}

// vSLAM maps hold clusters of identical points; slampost's search indexes each position once
// (and its statistical filter takes the kd-tree path when the grid's cells would be quadratic):
// the kept sets stay PCL's.
TEST(PclParity, CloudsWithDuplicateClusters) {
  PointCloud c;
  c.positions = test::noisy_planes(20000, 0.003, 0.05, 9).positions;
  const Eigen::Vector3f on_surface = c.positions[100], far_point = c.positions.back() * 3.0f;
  c.positions.resize(c.size() + 3000, on_surface);      // a cluster larger than the grid's cells
  c.positions.resize(c.size() + 500, far_point);        // an isolated cluster
  c.positions.resize(c.size() + 60, c.positions[200]);  // just above k
  compare(c, "planes with duplicate clusters", 0.03);
}
