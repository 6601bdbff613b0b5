#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "slampost/core/error.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/search/mesh_distance.hpp"
#include "slampost/sim/shapes.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

TriangleMesh unit_square() {
  TriangleMesh m;
  m.vertices.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  return m;
}

// An icosphere-like mesh: a UV sphere of radius 1.
TriangleMesh uv_sphere(int nu, int nv) {
  TriangleMesh m;
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const double th = M_PI * j / nv, ph = 2 * M_PI * i / nu;
      m.vertices.positions.emplace_back(static_cast<float>(std::sin(th) * std::cos(ph)), static_cast<float>(std::sin(th) * std::sin(ph)),
                                        static_cast<float>(std::cos(th)));
    }
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const auto a = static_cast<std::uint32_t>(j * nu + i), b = static_cast<std::uint32_t>(j * nu + (i + 1) % nu);
      const auto c = static_cast<std::uint32_t>((j + 1) * nu + i), d = static_cast<std::uint32_t>((j + 1) * nu + (i + 1) % nu);
      m.triangles.push_back({a, b, d});
      m.triangles.push_back({a, d, c});
    }
  return m;
}

}  // namespace

TEST(Metrics, PointTriangleDistanceRegions) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  EXPECT_DOUBLE_EQ(search::point_triangle_distance({0.2, 0.2, 0.7}, a, b, c), 0.7);    // face
  EXPECT_DOUBLE_EQ(search::point_triangle_distance({-3, -4, 0}, a, b, c), 5.0);        // vertex a
  EXPECT_DOUBLE_EQ(search::point_triangle_distance({0.5, -2, 0}, a, b, c), 2.0);       // edge ab
  EXPECT_NEAR(search::point_triangle_distance({1, 1, 0}, a, b, c), std::sqrt(0.5), 1e-15);  // edge bc
  EXPECT_DOUBLE_EQ(search::point_triangle_distance({2, 0, 0}, a, b, c), 1.0);          // vertex b
  // Against a dense barycentric sampling of the triangle (an upper bound, close to exact).
  std::mt19937 g(3);
  std::uniform_real_distribution<double> u(-2, 2);
  for (int t = 0; t < 200; ++t) {
    const Eigen::Vector3d p(u(g), u(g), u(g)), b2(u(g), u(g), u(g)), c2(u(g), u(g), u(g));
    double best = 1e300;
    for (int i = 0; i <= 200; ++i)
      for (int j = 0; i + j <= 200; ++j) best = std::min(best, (p - (a + (b2 - a) * (i / 200.0) + (c2 - a) * (j / 200.0))).norm());
    const double d = search::point_triangle_distance(p, a, b2, c2);
    EXPECT_LE(d, best + 1e-12);
    EXPECT_GE(d, best - 0.03);
  }
}

TEST(Metrics, MeshDistanceEqualsBruteForce) {
  const TriangleMesh m = uv_sphere(24, 12);
  const search::MeshDistance md(m);
  std::mt19937 g(5);
  std::uniform_real_distribution<double> u(-1.6, 1.6);
  for (int t = 0; t < 500; ++t) {
    const Eigen::Vector3d p(u(g), u(g), u(g));
    double best = 1e300;
    for (const auto& tr : m.triangles)
      best = std::min(best, search::point_triangle_distance(p, m.vertices.positions[tr[0]].cast<double>(), m.vertices.positions[tr[1]].cast<double>(),
                                                             m.vertices.positions[tr[2]].cast<double>()));
    ASSERT_EQ(md.distance(p), best);
  }
}

TEST(Metrics, PointsAtKnownDistancesFromAPlaneMesh) {
  PointCloud map;
  const double h[] = {0.01, -0.02, 0.03, 0.0};
  for (int i = 0; i < 4; ++i) map.positions.emplace_back(0.2f + 0.2f * static_cast<float>(i), 0.5f, static_cast<float>(h[i]));
  metrics::EvalParams p;
  p.taus = {0.015, 0.05};
  const auto r = metrics::evaluate(map, unit_square(), p);
  EXPECT_NEAR(r.accuracy_mean, 0.015, 1e-8);
  EXPECT_NEAR(r.accuracy_max, 0.03, 1e-8);
  EXPECT_NEAR(r.accuracy_median, 0.015, 1e-8);
  EXPECT_NEAR(r.reference_diagonal, std::sqrt(2.0), 1e-6);
  EXPECT_NEAR(r.deviation_pct, 100 * 0.015 / std::sqrt(2.0), 1e-6);
  EXPECT_DOUBLE_EQ(r.per_tau[0].precision, 0.5);
  EXPECT_DOUBLE_EQ(r.per_tau[1].precision, 1.0);
  EXPECT_EQ(r.reference_triangles, 2u);
  EXPECT_GT(r.reference_points, 100u);  // mesh samples
}

TEST(Metrics, SphereCloudReference) {
  sim::ShapeParams sp;
  sp.points = 200000;
  const PointCloud ref = sim::sample_shape(sp);
  sp.points = 2000;
  sp.seed = 9;
  sp.size = 1.02;  // 2 cm outside the unit sphere
  PointCloud map = sim::sample_shape(sp);
  map.attributes.clear();
  metrics::EvalParams p;
  p.taus = {0.03};
  const auto r = metrics::evaluate(map, TriangleMesh{ref, {}}, p);
  EXPECT_NEAR(r.accuracy_mean, 0.02, 0.003);  // + reference sampling spacing
  EXPECT_DOUBLE_EQ(r.per_tau[0].precision, 1.0);
  p.parallel = Parallel{1};
  const auto r1 = metrics::evaluate(map, TriangleMesh{ref, {}}, p);
  p.parallel = Parallel{2};
  const auto r2 = metrics::evaluate(map, TriangleMesh{ref, {}}, p);
  EXPECT_EQ(r1.accuracy, r2.accuracy);
  EXPECT_EQ(r1.completeness, r2.completeness);
  EXPECT_EQ(r1.per_tau[0].fscore, r2.per_tau[0].fscore);
}

TEST(Metrics, ConstructedFScoreChamferHausdorff) {
  PointCloud ref, map;
  for (int i = 0; i < 100; ++i) ref.positions.emplace_back(static_cast<float>(i), 0.f, 0.f);
  for (int i = 0; i < 50; ++i) map.positions.emplace_back(static_cast<float>(i), 0.f, 0.f);
  for (int i = 0; i < 50; ++i) map.positions.emplace_back(static_cast<float>(i), 10.f, 0.f);
  metrics::EvalParams p;
  p.taus = {0.5};
  const auto r = metrics::evaluate(map, TriangleMesh{ref, {}}, p);
  EXPECT_DOUBLE_EQ(r.per_tau[0].precision, 0.5);
  EXPECT_DOUBLE_EQ(r.per_tau[0].recall, 0.5);
  EXPECT_DOUBLE_EQ(r.per_tau[0].fscore, 0.5);
  EXPECT_DOUBLE_EQ(r.accuracy_mean, 5.0);
  double comp = 0;
  for (int i = 50; i < 100; ++i) comp += i - 49;
  EXPECT_DOUBLE_EQ(r.completeness_mean, comp / 100.0);
  EXPECT_DOUBLE_EQ(r.chamfer, 5.0 + comp / 100.0);
  EXPECT_DOUBLE_EQ(r.hausdorff, 50.0);
  // Labels: the far half marked as outliers.
  auto& lab = map.add_attribute("is_outlier", ScalarType::UInt8);
  for (int i = 50; i < 100; ++i) lab.values[static_cast<std::size_t>(i)] = 1;
  const auto l = metrics::evaluate(map, TriangleMesh{ref, {}}, p);
  EXPECT_TRUE(l.has_labels);
  EXPECT_EQ(l.labelled_outliers, 50u);
  EXPECT_DOUBLE_EQ(l.inlier_accuracy_mean, 0.0);
  EXPECT_DOUBLE_EQ(l.outlier_accuracy_mean, 10.0);
  // The result serialises itself (what `slampost eval --json` prints); distances are exact.
  const nlohmann::ordered_json j = l;
  EXPECT_EQ(j["map_points"].get<std::size_t>(), 100u);
  EXPECT_EQ(j["accuracy_mean"].get<double>(), 5.0);
  EXPECT_EQ(j["completeness_mean"].get<double>(), comp / 100.0);
  EXPECT_EQ(j["hausdorff"].get<double>(), 50.0);
  EXPECT_EQ(j["fscore"].get<double>(), 0.5);
  EXPECT_EQ(j["per_tau"][0]["tau"].get<double>(), 0.5);
  EXPECT_EQ(j["labels"]["labelled_outliers"].get<std::size_t>(), 50u);
  EXPECT_FALSE(nlohmann::ordered_json(r).contains("labels"));
  // Crop to the map's box: reference points beyond x = 49 + margin are not counted.
  p.crop = metrics::Crop::MapBox;
  p.crop_margin = 0.5;
  const auto c = metrics::evaluate(map, TriangleMesh{ref, {}}, p);
  EXPECT_EQ(c.reference_points, 50u);
  EXPECT_DOUBLE_EQ(c.per_tau[0].recall, 1.0);
  // Crop to a trajectory.
  Trajectory t;
  t.push_back(0, {0, 0, 0}, Eigen::Quaterniond::Identity());
  p.crop = metrics::Crop::Trajectory;
  p.trajectory = &t;
  p.crop_distance = 9.5;
  EXPECT_EQ(metrics::evaluate(map, TriangleMesh{ref, {}}, p).reference_points, 10u);
}

TEST(Metrics, BadInput) {
  PointCloud map;
  map.positions = {{0, 0, 0}};
  metrics::EvalParams p;
  EXPECT_THROW(metrics::evaluate(PointCloud{}, unit_square(), p), InputError);
  EXPECT_THROW(metrics::evaluate(map, TriangleMesh{}, p), InputError);
  p.taus = {-1};
  EXPECT_THROW(metrics::evaluate(map, unit_square(), p), ParameterError);
  p.taus = {0.1};
  p.crop = metrics::Crop::MapBox;
  p.crop_margin = 0.0;
  map.positions = {{5, 5, 5}};
  EXPECT_THROW(metrics::evaluate(map, unit_square(), p), InputError);  // nothing left after the crop
}

// A Reference built once gives exactly what evaluate(map, mesh) gives, for every crop, for a
// cloud and a mesh reference, for several maps (the sweep evaluates many against one).
TEST(Metrics, SharedReferenceEqualsPerCallEvaluation) {
  sim::ShapeParams sp;
  sp.shape = sim::Shape::Planes;
  sp.points = 30000;
  sp.seed = 4;
  TriangleMesh cloud_ref_m;
  cloud_ref_m.vertices = sim::sample_shape(sp);
  const TriangleMesh& cloud_ref = cloud_ref_m;
  const TriangleMesh mesh_ref = uv_sphere(24, 12);
  Trajectory traj;
  for (int i = 0; i < 5; ++i) {
    traj.positions.emplace_back(0.1 * i, 0.2, 0.3);
    traj.orientations.push_back(Eigen::Quaterniond::Identity());
  }
  for (const TriangleMesh* ref : {&cloud_ref, &mesh_ref}) {
    for (metrics::Crop crop : {metrics::Crop::None, metrics::Crop::MapBox, metrics::Crop::Trajectory}) {
      metrics::EvalParams ep;
      ep.taus = {0.01, 0.05};
      ep.crop = crop;
      ep.crop_margin = 0.02;
      ep.crop_distance = 0.6;
      ep.trajectory = &traj;
      ep.parallel = Parallel{2};
      const metrics::Reference shared(*ref, ep);
      for (std::uint64_t seed : {11u, 12u}) {
        sim::ShapeParams mp;
        mp.shape = ref == &cloud_ref ? sim::Shape::Planes : sim::Shape::Sphere;
        mp.points = 3000;
        mp.size = ref == &cloud_ref ? 0.6 : 1.0;  // a part of the planes: the box crop bites
        mp.noise = 0.01;
        mp.outlier_fraction = 0.1;  // far points: their nearest kept point is not the nearest
        mp.seed = seed;
        const PointCloud map = sim::sample_shape(mp);
        const metrics::EvalResult a = metrics::evaluate(map, *ref, ep);
        const metrics::EvalResult b = metrics::evaluate(map, shared, ep);
        EXPECT_EQ(a.accuracy, b.accuracy);
        if (ref == &cloud_ref) {
          // Oracle: brute force over the reference points the crop keeps.
          const BoundingBox bb = bounding_box(map);
          const Eigen::Vector3f m = Eigen::Vector3f::Constant(static_cast<float>(ep.crop_margin));
          auto d2 = [](const Eigen::Vector3f& x, const Eigen::Vector3f& y) {
            const double dx = double(x.x()) - double(y.x()), dy = double(x.y()) - double(y.y()),
                         dz = double(x.z()) - double(y.z());
            return dx * dx + dy * dy + dz * dz;
          };
          std::vector<Eigen::Vector3f> kept;
          for (const auto& r : cloud_ref.vertices.positions) {
            bool keep = true;
            if (crop == metrics::Crop::MapBox)
              keep = !((r.array() < (bb.min - m).array()).any() || (r.array() > (bb.max + m).array()).any());
            if (crop == metrics::Crop::Trajectory) {
              double best = 1e300;
              for (const auto& c : traj.positions) best = std::min(best, d2(r, c.cast<float>()));
              keep = best <= ep.crop_distance * ep.crop_distance;
            }
            if (keep) kept.push_back(r);
          }
          ASSERT_EQ(kept.size(), a.reference_points);
          std::size_t wrong = 0;
          for (std::size_t i = 0; i < map.size(); ++i) {
            double best = 1e300;
            for (const auto& r : kept) best = std::min(best, d2(map.positions[i], r));
            wrong += std::sqrt(best) != a.accuracy[i];
          }
          EXPECT_EQ(wrong, 0u);
        }
        EXPECT_EQ(a.completeness, b.completeness);
        EXPECT_EQ(a.reference_points, b.reference_points);
        EXPECT_EQ(a.accuracy_median, b.accuracy_median);
        EXPECT_EQ(a.completeness_median, b.completeness_median);
        EXPECT_EQ(a.per_tau[1].fscore, b.per_tau[1].fscore);
        if (crop == metrics::Crop::MapBox && ref == &cloud_ref) {
          EXPECT_LT(a.reference_points, cloud_ref.vertices.size());  // the crop did crop
        }
      }
    }
  }
  // Other taus would sample a mesh differently: refused.
  metrics::EvalParams ep;
  const metrics::Reference shared(mesh_ref, ep);
  ep.taus = {0.2};
  EXPECT_THROW(metrics::evaluate(mesh_ref.vertices, shared, ep), ParameterError);
}

// The median by selection equals the median by sorting (odd and even counts, ties).
TEST(Metrics, MedianBySelectionEqualsSorting) {
  TriangleMesh ref;
  for (int i = 0; i < 7; ++i) ref.vertices.positions.emplace_back(static_cast<float>(i * i), 0, 0);
  for (std::size_t n : {1u, 2u, 5u, 6u}) {
    PointCloud map;
    for (std::size_t i = 0; i < n; ++i) map.positions.emplace_back(static_cast<float>(3 * i) + 0.25f, 1, 0);
    const auto r = metrics::evaluate(map, ref);
    std::vector<double> a = r.accuracy, c = r.completeness;
    std::sort(a.begin(), a.end());
    std::sort(c.begin(), c.end());
    auto med = [](const std::vector<double>& v) {
      const std::size_t m = v.size();
      return m % 2 ? v[m / 2] : 0.5 * (v[m / 2 - 1] + v[m / 2]);
    };
    EXPECT_EQ(r.accuracy_median, med(a)) << n;
    EXPECT_EQ(r.completeness_median, med(c)) << n;
  }
}
