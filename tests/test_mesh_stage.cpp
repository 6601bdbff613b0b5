// The ray-cut mesh as a chain stage ("mesh", src/pipeline/stages/ray_mesh.cpp): process keeps
// its surface and writes mesh.ply, the samples lie on it, a rerun without it removes the stale
// mesh.ply, the sweep runs it as process does, any thread count gives the same, and it refuses
// to run without keyframes.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/report/process_folder.hpp"
#include "slampost/sweep/sweep.hpp"
#include "sweep_util.hpp"
#include "test_util.hpp"

using namespace slampost;
using namespace slampost::pipeline;

namespace {

constexpr double kSpacing = 0.05;

/// Points on the faces of the unit cube, every kSpacing (each point once), jittered; `hole`
/// leaves out the square |y - 0.5|, |z - 0.5| < 0.15 of the face x = 1.
PointCloud cube(double spacing, double jitter, std::uint64_t seed, bool hole = false) {
  PointCloud c;
  std::mt19937 rng(static_cast<std::uint32_t>(seed));
  std::normal_distribution<double> jit(0.0, jitter);
  const int k = static_cast<int>(std::lround(1.0 / spacing));
  for (int x = 0; x <= k; ++x)
    for (int y = 0; y <= k; ++y)
      for (int z = 0; z <= k; ++z) {
        if (x != 0 && x != k && y != 0 && y != k && z != 0 && z != k) continue;
        Eigen::Vector3d p(x * spacing, y * spacing, z * spacing);
        if (hole && x == k && std::abs(p.y() - 0.5) < 0.15 && std::abs(p.z() - 0.5) < 0.15)
          continue;
        for (int d = 0; d < 3; ++d) p[d] += jit(rng);
        c.positions.push_back(p.cast<float>());
      }
  return c;
}

/// Eight keyframes inside the cube.
Trajectory inside() {
  Trajectory t;
  for (double x : {0.3, 0.7})
    for (double y : {0.3, 0.7})
      for (double z : {0.35, 0.65}) t.push_back({x, y, z}, Eigen::Quaterniond::Identity());
  return t;
}

double cube_distance(const Eigen::Vector3f& p) {
  double best = 1e9;
  for (int d = 0; d < 3; ++d) best = std::min({best, std::abs(p[d] - 0.0), std::abs(p[d] - 1.0)});
  return best;
}

Config mesh_chain(const std::string& params = "{}") {
  Config c = parse_config("chain:\n  - mesh: " + params + "\n", "m.yaml");
  c.octomap.enabled = false;
  return c;
}

}  // namespace

TEST(MeshStage, ProcessKeepsTheSurfaceAndSamplesIt) {
  Inputs in;
  in.map = cube(kSpacing, 0.03 * kSpacing, 5);
  in.keyframes = inside();
  const Result one = run(in, mesh_chain(), Parallel{1});
  ASSERT_TRUE(one.mesh);
  EXPECT_GT(one.mesh->triangles.size(), 1000u);
  ASSERT_EQ(one.stages.size(), 2u);  // and evaluate+octomap
  EXPECT_EQ(one.stages[0].name, "upsample:mesh");
  EXPECT_EQ(one.map.size(), one.stages[0].output_points);
  // The samples: about one per spacing^2 of the cube's 6 m^2, every one on the cube.
  EXPECT_GT(one.map.size(), 6.0 / (kSpacing * kSpacing));
  for (const auto& p : one.map.positions) ASSERT_LT(cube_distance(p), 2 * kSpacing);
  for (const auto& v : one.mesh->vertices.positions) ASSERT_LT(cube_distance(v), kSpacing);
  const Result two = run(in, mesh_chain(), Parallel{2});
  EXPECT_EQ(two.mesh->triangles, one.mesh->triangles);
  EXPECT_EQ(two.map.positions, one.map.positions);
  // A coarser sample spacing gives fewer samples on the same surface (every vertex stays one).
  const Result coarse = run(in, mesh_chain("{sample_spacing: 3x}"), Parallel{2});
  EXPECT_EQ(coarse.mesh->triangles, one.mesh->triangles);
  EXPECT_LT(coarse.map.size(), one.map.size());
  EXPECT_GE(coarse.map.size(), coarse.mesh->vertices.size());
}

TEST(MeshStage, WithoutKeyframesItIsAnErrorNamingTheStage) {
  Inputs in;
  in.map = cube(kSpacing, 0.0, 1);
  const std::string e = test::error_of([&] { run(in, mesh_chain(), Parallel{1}); });
  EXPECT_NE(e.find("mesh needs the keyframe trajectory"), std::string::npos) << e;
  EXPECT_NE(e.find("m.yaml:2"), std::string::npos) << e;
}

TEST(MeshStage, TheProcessFolderHoldsMeshPlyAndARerunWithoutItRemovesIt) {
  const auto dir = test::temp_dir();
  Inputs in;
  in.map = cube(kSpacing, 0.03 * kSpacing, 5);
  in.keyframes = inside();
  report::ProcessFolderParams fp;
  fp.report = false;
  const Result r = run(in, mesh_chain(), Parallel{2});
  const auto j = report::write_process_folder(dir / "out", in, r, mesh_chain(), fp);
  ASSERT_TRUE(std::filesystem::exists(dir / "out" / "mesh.ply"));
  EXPECT_EQ(j["outputs"]["mesh"].get<std::string>(), (dir / "out" / "mesh.ply").string());
  const io::MeshData m = io::read_mesh(dir / "out" / "mesh.ply");
  EXPECT_EQ(m.mesh.triangles, r.mesh->triangles);
  EXPECT_EQ(m.mesh.vertices.positions, r.mesh->vertices.positions);
  // The default chain makes no mesh: the earlier run's mesh.ply goes.
  Config plain = default_config();
  plain.octomap.enabled = false;
  const Result d = run(in, plain, Parallel{2});
  EXPECT_FALSE(d.mesh);
  const auto k = report::write_process_folder(dir / "out", in, d, plain, fp);
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "mesh.ply"));
  EXPECT_EQ(k["replaced"]["removed"], nlohmann::ordered_json::array({"mesh.ply"}));
}

TEST(MeshStage, TheSweepRunsItAsProcessDoes) {
  const auto dir = test::temp_dir();
  const PointCloud map = cube(kSpacing, 0.05 * kSpacing, 9);
  io::write_cloud(dir / "map.ply", map);
  io::write_cloud(dir / "ref.ply", cube(kSpacing / 4, 0.0, 1));
  io::write_trajectory(dir / "kf.txt", inside(), io::TrajectoryFormat::Tum);
  const SweepConfig cfg = parse_sweep_config(
      "datasets:\n  - {map: " + (dir / "map.ply").string() + ", keyframes: " +
          (dir / "kf.txt").string() + ", reference: " + (dir / "ref.ply").string() +
          "}\nchain:\n  - one-of: [none, {mesh: {behind: [1x, 2x]}}]\nevaluate: {tau: [0.05]}\n",
      "s.yaml");
  const std::vector<Row> rows = test::run_all(make_plan(cfg), 2);
  ASSERT_EQ(rows.size(), 3u);
  Config pc = mesh_chain("{behind: 2x}");
  pc.evaluate = cfg.evaluate;
  Inputs in;
  in.map = map;
  in.keyframes = inside();
  in.reference = io::read_mesh(dir / "ref.ply").mesh;
  const Result r = run(in, pc, Parallel{1});
  ASSERT_TRUE(r.final.eval);
  EXPECT_EQ(rows[2].points, r.final.points);
  EXPECT_EQ(rows[2].deviation_pct, r.final.eval->deviation_pct);
  EXPECT_EQ(rows[2].per_tau[0].fscore, r.final.eval->per_tau[0].fscore);
  EXPECT_GT(rows[2].per_tau[0].fscore, 0.95);
}

// The cut closes a hole that no ray crossed (Mesh.AHoleNoRayCrossedIsClosed); its samples are
// observed for the octree, so the hole's cells end occupied, where an MLS upsampler leaves them
// unknown (no ray reached them, no point is there).
TEST(MeshStage, AHoleNoRayCrossedStaysAnObstacleInTheOctree) {
  Inputs in;
  in.map = cube(kSpacing, 0.03 * kSpacing, 5, true);
  in.keyframes = inside();
  auto hole_cells = [&](const std::string& chain, std::size_t& occupied) {
    Config c = parse_config("chain:\n  - " + chain + "\nplanner: {enabled: false}\n", "h.yaml");
    c.octomap.esdf = false;
    const Result r = run(in, c, Parallel{2});
    ASSERT_TRUE(r.octomap);
    if (r.mesh) {  // every sample's cell is occupied, whatever rays crossed it
      std::size_t not_occupied = 0;
      for (const auto& p : r.map.positions)
        not_occupied += r.octomap->state(p.cast<double>()) != octo::CellState::Occupied;
      EXPECT_EQ(not_occupied, 0u);
    }
    std::size_t cells = 0;
    occupied = 0;
    // The hole's middle (cells of 2 spacings: those at its border hold the border's points).
    for (int a = -1; a <= 1; ++a)
      for (int b = -1; b <= 1; ++b, ++cells)
        occupied +=
            r.octomap->state({1.0, 0.5 + 0.05 * a, 0.5 + 0.05 * b}) == octo::CellState::Occupied;
    EXPECT_EQ(cells, 9u);
  };
  std::size_t mesh = 0, mls = 0;
  hole_cells("mesh: {}", mesh);
  hole_cells("mls-smoothing: {}", mls);
  EXPECT_EQ(mesh, 9u);
  EXPECT_EQ(mls, 0u);
}
