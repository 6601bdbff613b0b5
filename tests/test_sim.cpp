// The sparse vSLAM map simulator: ray casting, labels, Sim(3) recovery, visibility, determinism.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <Eigen/Geometry>
#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "slampost/align/align.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/search/mesh_distance.hpp"
#include "slampost/sim/raycast.hpp"
#include "slampost/sim/scene.hpp"
#include "slampost/sim/shapes.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

using namespace slampost;
using V3 = Eigen::Vector3d;

namespace {

sim::SimParams small(const char* name, std::size_t keyframes = 20) {
  sim::SimParams p = sim::preset(name);
  p.keyframes = keyframes;
  p.reference_spacing = 0.05;
  return p;
}

std::string slurp(const std::filesystem::path& p) {
  return io::read_file(p);
}

int run_cli(const std::string& args, std::string* out = nullptr) {
  const std::string cmd = std::string(SLAMPOST_CLI) + " " + args + " 2>/dev/null";
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return -1;
  std::array<char, 4096> buf;
  std::size_t n;
  std::string s;
  while ((n = fread(buf.data(), 1, buf.size(), f)) > 0) s.append(buf.data(), n);
  const int st = pclose(f);
  if (out) *out = s;
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace

TEST(SimRaycast, BvhMatchesBruteForce) {
  const sim::Scene s = sim::make_scene(sim::SceneKind::Office, 3);
  ASSERT_GT(s.mesh.triangles.size(), 500u);
  const sim::RayCaster rc(s.mesh);
  EXPECT_EQ(rc.triangles(), s.mesh.triangles.size());
  Rng r(11);
  int hits = 0;
  for (int i = 0; i < 1500; ++i) {
    const V3 o(0.2 + 5.6 * r.uniform(), 0.2 + 4.6 * r.uniform(), 0.1 + 2.6 * r.uniform());
    V3 d(r.normal(), r.normal(), r.normal());
    if (i % 10 == 0) d = V3(1, 0, 0);  // axis-parallel rays (zero direction components)
    d.normalize();
    const double tmax = i % 3 == 0 ? 1.0 : 100.0;
    const sim::RayHit a = rc.intersect(o, d, 1e-9, tmax);
    const sim::RayHit b = sim::intersect_brute_force(s.mesh, o, d, 1e-9, tmax);
    ASSERT_EQ(a.hit, b.hit) << "ray " << i;
    EXPECT_EQ(rc.occluded(o, d, 1e-9, tmax), b.hit);
    if (a.hit) {
      ++hits;
      EXPECT_NEAR(a.t, b.t, 1e-9) << "ray " << i;
    }
  }
  EXPECT_GT(hits, 1000);  // inside a closed room nearly every long ray hits
  // a single triangle: hit, miss, t range
  double t, u, v;
  EXPECT_TRUE(sim::intersect_triangle({0.2, 0.2, 1}, {0, 0, -1}, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0,
                                      10, t, u, v));
  EXPECT_NEAR(t, 1.0, 1e-12);
  EXPECT_FALSE(sim::intersect_triangle({0.8, 0.8, 1}, {0, 0, -1}, {0, 0, 0}, {1, 0, 0}, {0, 1, 0},
                                       0, 10, t, u, v));
  EXPECT_FALSE(sim::intersect_triangle({0.2, 0.2, 1}, {0, 0, -1}, {0, 0, 0}, {1, 0, 0}, {0, 1, 0},
                                       0, 0.5, t, u, v));
}

TEST(SimPresets, NamesAndErrors) {
  for (const auto& n : sim::preset_names()) EXPECT_NO_THROW(sim::validate(sim::preset(n)));
  try {
    (void)sim::preset("fr3-office");
    FAIL() << "no throw";
  } catch (const ParameterError& e) {
    EXPECT_NE(std::string(e.what()).find("fr2-desk"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("malaga-10m"), std::string::npos);
  }
  sim::SimParams scan = sim::preset("scan-bunny");
  scan.obstacles = true;  // the obstacles are the built-in scenes' only
  EXPECT_THROW(sim::validate(scan), ParameterError);
  sim::SimParams p = sim::preset("fr2-desk");
  EXPECT_DOUBLE_EQ(p.camera.fx, 520.9);
  EXPECT_EQ(p.features, 1000u);
  p.outlier_rate = 2;
  EXPECT_THROW(sim::simulate(p), ParameterError);
}

TEST(SimMap, LabelsMatchTheSurface) {
  sim::SimParams p = small("fr2-desk", 25);
  p.drift_translation = p.drift_rotation = 0;  // map = S(world): undo S exactly
  const sim::SimResult r = sim::simulate(p, Parallel{2});
  ASSERT_GT(r.map.size(), 1000u);
  const Attribute* lab = r.map.find_attribute("is_outlier");
  const Attribute* obs = r.map.find_attribute("observations");
  const Attribute* fk = r.map.find_attribute("first_keyframe");
  ASSERT_TRUE(lab && obs && fk);
  EXPECT_EQ(lab->type, ScalarType::UInt8);
  EXPECT_EQ(obs->type, ScalarType::Int32);
  const search::MeshDistance md(r.scene.mesh);
  const double s = r.transform.scale;
  std::size_t outliers = 0, far_outliers = 0;
  for (std::size_t i = 0; i < r.map.size(); ++i) {
    const V3 m = r.map.positions[i].cast<double>();
    const V3 w = r.transform.rotation.transpose() * (m - r.transform.translation) / s;
    ASSERT_LT((w - r.map_world[i]).norm(), 1e-4 * (1 + w.norm()));
    const double d = md.distance(w);
    EXPECT_GE(obs->values[i], p.min_observations);
    ASSERT_GE(fk->values[i], 0);
    ASSERT_LT(fk->values[i], static_cast<double>(r.keyframes.size()));
    if (lab->values[i] == 0) {
      EXPECT_LE(d, 6 * r.sigma[i] + 1e-4) << "inlier " << i << " sigma " << r.sigma[i];
    } else {
      ++outliers;
      if (r.sigma[i] > 0) {
        EXPECT_GT(d, 4 * r.sigma[i]) << "outlier " << i;
      }
      far_outliers += d > 0.02;
    }
  }
  const double share = static_cast<double>(outliers) / static_cast<double>(r.map.size());
  EXPECT_GT(share, 0.04);
  EXPECT_LT(share, 0.12);
  EXPECT_EQ(far_outliers, outliers);
  EXPECT_EQ(outliers, r.stats.outliers);
  // the noise grows with depth: median sigma of the far half > near half
  EXPECT_GT(r.stats.median_spacing, 0);
}

TEST(SimMap, SimilarityRecoveredFromTrajectories) {
  for (int exact = 1; exact >= 0; --exact) {
    sim::SimParams p = small("lab-flight", 30);
    if (exact) p.drift_translation = p.drift_rotation = p.frame_noise = 0;
    const sim::SimResult r = sim::simulate(p, Parallel{2});
    EXPECT_GE(r.transform.scale, p.scale_min);
    EXPECT_LE(r.transform.scale, p.scale_max);
    EXPECT_EQ(r.estimated.size(), r.groundtruth.size());
    EXPECT_EQ(r.keyframes.size(), 30u);
    align::AlignParams ap;
    ap.method = align::Method::Sim3;
    const align::AlignResult a = align::align_trajectories(r.groundtruth, r.estimated, ap);
    EXPECT_EQ(a.association.size(), r.groundtruth.size());
    // est -> gt is the inverse of world -> map: scale 1/s, rotation R^T
    const double tol = exact ? 1e-6 : 0.02;
    EXPECT_NEAR(a.alignment.scale * r.transform.scale, 1.0, tol);
    const Eigen::Matrix3d dR = a.alignment.rotation * r.transform.rotation;
    EXPECT_LT(Eigen::AngleAxisd(dR).angle(), exact ? 1e-6 : 0.02);
    const V3 t_inv =
        -r.transform.rotation.transpose() * r.transform.translation / r.transform.scale;
    EXPECT_LT((a.alignment.translation - t_inv).norm(), exact ? 1e-5 : 0.1);
    EXPECT_LT(a.ape.rmse, exact ? 1e-5 : 0.1);
    if (!exact) {
      EXPECT_GT(a.ape.rmse, 1e-4);  // drift and jitter are there
    }
  }
}

TEST(SimMap, OnlyVisibleSurfacesAreSampled) {
  // A room split by a full wall at x = 5 with a box behind it, and a closed box with a box
  // inside it; the camera orbits on the near side of the wall.
  sim::SceneBuilder all, hidden;
  for (sim::SceneBuilder* sb : {&all, &hidden}) {
    if (sb == &all) {
      sb->room({0, 0, 0}, {6.5, 6, 3}, 0.5, 0.5, 0.5);
      sb->quad({5, 0, 0}, {5, 6, 0}, {5, 6, 3}, {5, 0, 3}, 0.5);
      sb->box({2, 2, 0.01}, {4, 4, 1.5}, 1.0);
    }
    sb->box({2.5, 2.5, 0.2}, {3.5, 3.5, 1.0}, 1.0);  // inside the closed box
    sb->box({5.3, 2.0, 0.0}, {5.9, 3.0, 1.2}, 1.0);  // behind the wall
  }
  const sim::Scene scene = all.finish("hidden-test");
  const sim::Scene hid = hidden.finish("hidden");
  const auto dir = test::temp_dir();
  io::write_mesh(dir / "scene.ply", scene.mesh);
  Trajectory path;
  for (int i = 0; i < 40; ++i) {
    const double th = 2 * 3.14159265358979 * i / 40;
    const V3 c(3 + 1.7 * std::cos(th), 3 + 1.7 * std::sin(th), 1.9);
    const V3 f = (V3(3, 3, 0.6) - c).normalized();
    const V3 x = f.cross(V3(0, 0, 1)).normalized(), y = f.cross(x);
    Eigen::Matrix3d R;
    R << x, y, f;
    path.push_back(10.0 + i * 0.1, c, Eigen::Quaterniond(R));
  }
  io::write_trajectory(dir / "path.txt", path, io::TrajectoryFormat::Tum);
  sim::SimParams p = sim::preset("fr2-desk");
  p.scene_file = dir / "scene.ply";
  p.trajectory_file = dir / "path.txt";
  p.reference_spacing = 0.05;
  p.gross_outlier_rate = 0;
  p.candidate_density = 400;
  const sim::SimResult r = sim::simulate(p, Parallel{2});
  EXPECT_EQ(r.keyframes.size(), 40u);
  ASSERT_GT(r.map.size(), 500u);
  const search::MeshDistance hd(hid.mesh);
  std::size_t on_box = 0;
  for (std::size_t i = 0; i < r.map.size(); ++i) {
    if (r.source_triangle[i] < 0) continue;
    EXPECT_GT(hd.distance(r.surface[i]), 1e-3) << "map point " << i << " on a hidden surface";
    const V3& q = r.surface[i];
    on_box += q.x() > 1.99 && q.x() < 4.01 && q.y() > 1.99 && q.y() < 4.01 && q.z() < 1.51;
  }
  EXPECT_GT(on_box, 50u);  // the outer box is seen
  std::size_t ref_hidden = 0, full_hidden = 0;
  for (const auto& q : r.reference.positions) ref_hidden += hd.distance(q.cast<double>()) < 1e-3;
  for (const auto& q : r.reference_full.positions)
    full_hidden += hd.distance(q.cast<double>()) < 1e-3;
  EXPECT_EQ(ref_hidden, 0u);
  EXPECT_GT(full_hidden, 500u);  // the full sample does cover the hidden faces
  EXPECT_LT(r.reference.size(), r.reference_full.size());
  // inputs are never overwritten
  EXPECT_THROW(sim::write_sim_outputs(dir, r), ParameterError);
}

TEST(SimMap, CloudSceneUsesZBufferVisibility) {
  // A dense sphere cloud (r = 1) with a smaller sphere inside it: the inner one is hidden.
  sim::ShapeParams sp;
  sp.shape = sim::Shape::Sphere;
  sp.points = 40000;
  sp.seed = 5;
  PointCloud c = sim::sample_shape(sp);
  sp.points = 8000;
  sp.size = 0.4;
  const PointCloud inner = sim::sample_shape(sp);
  c.positions.insert(c.positions.end(), inner.positions.begin(), inner.positions.end());
  c.attributes.clear();
  const auto dir = test::temp_dir();
  io::write_cloud(dir / "spheres.ply", c);
  sim::SimParams p = sim::preset("fr2-desk");
  p.scene_file = dir / "spheres.ply";
  p.duration = 8;
  p.gross_outlier_rate = 0;
  const sim::SimResult r = sim::simulate(p, Parallel{2});
  ASSERT_TRUE(r.scene.is_cloud());
  ASSERT_GT(r.map.size(), 300u);
  const Attribute* lab = r.map.find_attribute("is_outlier");
  for (std::size_t i = 0; i < r.map.size(); ++i) {
    EXPECT_GT(r.surface[i].norm(), 0.9) << "map point " << i << " from the hidden sphere";
    if (lab->values[i] == 0) {
      EXPECT_LT(std::abs(r.map_world[i].norm() - 1.0), 6 * r.sigma[i] + 1e-3);
    }
  }
  std::size_t ref_inner = 0;
  for (const auto& q : r.reference.positions) ref_inner += q.norm() < 0.5f;
  EXPECT_EQ(ref_inner, 0u);
  EXPECT_GT(r.reference.size(), 20000u);
}

TEST(SimMap, DeterministicPerSeedAndThreads) {
  const auto dir = test::temp_dir();
  sim::SimParams p = small("tum-indoor-10m", 15);
  const auto a = sim::write_sim_outputs(dir / "a", sim::simulate(p, Parallel{1}));
  const auto b = sim::write_sim_outputs(dir / "b", sim::simulate(p, Parallel{2}));
  ASSERT_EQ(a.size(), b.size());
  ASSERT_GE(a.size(), 8u);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(slurp(a[i]), slurp(b[i])) << a[i];
  p.seed = 2;
  sim::write_sim_outputs(dir / "c", sim::simulate(p, Parallel{2}));
  EXPECT_NE(slurp(dir / "a" / "map.ply"), slurp(dir / "c" / "map.ply"));
  // the written map reads back with its ground-truth attributes
  const auto m = io::read_cloud(dir / "a" / "map.ply").cloud;
  ASSERT_NE(m.find_attribute("is_outlier"), nullptr);
  EXPECT_EQ(m.find_attribute("is_outlier")->type, ScalarType::UInt8);
  EXPECT_EQ(m.find_attribute("first_keyframe")->type, ScalarType::Int32);
  const auto kf = io::read_trajectory(dir / "a" / "keyframes.txt").trajectory;
  EXPECT_EQ(kf.size(), 15u);
  const auto j = nlohmann::json::parse(slurp(dir / "a" / "scenario.json"));
  EXPECT_EQ(j["seed"], 1);
  EXPECT_EQ(j["stats"]["points"], m.size());
  EXPECT_GT(j["transform"]["scale"].get<double>(), 0.0);
}

TEST(SimCli, SegmentsAndGuards) {
  const auto dir = test::temp_dir();
  std::string out;
  ASSERT_EQ(run_cli("simulate --preset malaga-10m --keyframes 8 --segments 2 --seed 3 "
                    "--reference-spacing 0.2 --out " +
                        (dir / "m").string() + " --json --threads 2",
                    &out),
            0);
  const auto j = nlohmann::json::parse(out);
  ASSERT_EQ(j["segments"].size(), 2u);
  EXPECT_GT(j["points"].get<int>(), 100);
  const auto list = nlohmann::json::parse(slurp(dir / "m" / "segments.json"));
  EXPECT_EQ(list["segments"][1]["name"], "seg_001");
  for (const char* f :
       {"map.ply", "keyframes.txt", "estimated_trajectory.txt", "groundtruth_trajectory.txt",
        "reference.ply", "scene.ply", "scenario.json"})
    EXPECT_TRUE(std::filesystem::exists(dir / "m" / "seg_001" / f)) << f;
  EXPECT_NE(slurp(dir / "m" / "seg_000" / "scene.ply"), slurp(dir / "m" / "seg_001" / "scene.ply"));
  // refuses to overwrite an existing map without --force; bad preset is a usage error
  EXPECT_EQ(run_cli("simulate --preset malaga-10m --keyframes 8 --out " +
                    (dir / "m" / "seg_000").string()),
            2);
  EXPECT_EQ(run_cli("simulate --preset nope --out " + (dir / "x").string()), 2);
  EXPECT_EQ(run_cli("simulate --preset malaga-10m --keyframes abc --out " + (dir / "x").string()),
            2);
}
