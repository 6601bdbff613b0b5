#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <bit>
#include <cmath>
#include <functional>
#include <limits>
#include <set>

#include "../src/upsample/fit.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/sim/shapes.hpp"
#include "slampost/upsample/mls.hpp"
#include "test_util.hpp"

using namespace slampost;
using upsample::Method;
using upsample::MlsParams;
using upsample::Projection;

namespace {

PointCloud bun0() {
  return io::read_cloud(test::data_file("scans/bun0.pcd")).cloud;
}

MlsParams bun_params(Method m) {
  MlsParams p;
  p.search_radius = 0.03;
  p.order = 2;
  p.method = m;
  p.compute_normals = true;
  return upsample::pcl_compatible(p);
}

// Brute-force transcription of PCL's MLS fit + SIMPLE query projection, with dynamic matrices
// and an iterative eigen solver: the oracle for the optimised kernel.
struct OracleOut {
  bool fitted = false;
  Eigen::Vector3d point, normal;
  double curvature = 0;
};
OracleOut oracle_none(const PointCloud& c, std::size_t i, double R, int order) {
  OracleOut o;
  const Eigen::Vector3d q = c.positions[i].cast<double>();
  std::vector<Eigen::Vector3d> nb;
  for (const auto& p : c.positions)
    if ((p.cast<double>() - q).norm() <= R) nb.push_back(p.cast<double>());
  if (nb.size() < 3) return o;
  Eigen::Vector3d cen = Eigen::Vector3d::Zero();
  for (const auto& p : nb) cen += p;
  cen /= static_cast<double>(nb.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : nb) cov += (p - cen) * (p - cen).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  const Eigen::Vector3d n = es.eigenvectors().col(0);
  o.fitted = true;
  o.curvature = es.eigenvalues()(0) / cov.trace();
  const Eigen::Vector3d mean = q - (q - cen).dot(n) * n;
  const Eigen::Vector3d v = n.unitOrthogonal(), u = n.cross(v);
  const int nc = (order + 1) * (order + 2) / 2;
  o.point = mean;
  o.normal = n;
  if (order > 1 && static_cast<int>(nb.size()) >= nc) {
    Eigen::MatrixXd P(nc, static_cast<Eigen::Index>(nb.size()));
    Eigen::VectorXd w(static_cast<Eigen::Index>(nb.size())),
        f(static_cast<Eigen::Index>(nb.size()));
    for (std::size_t k = 0; k < nb.size(); ++k) {
      const Eigen::Vector3d d = nb[k] - mean;
      const auto kk = static_cast<Eigen::Index>(k);
      w(kk) = std::exp(-d.squaredNorm() / (R * R));
      f(kk) = d.dot(n);
      int j = 0;
      for (int a = 0; a <= order; ++a)
        for (int b = 0; b <= order - a; ++b)
          P(j++, kk) = std::pow(d.dot(u), a) * std::pow(d.dot(v), b);
    }
    const Eigen::MatrixXd Pw = P * w.asDiagonal();
    const Eigen::VectorXd cc = (Pw * P.transpose()).llt().solve(Pw * f);
    o.point = mean + cc[0] * n;
    o.normal = (n - cc[order + 1] * u - cc[1] * v).normalized();
  }
  return o;
}

// Noisy samples of analytic surfaces with their exact distance functions.
struct Surface {
  PointCloud cloud;
  std::function<double(const Eigen::Vector3d&)> distance;
  /// Away from the plane's and cylinder's borders, where the fit is one-sided.
  std::function<bool(const Eigen::Vector3d&)> interior = [](const Eigen::Vector3d&) {
    return true;
  };
};
/// n samples of a sim shape with Gaussian noise along the normal.
PointCloud noisy_shape(sim::Shape shape, std::size_t n, double noise, std::uint64_t seed) {
  sim::ShapeParams sp;
  sp.shape = shape;
  sp.points = n;
  sp.noise = noise;
  sp.seed = seed;
  return sim::sample_shape(sp);
}
Surface noisy_sphere(std::size_t n, double noise, std::uint64_t seed) {
  return {noisy_shape(sim::Shape::Sphere, n, noise, seed),
          [](const Eigen::Vector3d& p) { return std::abs(p.norm() - 1.0); }};
}
Surface noisy_plane(std::size_t n, double noise, std::uint64_t seed) {
  return {noisy_shape(sim::Shape::Plane, n, noise, seed),
          [](const Eigen::Vector3d& p) { return std::abs(p.z()); },
          [](const Eigen::Vector3d& q) { return std::abs(q.x()) < 0.4 && std::abs(q.y()) < 0.4; }};
}
Surface noisy_cylinder(std::size_t n, double noise, std::uint64_t seed) {
  Rng rng(seed);
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    const double a = 2 * M_PI * rng.uniform(), h = 2.0 * rng.uniform() - 1.0,
                 r = 0.5 + noise * rng.normal();
    c.positions.emplace_back(static_cast<float>(r * std::cos(a)),
                             static_cast<float>(r * std::sin(a)), static_cast<float>(h));
  }
  return {c, [](const Eigen::Vector3d& p) { return std::abs(p.head<2>().norm() - 0.5); },
          [](const Eigen::Vector3d& q) { return std::abs(q.z()) < 0.85; }};
}

/// p running method m on a fine grid: disc radius 0.01, step 0.005, voxels 0.01, one dilation,
/// `density` points per disc.
void set_method(MlsParams& p, Method m, int density) {
  p.method = m;
  p.upsampling_radius = 0.01;
  p.upsampling_step = 0.005;
  p.point_density = density;
  p.voxel_size = 0.01;
  p.dilation_iterations = 1;
}

double rms_distance(const PointCloud& c, const std::function<double(const Eigen::Vector3d&)>& dist,
                    const std::function<bool(const Eigen::Vector3d&)>& use = nullptr) {
  double s = 0;
  std::size_t m = 0;
  for (const auto& p : c.positions) {
    const Eigen::Vector3d q = p.cast<double>();
    if (use && !use(q)) continue;
    s += dist(q) * dist(q);
    ++m;
  }
  return m ? std::sqrt(s / static_cast<double>(m)) : 0.0;
}

bool same_cloud(const upsample::MlsResult& a, const upsample::MlsResult& b) {
  if (a.cloud.size() != b.cloud.size() || a.source != b.source) return false;
  for (std::size_t i = 0; i < a.cloud.size(); ++i)
    if (a.cloud.positions[i] != b.cloud.positions[i]) return false;
  return a.cloud.normals == b.cloud.normals;
}

}  // namespace

TEST(Mls, Bun0PclUnitTestNone) {
  SLAMPOST_REQUIRE_DATA("scans/bun0.pcd");
  const PointCloud c = bun0();
  const auto r = upsample::mls(c, bun_params(Method::None));
  ASSERT_EQ(r.cloud.size(), 397u);
  EXPECT_EQ(r.fitted, 397u);
  EXPECT_NEAR(r.cloud.positions[0].x(), 0.005417, 1e-3);
  EXPECT_NEAR(r.cloud.positions[0].y(), 0.113463, 1e-3);
  EXPECT_NEAR(r.cloud.positions[0].z(), 0.040715, 1e-3);
  EXPECT_NEAR(std::abs(r.cloud.normals[0].x()), 0.111894, 1e-3);
  EXPECT_NEAR(std::abs(r.cloud.normals[0].y()), 0.594906, 1e-3);
  EXPECT_NEAR(std::abs(r.cloud.normals[0].z()), 0.795969, 1e-3);
  const Attribute* curv = r.cloud.find_attribute("curvature");
  ASSERT_NE(curv, nullptr);
  EXPECT_NEAR(curv->values[0], 0.012019, 1e-3);
}

TEST(Mls, Bun0PclUnitTestUpsamplers) {
  SLAMPOST_REQUIRE_DATA("scans/bun0.pcd");
  const PointCloud c = bun0();
  MlsParams p = bun_params(Method::SampleLocalPlane);
  p.upsampling_radius = 0.025;
  p.upsampling_step = 0.01;
  EXPECT_EQ(upsample::mls(c, p).cloud.size(), 6352u);
  EXPECT_EQ(upsample::sample_local_plane_count(0.025, 0.01), 16u);

  p = bun_params(Method::RandomUniformDensity);
  p.point_density = 100;
  EXPECT_EQ(upsample::mls(c, p).cloud.size(), 457u);

  p = bun_params(Method::VoxelGridDilation);
  p.voxel_size = 0.005;
  const std::size_t expected[] = {391, 3920, 8149};
  for (int it = 0; it <= 2; ++it) {
    p.dilation_iterations = it;
    EXPECT_EQ(upsample::mls(c, p).cloud.size(), expected[it]) << it << " iterations";
  }
  p.dilation_iterations = 5;
  const auto r5 = upsample::mls(c, p);
  EXPECT_NEAR(static_cast<double>(r5.cloud.size()), 25483.0, 2.0);
  EXPECT_EQ(r5.dilation_iterations_done, 5);
}

TEST(Mls, MatchesBruteForceOracle) {
  for (int order : {0, 1, 2, 3}) {
    const Surface s = noisy_sphere(3000, 0.003, 11);
    MlsParams p;
    p.search_radius = 0.12;
    p.order = order;
    p.compute_normals = true;
    p = upsample::pcl_compatible(p);
    const auto r = upsample::mls(s.cloud, p);
    std::vector<std::size_t> out_of(s.cloud.size(), SIZE_MAX);
    for (std::size_t j = 0; j < r.source.size(); ++j) out_of[r.source[j]] = j;
    std::size_t checked = 0;
    for (std::size_t i = 0; i < s.cloud.size(); i += 7) {
      const OracleOut o = oracle_none(s.cloud, i, p.search_radius, order);
      ASSERT_EQ(o.fitted, out_of[i] != SIZE_MAX) << i;
      if (!o.fitted) continue;
      const std::size_t j = out_of[i];
      EXPECT_LT((r.cloud.positions[j].cast<double>() - o.point).norm(), 2e-6)
          << "order " << order << " point " << i;
      EXPECT_GT(std::abs(r.cloud.normals[j].cast<double>().dot(o.normal)), 1 - 1e-6);
      EXPECT_NEAR(r.cloud.find_attribute("curvature")->values[j], o.curvature, 1e-6);
      ++checked;
    }
    EXPECT_GT(checked, 400u);
  }
}

TEST(Mls, AnalyticSurfacesResidualBelowNoise) {
  const double noise = 0.004;
  for (const Surface& s : {noisy_sphere(20000, noise, 3), noisy_plane(20000, noise, 4),
                           noisy_cylinder(20000, noise, 5)}) {
    const auto& interior = s.interior;
    const double raw = rms_distance(s.cloud, s.distance, interior);
    EXPECT_NEAR(raw, noise, 0.2 * noise);
    MlsParams p;
    p.search_radius = 0.08;
    for (Method m : {Method::None, Method::SampleLocalPlane, Method::RandomUniformDensity,
                     Method::VoxelGridDilation}) {
      set_method(p, m, 200);
      const auto r = upsample::mls(s.cloud, p);
      const double res = rms_distance(r.cloud, s.distance, interior);
      EXPECT_LT(res, 0.5 * noise) << upsample::to_string(m) << ": residual " << res << " vs noise "
                                  << noise;
      EXPECT_GT(r.cloud.size(), s.cloud.size() / 2);
    }
    // Order 3 (its own closed-form height and gradient) on the sample-local-plane samples.
    p.order = 3;
    p.search_radius = 0.1;
    p.method = Method::SampleLocalPlane;
    const auto r3 = upsample::mls(s.cloud, p);
    EXPECT_LT(rms_distance(r3.cloud, s.distance, interior), 0.5 * noise) << "order 3";
  }
}

TEST(Mls, CountsMatchFormulas) {
  const Surface s = noisy_sphere(4000, 0.002, 8);
  const double R = 0.1;
  // Brute-force neighbour counts (the point itself included).
  std::vector<std::size_t> nb(s.cloud.size(), 0);
  for (std::size_t i = 0; i < s.cloud.size(); ++i)
    for (const auto& q : s.cloud.positions)
      nb[i] += (q.cast<double>() - s.cloud.positions[i].cast<double>()).norm() <= R;
  MlsParams p;
  p.search_radius = R;
  p = upsample::pcl_compatible(p);
  p.method = Method::SampleLocalPlane;
  p.upsampling_radius = 0.02;
  p.upsampling_step = 0.007;
  const std::size_t g = upsample::sample_local_plane_count(0.02, 0.007);
  EXPECT_EQ(upsample::mls(s.cloud, p).cloud.size(), g * s.cloud.size());
  for (int density : {30, 100, 400}) {
    p.method = Method::RandomUniformDensity;
    p.point_density = density;
    std::size_t expect = 0;
    for (auto k : nb)
      expect += static_cast<std::size_t>(
          std::max(1.0, std::floor(density / 2.0 / static_cast<double>(k))));
    const auto r = upsample::mls(s.cloud, p);
    EXPECT_EQ(r.cloud.size(), expect) << density;
    p.seed = 99;
    const auto r2 = upsample::mls(s.cloud, p);
    EXPECT_EQ(r2.cloud.size(), expect);
    if (density == 400) {
      EXPECT_FALSE(same_cloud(r, r2)) << "the seed must change the samples";
    }
    p.seed = 0;
  }
  // Voxel dilation: a brute-force voxel set (std::set, integer cells) of the same grid.
  p.method = Method::VoxelGridDilation;
  p.voxel_size = 0.03;
  for (int it : {0, 1, 3}) {
    p.dilation_iterations = it;
    Eigen::Vector3f lo = s.cloud.positions[0], hi = lo;
    for (const auto& q : s.cloud.positions) {
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
    const float v = 0.03f;
    lo -= Eigen::Vector3f::Constant(v * static_cast<float>(it + 1));
    std::set<std::array<int, 3>> cells;
    for (const auto& q : s.cloud.positions) {
      std::array<int, 3> c{};
      for (int a = 0; a < 3; ++a)
        c[static_cast<std::size_t>(a)] = static_cast<int>((q[a] - lo[a]) / v);
      for (int dx = -it; dx <= it; ++dx)
        for (int dy = -it; dy <= it; ++dy)
          for (int dz = -it; dz <= it; ++dz) cells.insert({c[0] + dx, c[1] + dy, c[2] + dz});
    }
    const auto r = upsample::mls(s.cloud, p);
    EXPECT_EQ(r.voxels, cells.size()) << it;
    EXPECT_EQ(r.cloud.size(), cells.size()) << it;  // every point is fitted here
  }
}

TEST(Mls, DeterministicForAnyThreadCount) {
  const Surface s = noisy_cylinder(12000, 0.003, 21);
  MlsParams p;
  p.search_radius = 0.06;
  p.compute_normals = true;
  for (Projection pr : {Projection::None, Projection::Simple, Projection::Orthogonal})
    for (Method m : {Method::None, Method::SampleLocalPlane, Method::RandomUniformDensity,
                     Method::VoxelGridDilation}) {
      p.projection = pr;
      set_method(p, m, 60);
      p.seed = 5;
      p.parallel.threads = 1;
      const auto a = upsample::mls(s.cloud, p);
      p.parallel.threads = 2;
      const auto b = upsample::mls(s.cloud, p);
      const auto c = upsample::mls(s.cloud, p);
      EXPECT_TRUE(same_cloud(a, b)) << upsample::to_string(m) << " / " << upsample::to_string(pr);
      EXPECT_TRUE(same_cloud(b, c));
    }
}

TEST(Mls, OrthogonalProjectionIsClosestPoint) {
  // On a sphere the orthogonal projection of the query lands nearer to the query than the
  // simple one, and both land on the surface within the noise.
  const Surface s = noisy_sphere(20000, 0.003, 31);
  MlsParams p;
  p.search_radius = 0.08;
  p.projection = Projection::Simple;
  const auto simple = upsample::mls(s.cloud, p);
  p.projection = Projection::Orthogonal;
  const auto orth = upsample::mls(s.cloud, p);
  ASSERT_EQ(simple.cloud.size(), orth.cloud.size());
  double ds = 0, dort = 0;
  for (std::size_t i = 0; i < s.cloud.size(); ++i) {
    ds += (simple.cloud.positions[i] - s.cloud.positions[i]).norm();
    dort += (orth.cloud.positions[i] - s.cloud.positions[i]).norm();
  }
  EXPECT_LE(dort, ds * (1 + 1e-9));
  EXPECT_LT(rms_distance(orth.cloud, s.distance), 0.5 * 0.003);
}

TEST(Mls, UnfittedPointsDropOrKeep) {
  Surface s = noisy_plane(5000, 0.001, 2);
  // A cloud whose attribute is shorter than its positions is bad input, not a crash.
  PointCloud broken = s.cloud;
  broken.positions.emplace_back(0.f, 0.f, 0.f);
  MlsParams bp;
  bp.search_radius = 0.05;
  EXPECT_THROW(upsample::mls(broken, bp), InputError);
  s.cloud.attributes.clear();
  s.cloud.positions.emplace_back(5.f, 5.f, 5.f);  // isolated: no neighbours
  s.cloud.positions.emplace_back(-5.f, 5.f, 1.f);
  for (int k = 0; k < 4; ++k)
    s.cloud.positions.emplace_back(7.f, 7.f, 7.f);  // coincident: degenerate
  s.cloud.add_attribute("label", ScalarType::UInt8, 3.0);
  MlsParams p;
  p.search_radius = 0.05;
  p.compute_normals = true;
  auto r = upsample::mls(s.cloud, p);
  EXPECT_EQ(r.unfitted, 2u);
  EXPECT_EQ(r.degenerate, 4u);
  EXPECT_EQ(r.cloud.size(), 5000u);
  ASSERT_NE(r.cloud.find_attribute("label"), nullptr);
  EXPECT_EQ(r.cloud.find_attribute("label")->values.size(), r.cloud.size());
  p.unfitted = upsample::Unfitted::Keep;
  p.bounds_margin = std::numeric_limits<double>::infinity();
  r = upsample::mls(s.cloud, p);
  EXPECT_EQ(r.cloud.size(), 5006u);
  EXPECT_EQ(r.kept_unfitted, 6u);
  EXPECT_EQ(r.cloud.positions[5000], Eigen::Vector3f(5.f, 5.f, 5.f));
  EXPECT_EQ(r.cloud.normals[5000], Eigen::Vector3f::Zero());
}

TEST(Mls, GuardRails) {
  const Surface s = noisy_sphere(5000, 0.002, 3);
  MlsParams p;
  p.search_radius = 0.1;
  p.method = Method::SampleLocalPlane;
  p.upsampling_radius = 0.05;
  p.upsampling_step = 0.005;
  const std::size_t per = upsample::sample_local_plane_count(0.05, 0.005);
  p.max_output_points = 100000;
  ASSERT_GT(per * 5000, p.max_output_points);
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
  p.output_limit = upsample::OutputLimit::Cap;
  auto r = upsample::mls(s.cloud, p);
  EXPECT_EQ(r.cloud.size() + r.dropped_outside_bounds, 100000u);
  EXPECT_EQ(r.capped, per * 5000 - 100000);
  // Voxel dilation stops before it passes the limit.
  p.method = Method::VoxelGridDilation;
  p.voxel_size = 0.01;
  p.dilation_iterations = 50;
  p.max_output_points = 400000;
  r = upsample::mls(s.cloud, p);
  EXPECT_LT(r.dilation_iterations_done, 50);
  EXPECT_LE(r.voxels, 400000u);
  p.output_limit = upsample::OutputLimit::Fail;
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
  // The bounding-box margin: nothing outside the input box grown by it.
  p.max_output_points = 50'000'000;
  p.dilation_iterations = 4;
  p.bounds_margin = 0.0;
  r = upsample::mls(s.cloud, p);
  EXPECT_GT(r.dropped_outside_bounds, 0u);
  const BoundingBox bb = bounding_box(s.cloud);
  for (const auto& q : r.cloud.positions)
    EXPECT_TRUE((q.array() >= bb.min.array()).all() && (q.array() <= bb.max.array()).all());
  // Tiny voxels over a huge extent: a clear error instead of an overflowing grid.
  PointCloud far = s.cloud;
  far.attributes.clear();
  far.positions.emplace_back(1e6f, 0.f, 0.f);
  p.voxel_size = 1e-4;
  EXPECT_THROW(upsample::mls(far, p), ParameterError);
}

TEST(Mls, BadParameters) {
  const Surface s = noisy_sphere(100, 0.0, 1);
  MlsParams p;
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);  // no radius
  p.search_radius = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
  p.search_radius = 0.1;
  p.order = 4;
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
  p.order = 2;
  p.method = Method::SampleLocalPlane;
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
  p.method = Method::RandomUniformDensity;
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
  p.method = Method::VoxelGridDilation;
  p.voxel_size = -1;
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
  EXPECT_THROW(upsample::method_from_string("mls"), ParameterError);
  EXPECT_EQ(upsample::method_from_string("voxel-grid-dilation"), Method::VoxelGridDilation);
  MlsParams ok;
  ok.search_radius = 1.0;
  EXPECT_EQ(upsample::mls(PointCloud{}, ok).cloud.size(), 0u);
}

TEST(Mls, CubicSurfaceNeedsOrderThree) {
  // Noise-free samples of a cubic height field: order 3 reproduces it far better than order 2
  // (checks the order-3 height/gradient closed forms of the projections).
  auto h = [](double x, double y) {
    return 0.8 * x * x * x - 0.6 * x * x * y + 0.9 * x * y * y + 0.7 * y * y * y + 0.3 * x * x;
  };
  Rng rng(17);
  PointCloud c;
  for (int i = 0; i < 20000; ++i) {
    const double x = rng.uniform() - 0.5, y = rng.uniform() - 0.5;
    c.positions.emplace_back(static_cast<float>(x), static_cast<float>(y),
                             static_cast<float>(h(x, y)));
  }
  auto resid = [&](const PointCloud& out) {
    double s = 0;
    std::size_t m = 0;
    for (const auto& q : out.positions) {
      if (std::abs(q.x()) > 0.4 || std::abs(q.y()) > 0.4) continue;
      const double d = q.z() - h(q.x(), q.y());
      s += d * d;
      ++m;
    }
    return std::sqrt(s / static_cast<double>(m));
  };
  MlsParams p;
  p.search_radius = 0.06;
  p.method = Method::SampleLocalPlane;
  p.upsampling_radius = 0.03;
  p.upsampling_step = 0.015;
  for (Projection pr : {Projection::Simple, Projection::Orthogonal}) {
    p.projection = pr;
    p.order = 2;
    const double r2 = resid(upsample::mls(c, p).cloud);
    p.order = 3;
    const double r3 = resid(upsample::mls(c, p).cloud);
    EXPECT_LT(r3, 0.2 * r2) << "order 2: " << r2 << ", order 3: " << r3;
    EXPECT_LT(r3, 2e-5);
    // The smoothed points (NONE) too, with the projection under test.
    p.method = Method::None;
    p.order = 3;
    EXPECT_LT(resid(upsample::mls(c, p).cloud), 2e-5) << upsample::to_string(pr);
    p.method = Method::SampleLocalPlane;
  }
}

// Clusters of identical points (vSLAM maps have them) made every fit of the cluster scan the
// whole cluster: quadratic. Now one fit per exact position is computed and copied; the fits are
// the same bits as fitting every point (share_identical false), for every order, on a sphere
// with clusters on the surface (valid fits), off it, and far away (unfitted).
TEST(Mls, IdenticalClustersShareOneFitWithTheSameBits) {
  PointCloud c = noisy_sphere(3000, 0.003, 5).cloud;
  const Eigen::Vector3f on = c.positions[17], off = c.positions[400] * 1.02f;
  for (int i = 0; i < 2000; ++i) c.positions.push_back(on);
  for (int i = 0; i < 300; ++i) c.positions.push_back(off);
  for (int i = 0; i < 500; ++i) c.positions.push_back({5, 5, 5});
  for (int i = 0; i < 200; ++i) c.positions.push_back({0.0f, -0.0f, 1.0f});  // -0: its own
  for (int i = 0; i < 200; ++i) c.positions.push_back({0.0f, 0.0f, 1.0f});   // position
  for (int order : {0, 1, 2, 3}) {
    MlsParams p;
    p.search_radius = 0.15;
    p.order = order;
    p = upsample::pcl_compatible(p);
    const search::CellGrid grid(std::span<const Eigen::Vector3f>(c.positions),
                                p.search_radius * (1 + 1e-5), std::size_t{1} << 22);
    const auto shared = upsample::detail::fit_all(grid, c.size(), p, order, true);
    const auto each = upsample::detail::fit_all(grid, c.size(), p, order, false);
    std::size_t valid = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      const auto &a = shared[i], &b = each[i];
      ASSERT_EQ(a.state, b.state) << "order " << order << " point " << i;
      ASSERT_EQ(a.neighbors, b.neighbors);
      ASSERT_EQ(a.poly_failed, b.poly_failed);
      if (!b.valid()) continue;
      ++valid;
      auto bits = [](double x) { return std::bit_cast<std::uint64_t>(x); };
      for (int k = 0; k < 3; ++k) {
        ASSERT_EQ(bits(a.mean[k]), bits(b.mean[k])) << "order " << order << " point " << i;
        ASSERT_EQ(bits(a.n[k]), bits(b.n[k]));
        ASSERT_EQ(bits(a.u[k]), bits(b.u[k]));
        ASSERT_EQ(bits(a.v[k]), bits(b.v[k]));
      }
      ASSERT_EQ(bits(a.curvature), bits(b.curvature));
      if (b.state == upsample::detail::FitState::Polynomial) {
        for (int k = 0; k < upsample::detail::coeff_count(order); ++k)
          ASSERT_EQ(bits(a.c[static_cast<std::size_t>(k)]), bits(b.c[static_cast<std::size_t>(k)]));
      }
    }
    EXPECT_GT(valid, 4000u) << "order " << order;
  }
}

TEST(Mls, MinNeighborsUnfitsSparseFitsAndLeavesTheOthersBitIdentical) {
  Surface s = noisy_plane(3000, 0.001, 4);
  s.cloud.attributes.clear();
  // A false match far above the plane with two companions: 3 points within R of each other,
  // enough for PCL's fit (a plane through the three), not for a fit of 4.
  s.cloud.positions.emplace_back(0.2f, 0.2f, 0.5f);
  s.cloud.positions.emplace_back(0.21f, 0.2f, 0.5f);
  s.cloud.positions.emplace_back(0.2f, 0.21f, 0.51f);
  MlsParams p;
  p.search_radius = 0.08;
  p.method = Method::VoxelGridDilation;
  p.voxel_size = 0.01;
  p.dilation_iterations = 2;
  const auto pcl = upsample::mls(s.cloud, p);
  EXPECT_EQ(pcl.unfitted, 0u);
  std::size_t blob = 0;
  for (std::uint32_t src : pcl.source) blob += src >= 3000;
  EXPECT_GT(blob, 0u);  // the companions grow a blob at z 0.5
  p.min_neighbors = 4;
  const auto four = upsample::mls(s.cloud, p);
  EXPECT_EQ(four.unfitted, 3u);
  std::vector<Eigen::Vector3f> plane_pcl, plane_four;
  for (std::size_t k = 0; k < pcl.source.size(); ++k)
    if (pcl.source[k] < 3000) plane_pcl.push_back(pcl.cloud.positions[k]);
  for (std::size_t k = 0; k < four.source.size(); ++k) {
    EXPECT_LT(four.source[k], 3000u);
    plane_four.push_back(four.cloud.positions[k]);
  }
  // Every plane point (3,000 on the unit square) has more than 10 within R: its voxels and their
  // projections stay.
  EXPECT_EQ(plane_four, plane_pcl);
  p.min_neighbors = 2;
  EXPECT_THROW(upsample::mls(s.cloud, p), ParameterError);
}
