// upsample::refine_onto_surface and upsample::near_support (refine.hpp) against brute force and
// analytic surfaces, and the upsampler stages' refine_radius and max_distance against them.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "slampost/core/error.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/upsample/refine.hpp"

using namespace slampost;

namespace {

/// Points on the sphere of radius rho about the origin, random directions, optional normal noise.
PointCloud sphere(std::size_t n, double rho, double noise, unsigned seed) {
  std::mt19937 g(seed);
  std::normal_distribution<double> N(0.0, 1.0);
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Vector3d d(N(g), N(g), N(g));
    d.normalize();
    c.positions.push_back((d * (rho + noise * N(g))).cast<float>());
  }
  return c;
}

/// The definition, by brute force: the support points within R of q (inclusive), the plane
/// through their centroid (smallest eigenvector of their covariance), q's foot on it, the order-2
/// height polynomial fitted by least squares with weights exp(-d^2 / R^2) (d from the foot), and
/// the foot raised by the polynomial's height at the foot. Fewer than `need` points: q unchanged;
/// fewer than 30 (5 x 6 coefficients): the foot.
Eigen::Vector3d brute(const Eigen::Vector3d& q, const PointCloud& sup, double R, std::size_t need) {
  std::vector<Eigen::Vector3d> nb;
  for (const auto& x : sup.positions)
    if ((x.cast<double>() - q).norm() <= R) nb.push_back(x.cast<double>());
  if (nb.size() < need) return q;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& x : nb) c += x;
  c /= static_cast<double>(nb.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& x : nb) cov += (x - c) * (x - c).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  const Eigen::Vector3d n = es.eigenvectors().col(0);
  const Eigen::Vector3d foot = q + (c - q).dot(n) * n;
  if (nb.size() < 30) return foot;
  const Eigen::Vector3d v = n.unitOrthogonal(), u = n.cross(v);
  Eigen::MatrixXd A(static_cast<Eigen::Index>(nb.size()), 6);
  Eigen::VectorXd b(static_cast<Eigen::Index>(nb.size()));
  for (std::size_t j = 0; j < nb.size(); ++j) {
    const Eigen::Vector3d e = nb[j] - foot;
    const double w = std::sqrt(std::exp(-e.squaredNorm() / (R * R)));
    const double uu = e.dot(u), vv = e.dot(v);
    const auto r = static_cast<Eigen::Index>(j);
    A.row(r) << w, w * vv, w * vv * vv, w * uu, w * uu * vv, w * uu * uu;
    b(r) = w * e.dot(n);
  }
  const Eigen::VectorXd coef = A.colPivHouseholderQr().solve(b);
  return foot + coef(0) * n;
}

}  // namespace

TEST(Refine, EqualsBruteForceForAnyThreadCount) {
  const PointCloud sup = sphere(3000, 1.0, 0.01, 3);
  PointCloud q = sphere(400, 1.0, 0.08, 4);
  for (int i = 0; i < 10; ++i) q.positions.emplace_back(3.0f, 3.0f, static_cast<float>(i));  // far
  upsample::RefineParams p;
  p.radius = 0.25;
  p.min_neighbors = 6;
  PointCloud one = q, two = q;
  p.parallel = Parallel{1};
  const auto r1 = upsample::refine_onto_surface(one, sup, p);
  p.parallel = Parallel{2};
  const auto r2 = upsample::refine_onto_surface(two, sup, p);
  EXPECT_EQ(one.positions, two.positions);
  EXPECT_EQ(r1.moved, r2.moved);
  EXPECT_GE(r1.unfitted, 10u);  // the far ten, and any sphere point with too few neighbours
  EXPECT_EQ(r1.moved + r1.unfitted + r1.too_far, q.size());
  for (std::size_t i = 0; i < q.size(); ++i) {
    const Eigen::Vector3d want = brute(q.positions[i].cast<double>(), sup, p.radius, 6);
    EXPECT_LT((one.positions[i].cast<double>() - want).norm(), 1e-5) << i;
  }
}

TEST(Refine, MovesPointsOntoAnalyticSurfaces) {
  // A plane: every point within reach lands on it (to float rounding).
  PointCloud plane;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j)
      plane.positions.emplace_back(0.02f * static_cast<float>(i), 0.02f * static_cast<float>(j),
                                   0.5f);
  std::mt19937 g(1);
  std::uniform_real_distribution<float> U(0.2f, 1.0f), H(-0.03f, 0.03f);
  PointCloud q;
  for (int i = 0; i < 500; ++i) q.positions.emplace_back(U(g), U(g), 0.5f + H(g));
  upsample::RefineParams p;
  p.radius = 0.1;
  auto r = upsample::refine_onto_surface(q, plane, p);
  EXPECT_EQ(r.moved, q.size());
  for (const auto& x : q.positions) EXPECT_NEAR(x.z(), 0.5f, 1e-5f);
  // A sphere sampled without noise: refined points lie much nearer to it than before.
  const PointCloud sup = sphere(20000, 1.0, 0.0, 5);
  PointCloud s = sphere(2000, 1.0, 0.03, 6);
  double before = 0, after = 0;
  for (const auto& x : s.positions) before += std::abs(x.cast<double>().norm() - 1.0);
  p.radius = 0.15;
  p.iterations = 2;
  r = upsample::refine_onto_surface(s, sup, p);
  EXPECT_EQ(r.moved, s.size());
  for (const auto& x : s.positions) after += std::abs(x.cast<double>().norm() - 1.0);
  EXPECT_LT(after, 0.05 * before);
  EXPECT_LT(after / static_cast<double>(s.size()), 1e-3);
}

TEST(Refine, NearSupportEqualsBruteForceAndRefusesBadParameters) {
  const PointCloud sup = sphere(500, 1.0, 0.0, 8);
  const PointCloud pts = sphere(3000, 1.0, 0.2, 9);
  for (const double d : {0.01, 0.05, 0.3}) {
    const auto r = upsample::near_support(pts, sup, d, Parallel{2});
    std::vector<std::uint32_t> kept, removed;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      bool near = false;
      for (const auto& x : sup.positions)
        near |= (x.cast<double>() - pts.positions[i].cast<double>()).squaredNorm() <= d * d;
      (near ? kept : removed).push_back(static_cast<std::uint32_t>(i));
    }
    EXPECT_EQ(r.kept, kept) << d;
    EXPECT_EQ(r.removed, removed) << d;
  }
  EXPECT_EQ(upsample::near_support(pts, PointCloud{}, 1.0, Parallel{1}).removed.size(), pts.size());
  EXPECT_THROW(upsample::near_support(pts, sup, 0.0, Parallel{1}), ParameterError);
  EXPECT_THROW(upsample::near_support(pts, sup, NAN, Parallel{1}), ParameterError);
  PointCloud q = pts;
  upsample::RefineParams p;
  EXPECT_THROW(upsample::refine_onto_surface(q, sup, p), ParameterError);  // radius 0
  p.radius = 0.1;
  p.iterations = 0;
  EXPECT_THROW(upsample::refine_onto_surface(q, sup, p), ParameterError);
  p.iterations = 1;
  p.min_neighbors = 2;
  EXPECT_THROW(upsample::refine_onto_surface(q, sup, p), ParameterError);
  p.min_neighbors = 3;
  p.order = 4;
  EXPECT_THROW(upsample::refine_onto_surface(q, sup, p), ParameterError);
  EXPECT_EQ(q.positions, pts.positions);  // refused before any change
}

TEST(Refine, TheStageRefinesThenDropsFarOutputsAsTheFunctions) {
  using namespace pipeline;
  const PointCloud c = sphere(4000, 1.0, 0.01, 11);
  const Parallel par{2};
  Stage v = make_stage("voxel-grid-dilation", "here");
  v.set("search_radius", search::Length{4.0, true});
  v.set("iterations", 3.0);
  const StageResult plain = run_stage(v, c, {nullptr, par});
  v.set("refine_radius", search::Length{5.0, true});
  const StageResult refined = run_stage(v, c, {nullptr, par});
  const double sp = search::compute_spacing(c, par).median;
  upsample::RefineParams p;
  p.radius = 5 * sp;
  p.min_neighbors = 3;
  p.parallel = par;
  PointCloud want = plain.mls.cloud;
  const auto fr = upsample::refine_onto_surface(want, c, p);
  ASSERT_GT(fr.moved, 0u);
  EXPECT_EQ(refined.mls.cloud.positions, want.positions);
  bool said = false;
  for (const auto& [name, value] : refined.statistics)
    said |= name == "refined" && value == static_cast<double>(fr.moved);
  EXPECT_TRUE(said);
  v.set("max_distance", search::Length{1.0, true});
  const StageResult near = run_stage(v, c, {nullptr, par});
  const auto k = upsample::near_support(want, c, sp, par);
  ASSERT_GT(k.removed.size(), 0u);
  EXPECT_EQ(near.mls.cloud.positions, want.select(k.kept).positions);
  ASSERT_EQ(near.mls.source.size(), k.kept.size());
  for (std::size_t i = 0; i < k.kept.size(); ++i)
    EXPECT_EQ(near.mls.source[i], plain.mls.source[k.kept[i]]);
}
