// The ray-cut mesh (slampost::mesh): a closed box seen from inside, a hole a ray crossed (open)
// and one no ray crossed (closed), no rays, too few, coplanar and duplicate points, the memory
// limit, and any thread count.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/mesh/mesh.hpp"
#include "test_util.hpp"

using namespace slampost;
using slampost::test::error_of;

namespace {

constexpr double kSide = 1.0, kSpacing = 0.05;

/// Points on the six faces of [0, 1]^3 on a jittered grid of kSpacing; `hole` leaves out the
/// square |y - 0.5|, |z - 0.5| < 0.15 of the face x = 1.
PointCloud box(bool hole) {
  PointCloud c;
  std::mt19937 rng(7);
  std::normal_distribution<double> jit(0.0, 0.03 * kSpacing);
  const int k = static_cast<int>(std::lround(kSide / kSpacing));
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side)
      for (int a = 0; a <= k; ++a)
        for (int b = 0; b <= k; ++b) {
          // Edges and corners belong to the face of the lowest axis only.
          const int u = (axis + 1) % 3, v = (axis + 2) % 3;
          Eigen::Vector3d p;
          p[axis] = side * kSide;
          p[u] = a * kSpacing;
          p[v] = b * kSpacing;
          bool edge_of_lower = false;
          for (int o = 0; o < axis; ++o) edge_of_lower |= (p[o] == 0 || p[o] == kSide);
          if (edge_of_lower) continue;
          if (hole && axis == 0 && side == 1 && std::abs(p.y() - 0.5) < 0.15 &&
              std::abs(p.z() - 0.5) < 0.15)
            continue;
          for (int d = 0; d < 3; ++d) p[d] += jit(rng);
          c.positions.push_back(p.cast<float>());
        }
  return c;
}

Trajectory cameras(const std::vector<Eigen::Vector3d>& ps) {
  Trajectory t;
  for (const auto& p : ps) t.push_back(p, Eigen::Quaterniond::Identity());
  return t;
}

std::vector<Eigen::Vector3d> inside_cameras() {
  std::vector<Eigen::Vector3d> c;
  for (double x : {0.3, 0.7})
    for (double y : {0.3, 0.7})
      for (double z : {0.35, 0.65}) c.emplace_back(x, y, z);
  return c;
}

/// Every point seen by keyframes [0, k) (the inside cameras), plus `extra` for those it takes.
struct Obs {
  std::vector<std::uint32_t> offsets{0}, keyframes;
  mesh::Observations view() const { return {offsets, keyframes}; }
};
template <class Extra>
Obs observe(const PointCloud& c, std::uint32_t k, Extra&& extra) {
  Obs o;
  for (const auto& p : c.positions) {
    for (std::uint32_t j = 0; j < k; ++j) o.keyframes.push_back(j);
    extra(p, o.keyframes);
    o.offsets.push_back(static_cast<std::uint32_t>(o.keyframes.size()));
  }
  return o;
}

/// Distance from p to the surface of the box.
double box_distance(const Eigen::Vector3f& p) {
  double best = 1e9;
  for (int d = 0; d < 3; ++d) best = std::min({best, std::abs(p[d] - 0.0), std::abs(p[d] - kSide)});
  return best;
}

/// Undirected edges used other than twice, and directed edges used more than once.
std::pair<std::size_t, std::size_t> open_edges(const mesh::RayMeshResult& r) {
  std::map<std::pair<std::uint32_t, std::uint32_t>, int> directed;
  for (const auto& f : r.faces)
    for (int k = 0; k < 3; ++k) ++directed[{f[k], f[(k + 1) % 3]}];
  std::size_t open = 0, twice = 0;
  for (const auto& [e, n] : directed) {
    if (n > 1) ++twice;
    if (!directed.count({e.second, e.first})) ++open;
  }
  return {open, twice};
}

/// Whether the segment a -> b crosses a triangle of the mesh at a parameter in (0, tmax).
bool crosses(const mesh::RayMeshResult& r, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
             double tmax) {
  const Eigen::Vector3d d = b - a;
  for (const auto& f : r.faces) {
    const Eigen::Vector3d p0 = r.vertices[f[0]].cast<double>(),
                          e1 = r.vertices[f[1]].cast<double>() - p0,
                          e2 = r.vertices[f[2]].cast<double>() - p0;
    const Eigen::Vector3d h = d.cross(e2);
    const double det = e1.dot(h);
    if (std::abs(det) < 1e-14) continue;
    const Eigen::Vector3d s = a - p0;
    const double u = s.dot(h) / det;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = d.dot(q) / det, t = e2.dot(q) / det;
    if (u >= 0 && v >= 0 && u + v <= 1 && t > 0 && t < tmax) return true;
  }
  return false;
}

mesh::RayMeshResult run(const PointCloud& c, const Obs& o, const Trajectory& kf, int threads = 0) {
  mesh::RayMeshParams p;
  p.parallel.threads = threads;
  return mesh::ray_cut_mesh(c, o.view(), kf, p);
}

}  // namespace

TEST(Mesh, ClosedBoxSeenFromInsideIsClosedOnItsFaces) {
  const PointCloud c = box(false);
  const Obs o = observe(c, 8, [](const Eigen::Vector3f&, std::vector<std::uint32_t>&) {});
  const mesh::RayMeshResult r = run(c, o, cameras(inside_cameras()));
  ASSERT_GT(r.faces.size(), 1000u);
  EXPECT_EQ(r.counts.rays, c.size() * 8);
  EXPECT_EQ(r.counts.components, 1u);
  const auto [open, twice] = open_edges(r);
  EXPECT_EQ(open, 0u) << "a closed box gives a closed mesh";
  EXPECT_EQ(twice, 0u) << "consistently oriented";
  double area = 0;
  for (const auto& f : r.faces) {
    const Eigen::Vector3d a = r.vertices[f[0]].cast<double>(), b = r.vertices[f[1]].cast<double>(),
                          cc = r.vertices[f[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(cc - a);
    area += n.norm() / 2;
    const Eigen::Vector3d centroid = (a + b + cc) / 3;
    EXPECT_LT(box_distance(centroid.cast<float>()), kSpacing) << "a face off the box";
    EXPECT_GT(n.dot(Eigen::Vector3d(0.5, 0.5, 0.5) - centroid), 0) << "normals into free space";
  }
  EXPECT_NEAR(area, 6 * kSide * kSide, 0.05 * 6);
}

TEST(Mesh, AHoleARayCrossedStaysOpen) {
  const PointCloud c = box(true);
  std::vector<Eigen::Vector3d> cams = inside_cameras();
  const Eigen::Vector3d outside(2.0, 0.5, 0.5);
  cams.push_back(outside);
  // The outside camera sees the far face's points behind the hole through it.
  const Obs o = observe(c, 8, [](const Eigen::Vector3f& p, std::vector<std::uint32_t>& k) {
    if (p.x() < 0.01 && std::abs(p.y() - 0.5) < 0.12 && std::abs(p.z() - 0.5) < 0.12)
      k.push_back(8);
  });
  const mesh::RayMeshResult r = run(c, o, cameras(cams));
  ASSERT_GT(r.faces.size(), 1000u);
  EXPECT_GT(open_edges(r).first, 0u) << "the hole's border";
  for (double dy : {-0.04, 0.0, 0.04})
    for (double dz : {-0.04, 0.0, 0.04})
      EXPECT_FALSE(crosses(r, outside, Eigen::Vector3d(0.0, 0.5 + dy, 0.5 + dz), 0.97))
          << "the ray's line of sight through the hole is closed at " << dy << ", " << dz;
}

TEST(Mesh, AHoleNoRayCrossedIsClosed) {
  const PointCloud c = box(true);
  const Obs o = observe(c, 8, [](const Eigen::Vector3f&, std::vector<std::uint32_t>&) {});
  const mesh::RayMeshResult r = run(c, o, cameras(inside_cameras()));
  EXPECT_EQ(open_edges(r).first, 0u) << "closed across the hole";
  for (double dy : {-0.1, 0.0, 0.1})
    for (double dz : {-0.1, 0.0, 0.1})
      EXPECT_TRUE(
          crosses(r, Eigen::Vector3d(0.5, 0.5, 0.5), Eigen::Vector3d(2.0, 0.5 + dy, 0.5 + dz), 1.0))
          << "the hole is closed at " << dy << ", " << dz;
}

TEST(Mesh, SameForAnyThreadCount) {
  const PointCloud c = box(true);
  const Obs o = observe(c, 8, [](const Eigen::Vector3f&, std::vector<std::uint32_t>&) {});
  const Trajectory kf = cameras(inside_cameras());
  const mesh::RayMeshResult a = run(c, o, kf, 1), b = run(c, o, kf, 2), d = run(c, o, kf, 4);
  EXPECT_EQ(a.faces, b.faces);
  EXPECT_EQ(a.faces, d.faces);
  EXPECT_EQ(a.vertices, b.vertices);
}

TEST(Mesh, ACubeWithNoRaysIsAClearError) {
  const PointCloud c = box(false);
  const Obs none = [&] {
    Obs o;
    o.offsets.assign(c.size() + 1, 0);
    return o;
  }();
  const std::string e1 = error_of([&] { run(c, none, cameras(inside_cameras())); });
  EXPECT_NE(e1.find("mesh: no rays"), std::string::npos) << e1;
  const std::string e2 = error_of([&] { mesh::ray_cut_mesh(c, {}, Trajectory{}, {}); });
  EXPECT_NE(e2.find("mesh: no rays"), std::string::npos) << e2;
  EXPECT_THROW(mesh::ray_cut_mesh(c, {}, Trajectory{}, {}), InputError);
}

TEST(Mesh, FewCoplanarOrDuplicatePointsAreErrorsNamingTheStage) {
  const Trajectory kf = cameras({{0, 0, 5}});
  PointCloud three;
  three.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::string few = error_of([&] { mesh::ray_cut_mesh(three, {}, kf, {}); });
  EXPECT_NE(few.find("mesh: 3 distinct"), std::string::npos) << few;
  PointCloud plane;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) plane.positions.emplace_back(0.1f * i, 0.1f * j + 0.01f * i, 0.0f);
  const std::string flat = error_of([&] { mesh::ray_cut_mesh(plane, {}, kf, {}); });
  EXPECT_NE(flat.find("mesh: "), std::string::npos) << flat;
  EXPECT_NE(flat.find("coplanar"), std::string::npos) << flat;
  PointCloud dups;
  for (int i = 0; i < 100; ++i)
    for (const auto& p : three.positions) dups.positions.push_back(p);
  dups.positions.emplace_back(0.0f, 0.0f, 1e-6f);  // within the merge radius
  const std::string dup = error_of([&] { mesh::ray_cut_mesh(dups, {}, kf, {}); });
  EXPECT_NE(dup.find("mesh: "), std::string::npos) << dup;
  EXPECT_NE(dup.find("distinct"), std::string::npos) << dup;
  EXPECT_THROW(mesh::ray_cut_mesh(dups, {}, kf, {}), InputError);
  PointCloud nan = three;
  nan.positions.emplace_back(NAN, 0.0f, 0.0f);
  EXPECT_THROW(mesh::ray_cut_mesh(nan, {}, kf, {}), InputError);
}

TEST(Mesh, DuplicatesAreMergedAndTheirRaysKept) {
  PointCloud c = box(false);
  const std::size_t n = c.size();
  for (std::size_t i = 0; i < n; ++i) c.positions.push_back(c.positions[i]);
  const Obs o = observe(c, 8, [](const Eigen::Vector3f&, std::vector<std::uint32_t>&) {});
  const mesh::RayMeshResult r = run(c, o, cameras(inside_cameras()));
  EXPECT_EQ(r.counts.merged_points, n);
  EXPECT_EQ(r.counts.rays, n * 8);
  EXPECT_EQ(open_edges(r).first, 0u);
}

TEST(Mesh, OverTheMemoryLimitIsRefusedBeforeAllocating) {
  const PointCloud c = box(false);
  mesh::RayMeshParams p;
  p.max_memory_bytes = 1000 * mesh::kBytesPerPoint;
  const std::string e = error_of([&] { mesh::ray_cut_mesh(c, {}, cameras(inside_cameras()), p); });
  EXPECT_NE(e.find("max_memory_bytes"), std::string::npos) << e;
  EXPECT_THROW(mesh::ray_cut_mesh(c, {}, cameras(inside_cameras()), p), ParameterError);
}

TEST(Mesh, BadParametersAreParameterErrors) {
  const PointCloud c = box(false);
  const Trajectory kf = cameras(inside_cameras());
  mesh::RayMeshParams p;
  p.behind.value = 0;
  EXPECT_THROW(mesh::ray_cut_mesh(c, {}, kf, p), ParameterError);
  p = {};
  p.quality_weight = -1;
  EXPECT_THROW(mesh::ray_cut_mesh(c, {}, kf, p), ParameterError);
  p = {};
  p.merge_radius.value = NAN;
  EXPECT_THROW(mesh::ray_cut_mesh(c, {}, kf, p), ParameterError);
  const std::vector<std::uint32_t> off{0, 1}, kfs{0};
  EXPECT_THROW(mesh::ray_cut_mesh(c, {off, kfs}, kf, {}), ParameterError);
}

// `slampost mesh` end to end: the box from a PLY and a TUM file (rays from each point's nearest
// keyframe, since the cloud lists none), the mesh and its samples written and read back, the
// JSON's counts those of the files; without keyframes, a usage error that names the flag.
TEST(Mesh, CliWritesTheMeshAndItsSamples) {
  const auto dir = test::temp_dir();
  const PointCloud c = box(false);
  io::write_cloud(dir / "box.ply", c);
  io::write_trajectory(dir / "kf.txt", cameras(inside_cameras()), io::TrajectoryFormat::Tum);
  std::string out;
  const std::string args = "mesh " + (dir / "box.ply").string() + " " + (dir / "m.ply").string();
  ASSERT_EQ(test::run_cli_merged(args + " --keyframes " + (dir / "kf.txt").string() +
                                     " --samples " + (dir / "s.ply").string() + " --json -q",
                                 &out),
            0)
      << out;
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  EXPECT_EQ(j["counts"]["rays_from_nearest"].get<std::size_t>(), c.size());
  EXPECT_EQ(j["counts"]["components"].get<std::size_t>(), 1u);
  const io::MeshData m = io::read_mesh(dir / "m.ply");
  EXPECT_EQ(m.mesh.triangles.size(), j["faces"].get<std::size_t>());
  EXPECT_GT(m.mesh.triangles.size(), 1000u);
  const PointCloud s = io::read_cloud(dir / "s.ply").cloud;
  EXPECT_EQ(s.size(), j["samples"]["points"].get<std::size_t>());
  // on the mesh: within a spacing of a face, two where a triangle cuts a corner or an edge
  for (const auto& p : s.positions) ASSERT_LT(box_distance(p), 2 * kSpacing);
  EXPECT_EQ(test::run_cli_merged(args, &out), 2) << out;
  EXPECT_NE(out.find("--keyframes is required"), std::string::npos) << out;
}
