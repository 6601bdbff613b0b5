// The robot model (aerial ball, ground cylinder on the floor) and the 2D grid for map_server.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/io/file.hpp"
#include "slampost/octomap/grid.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

octo::OccupancyParams params(double res, bool rays) {
  octo::OccupancyParams p;
  p.resolution = res;
  p.rays = rays;
  return p;
}

/// `up` as a unit vector.
Eigen::Vector3d up_vector(UpAxis a) {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  v[up_index(a)] = up_sign(a);
  return v;
}

/// A world point given as (u, v, height) in the frame of `up` (plane_axes).
Eigen::Vector3d world(UpAxis up, double u, double v, double h) {
  const auto [iu, iv] = plane_axes(up);
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  p[iu] = u;
  p[iv] = v;
  return p + h * up_vector(up);
}

/// A flat floor 4 x 4 at `floor_h`, 2 cm point spacing, and a path 1.5 above it.
struct FloorScene {
  PointCloud floor;
  Trajectory path;
};

FloorScene floor_scene(UpAxis up, double floor_h) {
  FloorScene s;
  for (int i = -100; i <= 100; ++i)
    for (int j = -100; j <= 100; ++j)
      s.floor.positions.push_back(world(up, 0.02 * i, 0.02 * j, floor_h).cast<float>());
  for (int k = 0; k < 15; ++k)
    s.path.push_back(k, world(up, -1.4 + 0.2 * k, 0.1 * std::sin(k), floor_h + 1.5),
                     Eigen::Quaterniond::Identity());
  return s;
}

RobotModel ground(UpAxis up, double radius, double height, double step) {
  RobotModel r;
  r.type = RobotType::Ground;
  r.radius = radius;
  r.height = height;
  r.camera_height = 1.5;
  r.step = step;
  r.up = up;
  return r;
}

/// Reads a binary PGM (P5, maxval 255) as map_server does: comments skipped, rows top first.
struct Pgm {
  int width = 0, height = 0;
  std::vector<unsigned char> pixels;
};

Pgm read_pgm(const std::string& bytes) {
  Pgm p;
  std::size_t i = 0;
  auto token = [&] {
    for (;;) {
      while (i < bytes.size() && std::isspace(static_cast<unsigned char>(bytes[i]))) ++i;
      if (i < bytes.size() && bytes[i] == '#') {
        while (i < bytes.size() && bytes[i] != '\n') ++i;
        continue;
      }
      break;
    }
    std::string t;
    while (i < bytes.size() && !std::isspace(static_cast<unsigned char>(bytes[i]))) t += bytes[i++];
    return t;
  };
  EXPECT_EQ(token(), "P5");
  p.width = std::stoi(token());
  p.height = std::stoi(token());
  EXPECT_EQ(token(), "255");
  ++i;  // one whitespace byte ends the header
  p.pixels.assign(bytes.begin() + static_cast<std::ptrdiff_t>(i), bytes.end());
  EXPECT_EQ(p.pixels.size(), static_cast<std::size_t>(p.width * p.height));
  return p;
}

/// map_server's trinary reading of a pixel (negate 0).
int trinary(unsigned char pixel, double occupied_thresh, double free_thresh) {
  const double occ = (255.0 - pixel) / 255.0;
  if (occ > occupied_thresh) return 100;
  if (occ < free_thresh) return 0;
  return -1;
}

}  // namespace

TEST(Robot, UpAxesAndPlaneAxesAreRightHanded) {
  for (const char* name : {"+x", "-x", "+y", "-y", "+z", "-z"}) {
    const UpAxis a = up_axis_from_string(name);
    EXPECT_EQ(to_string(a), name);
    const auto [u, v] = plane_axes(a);
    const Eigen::Vector3d cross = Eigen::Vector3d::Unit(u).cross(Eigen::Vector3d::Unit(v));
    EXPECT_EQ(cross, up_vector(a)) << name;
  }
  EXPECT_EQ(up_axis_from_string("z"), UpAxis::PosZ);
  EXPECT_THROW(up_axis_from_string("up"), ParameterError);
  EXPECT_THROW(robot_type_from_string("boat"), ParameterError);
}

TEST(Robot, GroundRobotsFloorIsNeverAnObstacle) {
  // A flat floor under the path, at heights that put it anywhere inside a cell, for two up axes,
  // with rays and without: no position is blocked at any band above it. The same floor blocks
  // an aerial robot whose ball reaches it, and a box on the floor blocks the ground robot once
  // its body is taller than the box.
  const double res = 0.05;
  for (const UpAxis up : {UpAxis::PosZ, UpAxis::NegY}) {
    for (const double floor_h : {0.0, 0.013, 0.0249, 0.0251, 0.049, -0.31}) {
      const FloorScene s = floor_scene(up, floor_h);
      for (const bool rays : {false, true}) {
        const auto m = octo::build_occupancy_map(s.floor, s.path, params(res, rays));
        for (const double height : {0.1, 0.3, 1.0, 1.5, 2.0, 5.0}) {
          const auto f = octo::planning_figures(m, s.path, ground(up, 0.4, height, res), nullptr);
          EXPECT_EQ(f.blocked_positions, 0u) << "up " << to_string(up) << " floor " << floor_h
                                             << " rays " << rays << " height " << height;
        }
        EXPECT_EQ(
            octo::planning_figures(m, s.path, octo::aerial_robot(1.6), nullptr).blocked_positions,
            s.path.size());
        EXPECT_EQ(
            octo::planning_figures(m, s.path, octo::aerial_robot(1.4), nullptr).blocked_positions,
            0u);
      }
      // A 30 cm box under path position 7 (footprint 0.1 x 0.1, within the 0.4 radius).
      PointCloud with_box = s.floor;
      const Eigen::Vector3d at = s.path.positions[7] - 1.5 * up_vector(up);
      for (int i = 0; i <= 5; ++i)
        for (int k = 0; k <= 15; ++k)
          with_box.positions.push_back(
              (at + world(up, 0.02 * i - 0.05, 0.0, 0.02 * k)).cast<float>());
      const auto m = octo::build_occupancy_map(with_box, s.path, params(res, false));
      EXPECT_GE(
          octo::planning_figures(m, s.path, ground(up, 0.4, 1.0, res), nullptr).blocked_positions,
          1u);
      EXPECT_EQ(
          octo::planning_figures(m, s.path, ground(up, 0.4, 1.0, 0.4), nullptr).blocked_positions,
          0u)
          << "a step above the box drives over it";
    }
  }
}

TEST(Robot, BadRobotsAreParameterErrors) {
  const FloorScene s = floor_scene(UpAxis::PosZ, 0.0);
  const auto m = octo::build_occupancy_map(s.floor, s.path, params(0.05, false));
  // A step below the resolution would make the floor's own cell an obstacle.
  EXPECT_THROW(octo::planning_figures(m, s.path, ground(UpAxis::PosZ, 0.4, 1.0, 0.02), nullptr),
               ParameterError);
  RobotModel r = ground(UpAxis::PosZ, 0.4, 0.05, 0.05);  // height <= step
  EXPECT_THROW(validate(r), ParameterError);
  r = ground(UpAxis::PosZ, 0.4, 1.0, 0.05);
  r.camera_height = 0;
  EXPECT_THROW(validate(r), ParameterError);
  EXPECT_THROW(validate(octo::aerial_robot(-1)), ParameterError);
  EXPECT_THROW(validate(octo::aerial_robot(std::nan(""))), ParameterError);
}

TEST(Grid, MapServerFilesReadBackWithAnIndependentParser) {
  // One keyframe at a cell centre casts axis-aligned rays inside the band: the cells they pass
  // are free, their end cells occupied. A second keyframe above the band casts a ray whose cells
  // must stay unknown. The PGM and YAML are read back with a hand-written PGM reader, yaml-cpp
  // and map_server's trinary rule.
  const double res = 0.1, h = 0.55;  // the band's cells: heights [0.5, 0.6)
  PointCloud c;
  Attribute kfa{"first_keyframe", ScalarType::UInt32, {}};
  auto add = [&](double x, double y, double z, int k) {
    c.positions.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    kfa.values.push_back(k);
  };
  add(1.05, 0.05, h, 0);      // +x: free x cells 0..9, occupied 10
  add(0.05, 0.65, h, 0);      // +y: free y cells 0..5, occupied 6
  add(-0.45, 0.05, h, 0);     // -x: free x cells -1..-4, occupied -5
  add(0.65, -0.95, 1.55, 1);  // above the band: nothing of it in the grid
  c.attributes.push_back(kfa);
  Trajectory kf;
  kf.push_back(0, {0.05, 0.05, h}, Eigen::Quaterniond::Identity());
  kf.push_back(1, {0.05, -0.95, 1.55}, Eigen::Quaterniond::Identity());
  const auto m = octo::build_occupancy_map(c, kf, params(res, true));
  octo::GridParams gp;
  gp.band_min = 0.52;
  gp.band_max = 0.58;
  const octo::OccupancyGrid g = octo::project_grid(m, gp);
  // Expected cells by key offset (x cell i holds [0.1 i, 0.1 i + 0.1)).
  std::map<std::pair<int, int>, int> want;
  for (int i = -4; i <= 9; ++i) want[{i, 0}] = 0;
  for (int j = 0; j <= 5; ++j) want[{0, j}] = 0;
  want[{10, 0}] = want[{0, 6}] = want[{-5, 0}] = 100;
  ASSERT_EQ(g.width, 16u);
  ASSERT_EQ(g.height, 7u);
  const auto dir = test::temp_dir();
  octo::write_grid(g, dir / "map.yaml");
  const YAML::Node y = YAML::LoadFile((dir / "map.yaml").string());
  EXPECT_EQ(y["image"].as<std::string>(), "map.pgm");
  EXPECT_EQ(y["mode"].as<std::string>(), "trinary");
  EXPECT_EQ(y["negate"].as<int>(), 0);
  EXPECT_NEAR(y["resolution"].as<double>(), res, 1e-12);
  EXPECT_NEAR(y["origin"][0].as<double>(), -0.5, 1e-9);
  EXPECT_NEAR(y["origin"][1].as<double>(), 0.0, 1e-9);
  EXPECT_EQ(y["origin"][2].as<double>(), 0.0);
  const Pgm p = read_pgm(io::read_file(dir / "map.pgm"));
  ASSERT_EQ(p.width, 16);
  ASSERT_EQ(p.height, 7);
  const double occ_t = y["occupied_thresh"].as<double>(), free_t = y["free_thresh"].as<double>();
  std::size_t free = 0, occupied = 0;
  for (int row = 0; row < p.height; ++row)
    for (int col = 0; col < p.width; ++col) {
      // map_server: the image's bottom-left pixel is at the origin.
      const int i = col - 5, j = p.height - 1 - row;
      const auto it = want.find({i, j});
      const int expect = it == want.end() ? -1 : it->second;
      const int got =
          trinary(p.pixels[static_cast<std::size_t>(row * p.width + col)], occ_t, free_t);
      EXPECT_EQ(got, expect) << "cell " << i << ", " << j;
      free += got == 0;
      occupied += got == 100;
    }
  EXPECT_EQ(free, g.free);
  EXPECT_EQ(occupied, g.occupied);
  EXPECT_EQ(g.free, 19u);
  EXPECT_EQ(g.occupied, 3u);
  // Inflation by one cell: the free/unknown 4-neighbours of the three obstacles in the grid.
  gp.inflation = res;
  const octo::OccupancyGrid gi = octo::project_grid(m, gp);
  EXPECT_EQ(gi.occupied, 3u + gi.inflated);
  EXPECT_EQ(gi.inflated,
            2u + 3u + 2u);  // (10,0): 9,0 and 10,1; (0,6): 0,5 1,6 -1,6; (-5,0): -4,0 -5,1
  // A band with nothing in it gives an empty grid; a reversed band is an error.
  gp.band_min = 3.0;
  gp.band_max = 4.0;
  EXPECT_EQ(octo::project_grid(m, gp).width, 0u);
  gp.band_max = 2.0;
  EXPECT_THROW(octo::project_grid(m, gp), ParameterError);
  // Never over an input.
  EXPECT_THROW(octo::write_grid(g, dir / "map.yaml", {dir / "map.pgm"}), ParameterError);
}

TEST(Robot, GroundBodyClearanceMatchesBruteForce) {
  // A sloped, turning path; random points around it. The filter's exact segment minimisation
  // against a dense sampling of every segment (points within 1e-3 of the decision are skipped).
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const UpAxis up : {UpAxis::PosZ, UpAxis::NegY, UpAxis::PosX}) {
    Trajectory path;
    for (int k = 0; k < 6; ++k)
      path.push_back(k, world(up, 0.5 * k, 0.3 * std::sin(k), 1.2 + 0.1 * k - 0.04 * k * k),
                     Eigen::Quaterniond::Identity());
    PointCloud c;
    for (int i = 0; i < 2000; ++i)
      c.positions.push_back(
          world(up, 1.25 + 1.6 * U(rng), 0.8 * U(rng), 0.8 + 0.9 * U(rng)).cast<float>());
    filters::TrajectoryClearanceParams p;
    p.clearance = 0.35;
    p.ground = filters::GroundBody{up, 1.2, 0.1, 0.9};
    const auto r = filters::trajectory_clearance_filter(c, path, p);
    std::vector<char> removed(c.size(), 0);
    for (const auto i : r.removed) removed[i] = 1;
    std::size_t checked = 0, inside = 0;
    const auto [iu, iv] = plane_axes(up);
    for (std::size_t i = 0; i < c.size(); ++i) {
      const Eigen::Vector3d q = c.positions[i].cast<double>();
      double best = 1e9, margin = 1e9;  // margin: how close a sample is to the height limits
      for (std::size_t s = 0; s + 1 < path.size(); ++s)
        for (int k = 0; k <= 2000; ++k) {
          const Eigen::Vector3d at =
              path.positions[s] + (k / 2000.0) * (path.positions[s + 1] - path.positions[s]);
          const double rel = height_of(q, up) - (height_of(at, up) - 1.2);
          const double d = std::hypot(q[iu] - at[iu], q[iv] - at[iv]);
          if (d < 0.35 + 0.01)
            margin = std::min({margin, std::abs(rel - 0.1), std::abs(rel - 0.9)});
          if (rel > 0.1 && rel < 0.9) best = std::min(best, d);
        }
      if (std::abs(best - 0.35) < 1e-3 || margin < 1e-3) continue;
      ++checked;
      inside += best < 0.35;
      EXPECT_EQ(static_cast<bool>(removed[i]), best < 0.35) << "point " << i << " best " << best;
      if (removed[i]) {
        EXPECT_NEAR(r.distances[i], best, 2e-3);
      }
    }
    EXPECT_GT(checked, 1800u);
    EXPECT_GT(inside, 100u);
    EXPECT_LT(inside, checked - 100);
  }
}

#ifdef SLAMPOST_CLI
TEST(Grid, ProcessWritesTheGroundRobotsGridAndGridReproducesItFromTheOctree) {
  // A corridor map processed for a ground robot: map.pgm + map.yaml beside map.bt, the band in
  // summary.json; `slampost grid` on map.bt with that band writes the same bytes.
  const auto dir = test::temp_dir();
  std::string out;
  ASSERT_EQ(
      test::run_cli_merged(
          "simulate --preset tum-indoor-10m --seed 1 -q --out " + (dir / "sim").string(), &out),
      0)
      << out;
  const auto sim = dir / "sim";
  ASSERT_EQ(test::run_cli_merged(
                "process --map " + (sim / "map.ply").string() + " --keyframes " +
                    (sim / "keyframes.txt").string() + " --gt " +
                    (sim / "groundtruth_trajectory.txt").string() +
                    " --no-upsample --robot ground --robot-radius 0.3 --robot-height 1.0 "
                    "--camera-height 1.5 --out " +
                    (dir / "r").string(),
                &out),
            0)
      << out;
  EXPECT_NE(out.find("2D grid: "), std::string::npos) << out;
  EXPECT_NE(out.find("robot: ground, radius 0.3, height 1"), std::string::npos) << out;
  const YAML::Node y = YAML::LoadFile((dir / "r" / "map.yaml").string());
  EXPECT_EQ(y["image"].as<std::string>(), "map.pgm");
  const Pgm p = read_pgm(io::read_file(dir / "r" / "map.pgm"));
  EXPECT_GT(p.width * p.height, 1000);
  const YAML::Node summary = YAML::LoadFile((dir / "r" / "summary.json").string());
  const YAML::Node grid = summary["final"]["grid"];
  ASSERT_TRUE(grid) << "no grid in summary.json";
  EXPECT_EQ(grid["width"].as<int>(), p.width);
  EXPECT_EQ(summary["final"]["planning"]["blocked_positions"].as<int>(), 0);
  char band[128];
  std::snprintf(band, sizeof band, " --band-min %.17g --band-max %.17g",
                grid["band"][0].as<double>(), grid["band"][1].as<double>());
  // The output's folder g/ does not exist: it is created (issue 51), as process creates --out.
  ASSERT_EQ(test::run_cli_merged("grid " + (dir / "r" / "map.bt").string() + band + " -q -o " +
                                     (dir / "g" / "nav.yaml").string(),
                                 &out),
            0)
      << out;
  // The same cells; liboctomap's .bt keeps the resolution to 6 digits only, which the PGM's
  // header comment shows.
  const auto pixels = [](const std::filesystem::path& f) {
    return read_pgm(io::read_file(f)).pixels;
  };
  EXPECT_TRUE(pixels(dir / "g" / "nav.pgm") == pixels(dir / "r" / "map.pgm"));
  EXPECT_NEAR(YAML::LoadFile((dir / "g" / "nav.yaml").string())["resolution"].as<double>(),
              y["resolution"].as<double>(), 1e-6 * y["resolution"].as<double>());
  EXPECT_EQ(YAML::LoadFile((dir / "g" / "nav.yaml").string())["image"].as<std::string>(),
            "nav.pgm");
  // The .ot gives the same grid; a band above everything is an error naming the heights.
  ASSERT_EQ(test::run_cli_merged("grid " + (dir / "r" / "map.ot").string() + band + " -q -o " +
                                     (dir / "g" / "ot.yaml").string(),
                                 &out),
            0)
      << out;
  EXPECT_TRUE(pixels(dir / "g" / "ot.pgm") == pixels(dir / "r" / "map.pgm"));
  EXPECT_EQ(out.find("Reading"), std::string::npos) << "liboctomap's chatter: " << out;
  EXPECT_EQ(test::run_cli_merged("grid " + (dir / "r" / "map.bt").string() +
                                     " --band-min 100 --band-max 101 -o " +
                                     (dir / "g" / "x.yaml").string(),
                                 &out),
            1);
  EXPECT_NE(out.find("known cells span heights"), std::string::npos) << out;
}
#endif

TEST(Robot, AGapInTheRecordIsNotClearedAsAStraightMove) {
  // A path sampled every 0.1 s with a 12 s dropout across which it jumps 2 m (as the TUM fr2_desk
  // ground truth does, 1.26 m): the points along the jump's chord stay, the points at its two
  // end poses go, and without max_gap the chord is cleared too.
  Trajectory path;
  for (int k = 0; k < 10; ++k)
    path.push_back(0.1 * k, {0.01 * k, 0, 0}, Eigen::Quaterniond::Identity());
  for (int k = 0; k < 10; ++k)
    path.push_back(12.9 + 0.1 * k, {2.0 + 0.01 * k, 0, 0}, Eigen::Quaterniond::Identity());
  PointCloud c;
  for (int i = 0; i <= 40; ++i)
    c.positions.emplace_back(0.05f * static_cast<float>(i), 0.0f, 0.05f);
  filters::TrajectoryClearanceParams p;
  p.clearance = 0.2;
  const auto all = filters::trajectory_clearance_filter(c, path, p);
  EXPECT_EQ(all.kept.size(), 0u);
  p.max_gap = 1.0;
  const auto gap = filters::trajectory_clearance_filter(c, path, p);
  for (const auto i : gap.kept) {
    const double x = c.positions[i].x();
    EXPECT_TRUE(x > 0.09 + 0.15 && x < 2.0 - 0.15) << x;
  }
  EXPECT_EQ(gap.kept.size(), 41u - 10u);  // x <= 0.25 (6 points) and x >= 1.85 (4 points) go
  p.max_gap = 0;
  EXPECT_THROW(filters::trajectory_clearance_filter(c, path, p), ParameterError);
}
