// Issue 47: a robot stack's inputs from one flag. The up axis and the camera height measured,
// the flown body known free, Nav2's inflated costmap read back by map_server's rules.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <Eigen/Geometry>
#include <cmath>
#include <fstream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/robot_estimate.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/octomap/esdf.hpp"
#include "slampost/octomap/grid.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

Eigen::Vector3d axis_vector(UpAxis a) {
  Eigen::Vector3d v = Eigen::Vector3d::Zero();
  v[up_index(a)] = up_sign(a);
  return v;
}

/// A camera -> world rotation looking along `f` (horizontal) with image-down = -up, tilted by
/// `tilt` radians about its own x.
Eigen::Quaterniond level_camera(const Eigen::Vector3d& f, const Eigen::Vector3d& up, double tilt) {
  Eigen::Matrix3d R;
  const Eigen::Vector3d z = f.normalized(), y = -up.normalized(), x = y.cross(z);
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return Eigen::Quaterniond(R * Eigen::AngleAxisd(tilt, Eigen::Vector3d::UnitX()));
}

/// A path in the plane of `up` at height h: a wavy line, cameras looking along it.
Trajectory driven_path(UpAxis up, double h, std::mt19937& rng) {
  const auto [u, v] = plane_axes(up);
  std::uniform_real_distribution<double> tilt(-0.015, 0.015);
  Trajectory t;
  const Eigen::Vector3d U = axis_vector(up);
  for (int k = 0; k < 60; ++k) {
    Eigen::Vector3d p = h * U;
    p[u] += 0.2 * k;
    p[v] += 0.6 * std::sin(0.2 * k);
    Eigen::Vector3d f = Eigen::Vector3d::Zero();
    f[u] = 1;
    f[v] = 0.12 * std::cos(0.2 * k);
    t.push_back(0.1 * k, p, level_camera(f, U, tilt(rng)));
  }
  return t;
}

}  // namespace

TEST(Robot, UpAxisFromTheCamerasAndThePathPlane) {
  std::mt19937 rng(7);
  for (int a = 0; a < 6; ++a) {
    const auto up = static_cast<UpAxis>(a);
    const Trajectory t = driven_path(up, 1.6, rng);
    for (const bool ground : {true, false}) {
      const UpEstimate e = estimate_up(t, t, ground);
      ASSERT_TRUE(e.found) << to_string(up) << " " << e.reason;
      EXPECT_EQ(e.axis, up) << to_string(up);
      EXPECT_LT(e.angle_deg, 2.0) << to_string(up);
      EXPECT_LT(std::acos(std::min(1.0, e.direction.dot(axis_vector(up)))) * 180 / M_PI, 2.0);
      EXPECT_EQ(e.source.rfind(ground ? "the path's plane" : "the plane of the cameras'", 0), 0u)
          << e.source;
    }
  }
  // Cameras looking every way (a hand-held scan spun about): they cannot tell.
  Trajectory spun;
  std::uniform_real_distribution<double> U(-1, 1);
  for (int k = 0; k < 200; ++k)
    spun.push_back(k, Eigen::Vector3d(U(rng), U(rng), U(rng)),
                   Eigen::Quaterniond(U(rng), U(rng), U(rng), U(rng)).normalized());
  const UpEstimate s = estimate_up(spun, spun, false);
  EXPECT_FALSE(s.found);
  EXPECT_NE(s.reason.find("disagree"), std::string::npos) << s.reason;
  // A world tilted by 30 degrees: no axis is up.
  Trajectory tilted = driven_path(UpAxis::PosZ, 1.6, rng);
  const Eigen::Quaterniond q(Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitX()));
  for (std::size_t i = 0; i < tilted.size(); ++i) {
    tilted.positions[i] = q * tilted.positions[i];
    tilted.orientations[i] = q * tilted.orientations[i];
  }
  const UpEstimate w = estimate_up(tilted, tilted, true);
  EXPECT_FALSE(w.found);
  EXPECT_NEAR(w.angle_deg, 30.0, 0.5);
}

TEST(Robot, CameraHeightFromTheMapPointsUnderThePath) {
  for (const UpAxis up : {UpAxis::PosZ, UpAxis::NegY}) {
    std::mt19937 rng(3);
    const Trajectory t = driven_path(up, 1.6, rng);
    const auto [iu, iv] = plane_axes(up);
    const Eigen::Vector3d U = axis_vector(up);
    std::uniform_real_distribution<double> pu(-1, 13), pv(-3, 3), noise(-0.02, 0.02),
        clutter(0.1, 1.5), share(0, 1);
    std::vector<Eigen::Vector3f> pts;
    for (int i = 0; i < 3000; ++i) {
      Eigen::Vector3d p = Eigen::Vector3d::Zero();
      p[iu] = pu(rng);
      p[iv] = pv(rng);
      // The road: 3 degrees of camber across the lane, 2 cm noise; a quarter of the points
      // are clutter between the road and the camera (false matches, the car's own bonnet).
      const double road = std::tan(3 * M_PI / 180) * p[iv] + noise(rng);
      p += (share(rng) < 0.25 ? road + clutter(rng) : road) * U;
      pts.push_back(p.cast<float>());
    }
    const CameraHeightEstimate e = estimate_camera_height(pts, t, up, 0.9);
    ASSERT_TRUE(e.found) << e.reason;
    // The camera is 1.6 above the road; the road under the path sits at 3 degrees of camber.
    EXPECT_NEAR(e.camera_height, 1.6, 0.02) << to_string(up);
    EXPECT_GT(e.inliers, e.candidates / 2);
    // Nothing under the path: not found, and why.
    const std::vector<Eigen::Vector3f> none(3, Eigen::Vector3f(100, 100, 100));
    const CameraHeightEstimate n = estimate_camera_height(none, t, up, 0.9);
    EXPECT_FALSE(n.found);
    EXPECT_NE(n.reason.find("map points lie below the path"), std::string::npos) << n.reason;
  }
}

TEST(OctoMap, FlownBodyCellsMatchABruteForceOfTheSweptBody) {
  // The cells flown_body_cells marks all lie in the body swept along the path (a dense
  // sampling, every millimetre), and every cell whose centre is inside the body by more than
  // the sampling's sag is marked.
  std::mt19937 rng(1);
  const double res = 0.1;
  for (const bool ground : {false, true}) {
    RobotModel robot;
    robot.type = ground ? RobotType::Ground : RobotType::Aerial;
    robot.radius = 0.35;
    robot.height = 1.0;
    robot.camera_height = 1.2;
    robot.step = 0.2;
    robot.up = ground ? UpAxis::NegY : UpAxis::PosZ;
    const Trajectory t = driven_path(robot.up, 1.2, rng);
    Trajectory shortp;
    for (std::size_t i = 0; i < 8; ++i)
      shortp.push_back(t.stamps[i], t.positions[i], t.orientations[i]);
    const octo::CellKeys cells = octo::flown_body_cells(shortp, robot, res);
    ASSERT_FALSE(cells.empty());
    const std::set<std::array<std::uint16_t, 3>> marked(cells.begin(), cells.end());
    std::vector<Eigen::Vector3d> dense;
    for_each_path_sample(shortp, record_gap(shortp), 0.001,
                         [&](const Eigen::Vector3d& p) { dense.push_back(p); });
    const double s = std::max(res / 2, robot.radius / 4);
    const double sag = robot.radius - std::sqrt(robot.radius * robot.radius - s * s / 4) + 1e-9;
    const std::array<int, 2> axes = plane_axes(robot.up);
    const int u = axes[0], v = axes[1];  // clang 14 cannot capture a structured binding
    // How far inside the body a cell centre is (< 0: outside), over the dense samples.
    auto depth = [&](const Eigen::Vector3d& c) {
      double best = -1e9;
      for (const Eigen::Vector3d& p : dense) {
        double d;
        if (ground) {
          const double g = height_of(p, robot.up) - robot.camera_height, h = height_of(c, robot.up);
          if (!(h + res / 2 > g + robot.step + 1e-7 && h - res / 2 <= g + robot.height + 1e-7))
            continue;
          d = robot.radius - std::hypot(c[u] - p[u], c[v] - p[v]);
        } else {
          d = robot.radius - (c - p).norm();
        }
        best = std::max(best, d);
      }
      return best;
    };
    Eigen::Vector3d lo = shortp.positions[0], hi = lo;
    for (const auto& p : shortp.positions) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
    lo -= Eigen::Vector3d::Constant(2.0);
    hi += Eigen::Vector3d::Constant(2.0);
    std::size_t checked = 0;
    for (long x = std::lround(std::floor(lo.x() / res)); x <= std::lround(hi.x() / res); ++x)
      for (long y = std::lround(std::floor(lo.y() / res)); y <= std::lround(hi.y() / res); ++y)
        for (long z = std::lround(std::floor(lo.z() / res)); z <= std::lround(hi.z() / res); ++z) {
          const Eigen::Vector3d c((x + 0.5) * res, (y + 0.5) * res, (z + 0.5) * res);
          const std::array<std::uint16_t, 3> k = {static_cast<std::uint16_t>(x + 32768),
                                                  static_cast<std::uint16_t>(y + 32768),
                                                  static_cast<std::uint16_t>(z + 32768)};
          const double d = depth(c);
          const bool own = !ground && std::any_of(shortp.positions.begin(), shortp.positions.end(),
                                                  [&](const Eigen::Vector3d& p) {
                                                    return (p / res).array().floor().matrix() ==
                                                           Eigen::Vector3d(x, y, z);
                                                  });
          if (marked.count(k)) {
            EXPECT_TRUE(d >= -1e-9 || own) << "outside the body by " << -d;
            ++checked;
          } else {
            EXPECT_LT(d, sag) << "inside the body by " << d << " but not marked"
                              << (ground ? " ground " : " aerial ") << c.transpose();
          }
        }
    EXPECT_EQ(checked, cells.size());
  }
}

TEST(OctoMap, FlownBodyIsKnownFreeUnlessAnObservedPointIsInIt) {
  octo::OccupancyParams op;
  op.resolution = 0.1;
  op.rays = false;
  PointCloud map;
  map.positions = {Eigen::Vector3f(1.02f, 0.03f, 1.51f), Eigen::Vector3f(5, 5, 5)};
  octo::OccupancyMap m = octo::build_occupancy_map(map, {}, op);
  Trajectory path;
  for (int k = 0; k <= 10; ++k)
    path.push_back(k, Eigen::Vector3d(0.2 * k, 0, 1.5), Eigen::Quaterniond::Identity());
  const RobotModel robot = octo::aerial_robot(0.25);
  const octo::CellKeys body = octo::flown_body_cells(path, robot, 0.1);
  EXPECT_EQ(m.state({0.5, 0.05, 1.55}), octo::CellState::Unknown);
  const auto k = m.mark_known_free(body);
  EXPECT_EQ(k.occupied, 1u);  // the observed point inside the body stays, and is counted
  EXPECT_EQ(k.set_free + k.already_free + k.occupied, body.size());
  EXPECT_EQ(m.state({1.02, 0.03, 1.51}), octo::CellState::Occupied);
  EXPECT_EQ(m.state({0.5, 0.05, 1.55}), octo::CellState::Free);
  EXPECT_EQ(m.state({0.5, 0.05, 2.05}), octo::CellState::Unknown);  // 0.55 above: outside
  EXPECT_EQ(m.state({5, 5, 5}), octo::CellState::Occupied);
  // Marking again changes nothing.
  const auto again = m.mark_known_free(body);
  EXPECT_EQ(again.set_free, 0u);
  EXPECT_EQ(again.already_free, k.set_free + k.already_free);
}

namespace {

/// Nav2's InflationLayer::computeCost for a distance in cells (inflation_layer.hpp).
int nav2_cost(double cells, double res, double inscribed, double k) {
  if (cells == 0) return 254;
  if (cells * res <= inscribed) return 253;
  return static_cast<unsigned char>(252 * std::exp(-k * (cells * res - inscribed)));
}

/// A binary PGM (P5, maxval 255) read by hand: width, height, pixels (first row = top).
std::vector<unsigned char> read_pgm(const std::filesystem::path& p, std::size_t& w,
                                    std::size_t& h) {
  std::ifstream f(p, std::ios::binary);
  std::string magic;
  f >> magic;
  EXPECT_EQ(magic, "P5");
  auto skip = [&] {
    f >> std::ws;
    while (f.peek() == '#') {
      std::string line;
      std::getline(f, line);
      f >> std::ws;
    }
  };
  int maxval = 0;
  skip();
  f >> w;
  skip();
  f >> h;
  skip();
  f >> maxval;
  EXPECT_EQ(maxval, 255);
  f.get();
  std::vector<unsigned char> px(w * h);
  f.read(reinterpret_cast<char*>(px.data()), static_cast<std::streamsize>(px.size()));
  EXPECT_EQ(static_cast<std::size_t>(f.gcount()), px.size());
  return px;
}

}  // namespace

TEST(Grid, CostmapIsNav2sInflationAndMapServerReadsItBack) {
  // Every value the writer can emit decodes back by map_server's scale rule.
  for (int v = 0; v <= 100; ++v) {
    const double occ = (255.0 - octo::costmap_grey(v)) / 255.0;
    const int back = occ > 0.99  ? 100
                     : occ < 0.0 ? 0
                                 : static_cast<int>(std::rint(occ / 0.99 * 100));
    EXPECT_EQ(back, v);
  }
  octo::OccupancyGrid g;
  g.resolution = 0.05;
  g.origin_u = -1.0;
  g.origin_v = 2.0;
  g.width = 61;
  g.height = 43;
  g.cells.assign(g.width * g.height, octo::kGridFree);
  std::mt19937 rng(5);
  std::uniform_int_distribution<std::size_t> any(0, g.cells.size() - 1);
  for (int i = 0; i < 6; ++i) g.cells[any(rng)] = octo::kGridOccupied;
  for (int i = 0; i < 300; ++i) g.cells[any(rng)] = octo::kGridUnknown;
  for (std::size_t i = 10; i < 40; ++i) g.cells[20 * g.width + i] = octo::kGridOccupied;  // a wall
  const octo::CostmapParams cp{0.3, 0.6, 10.0};
  const octo::Costmap c = octo::inflate_costmap(g, cp);
  // Brute force: Nav2's cost of the exact distance to the nearest occupied cell, within
  // cellDistance(inflation_radius) = ceil(0.6 / 0.05) = 12 cells.
  std::size_t lethal = 0, inscribed = 0, inflated = 0;
  for (std::size_t j = 0; j < g.height; ++j)
    for (std::size_t i = 0; i < g.width; ++i) {
      double best = 1e18;
      for (std::size_t y = 0; y < g.height; ++y)
        for (std::size_t x = 0; x < g.width; ++x)
          if (g.at(x, y) == octo::kGridOccupied)
            best = std::min(best, std::hypot(double(x) - double(i), double(y) - double(j)));
      const int want = best <= 12.0 ? nav2_cost(best, 0.05, 0.3, 10.0) : 0;
      ASSERT_EQ(static_cast<int>(c.at(i, j)), want) << i << " " << j << " d " << best;
      lethal += want == 254, inscribed += want == 253, inflated += want > 0 && want < 253;
    }
  EXPECT_EQ(c.lethal, lethal);
  EXPECT_EQ(c.inscribed, inscribed);
  EXPECT_EQ(c.inflated, inflated);
  EXPECT_GT(inflated, 100u);
  // The files, read back as map_server reads them (scale mode), then as Nav2's static layer
  // turns an occupancy value into a cost (value >= 100 lethal, else value / 100 x 254).
  const auto dir = test::temp_dir();
  octo::write_costmap(c, dir / "costmap.yaml");
  const YAML::Node y = YAML::LoadFile((dir / "costmap.yaml").string());
  EXPECT_EQ(y["image"].as<std::string>(), "costmap.pgm");
  EXPECT_EQ(y["mode"].as<std::string>(), "scale");
  EXPECT_DOUBLE_EQ(y["resolution"].as<double>(), 0.05);
  EXPECT_DOUBLE_EQ(y["origin"][0].as<double>(), -1.0);
  EXPECT_DOUBLE_EQ(y["origin"][1].as<double>(), 2.0);
  const int negate = y["negate"].as<int>();
  const double ot = y["occupied_thresh"].as<double>(), ft = y["free_thresh"].as<double>();
  std::size_t w = 0, h = 0;
  const std::vector<unsigned char> px = read_pgm(dir / "costmap.pgm", w, h);
  ASSERT_EQ(w, g.width);
  ASSERT_EQ(h, g.height);
  for (std::size_t row = 0; row < h; ++row)
    for (std::size_t i = 0; i < w; ++i) {
      const double shade = px[row * w + i] / 255.0;
      const double occ = negate ? shade : 1.0 - shade;
      const int value = ot < occ   ? 100
                        : occ < ft ? 0
                                   : static_cast<int>(std::rint((occ - ft) / (ot - ft) * 100.0));
      const int cost = value >= 100 ? 254 : static_cast<unsigned char>(value / 100.0 * 254);
      const int want = c.at(i, h - 1 - row);  // map_server flips: the first row is the top
      if (want == 254) {
        EXPECT_EQ(cost, 254);
      } else if (want == 253) {
        EXPECT_GE(cost, 251);
        EXPECT_LT(cost, 254);
      } else {
        EXPECT_NEAR(cost, want, 2.0) << i << " " << row;
      }
    }
  EXPECT_THROW(octo::inflate_costmap(g, {0.3, 0.2, 10.0}), ParameterError);
  EXPECT_THROW(octo::inflate_costmap(g, {0.3, 0.6, 0.0}), ParameterError);
}

namespace {

/// Of the ground-truth positions inside the grid, the share in free cells and the occupied ones.
void grid_share(const octo::OccupancyGrid& g, const Trajectory& gt, double& free_share,
                std::size_t& occupied) {
  const auto [u, v] = plane_axes(g.up);
  std::size_t inside = 0, free = 0;
  occupied = 0;
  for (const auto& p : gt.positions) {
    const double i = std::floor((p[u] - g.origin_u) / g.resolution);
    const double j = std::floor((p[v] - g.origin_v) / g.resolution);
    if (i < 0 || j < 0 || i >= double(g.width) || j >= double(g.height)) continue;
    ++inside;
    const auto c = g.at(static_cast<std::size_t>(i), static_cast<std::size_t>(j));
    free += c == octo::kGridFree;
    occupied += c == octo::kGridOccupied;
  }
  free_share = inside ? double(free) / double(inside) : 0.0;
}

}  // namespace

TEST(Robot, AGroundRobotFromOneFlagOnTheSimulatedStreet) {
  // `process --robot ground --gt ...` alone on malaga-10m (a car): the camera height (1.6 m)
  // and up (+z) are measured, the lengths are metric defaults, the grid is free where the car
  // drove, and the costmap is written.
  sim::SimParams sp = sim::preset("malaga-10m");
  sp.seed = 1;
  const sim::SimResult s = sim::simulate(sp);
  pipeline::Inputs in;
  in.map = s.map;
  in.keyframes = s.keyframes;
  in.groundtruth = s.groundtruth;
  pipeline::Config cfg = pipeline::default_config();
  cfg.robot.type = RobotType::Ground;
  cfg.robot.type_given = true;
  cfg.planner.pairs = 0;
  const pipeline::Result r = pipeline::run(in, cfg, Parallel{2});
  const pipeline::RobotSetup& rs = r.robot_setup;
  EXPECT_TRUE(rs.metric_defaults);
  EXPECT_EQ(rs.scene, "road");
  EXPECT_EQ(rs.up_source, "measured");
  EXPECT_EQ(rs.up.axis, UpAxis::PosZ);
  EXPECT_LT(rs.up.angle_deg, 2.0);
  EXPECT_EQ(rs.camera_height_source, "measured");
  EXPECT_NEAR(r.final.planning.robot.camera_height, 1.6, 0.05);
  EXPECT_DOUBLE_EQ(r.final.planning.robot.radius, 0.9);
  EXPECT_EQ(r.final.planning.blocked_positions, 0u);
  ASSERT_TRUE(r.grid);
  double share = 0;
  std::size_t occupied = 0;
  grid_share(*r.grid, s.groundtruth, share, occupied);
  EXPECT_GE(share, 0.95);
  EXPECT_EQ(occupied, 0u);
  EXPECT_GT(r.final.flown_body.set_free + r.final.flown_body.already_free, 0u);
  EXPECT_EQ(r.final.flown_body.occupied, 0u);
  ASSERT_TRUE(r.costmap);
  EXPECT_GT(r.costmap->lethal, 0u);
  EXPECT_DOUBLE_EQ(r.costmap->params.inscribed_radius, 0.9);
}

TEST(Robot, AnAerialRobotFromOneFlagOnTheRealEurocMap) {
  SLAMPOST_REQUIRE_DATA("euroc_v101_orbslam2_stereo/MapPoints.txt");
  const auto dir = test::data_dir() / "euroc_v101_orbslam2_stereo";
  pipeline::Inputs in;
  in.map = io::read_cloud(dir / "MapPoints.txt").cloud;
  in.keyframes = io::read_trajectory(dir / "KeyFrameTrajectory_TUM_Format.txt").trajectory;
  in.groundtruth = io::read_trajectory(dir / "V101_leftcam_gt_tum.txt").trajectory;
  pipeline::Config cfg = pipeline::default_config();
  cfg.robot.type = RobotType::Aerial;
  cfg.robot.type_given = true;
  cfg.planner.pairs = 0;
  const pipeline::Result r = pipeline::run(in, cfg, Parallel{2});
  EXPECT_EQ(r.robot_setup.up.axis, UpAxis::PosZ);
  EXPECT_LT(r.robot_setup.up.angle_deg, 2.0);
  EXPECT_DOUBLE_EQ(r.final.planning.robot.radius, 0.3);
  EXPECT_EQ(r.final.planning.blocked_positions, 0u);
  EXPECT_GT(r.final.flown_body.set_free, 0u);
}

TEST(OctoMap, EsdfEqualsABruteForceOnASmallOctree) {
  // One line first: the squared transform against the minimum over its finite samples.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<double> tmp;
  for (int trial = 0; trial < 200; ++trial) {
    const std::size_t n = 1 + trial % 23;
    std::vector<double> f(n);
    for (auto& x : f) x = U(rng) < 0.6 ? HUGE_VAL : std::floor(U(rng) * 40);
    std::vector<double> g = f;
    octo::squared_distance_1d(g.data(), n, 1, tmp);
    for (std::size_t q = 0; q < n; ++q) {
      double want = HUGE_VAL;
      for (std::size_t p = 0; p < n; ++p)
        if (std::isfinite(f[p]))
          want = std::min(want, (double(q) - double(p)) * (double(q) - double(p)) + f[p]);
      ASSERT_EQ(g[q], want) << trial << " " << q;
    }
  }
  // An octree: scattered occupied cells, a pruned 2 x 2 x 2 block, free cells about them.
  octo::OccupancyParams op;
  op.resolution = 0.1;
  op.rays = false;
  PointCloud map;
  std::uniform_real_distribution<double> X(-0.8, 0.8), Z(0.0, 0.6);
  for (int i = 0; i < 25; ++i) map.positions.emplace_back(X(rng), X(rng), Z(rng));
  for (int dx = 0; dx < 2; ++dx)
    for (int dy = 0; dy < 2; ++dy)
      for (int dz = 0; dz < 2; ++dz)
        map.positions.emplace_back(0.405 + 0.1 * dx, -0.395 + 0.1 * dy, 0.205 + 0.1 * dz);
  octo::OccupancyMap m = octo::build_occupancy_map(map, {}, op);
  Trajectory path;
  for (int k = 0; k <= 10; ++k)
    path.push_back(k, Eigen::Vector3d(-1.0 + 0.2 * k, 0.1, 0.3), Eigen::Quaterniond::Identity());
  m.mark_known_free(octo::flown_body_cells(path, octo::aerial_robot(0.3), 0.1));
  bool pruned = false;
  m.for_each_leaf([&](const octo::Leaf& l) { pruned = pruned || (l.occupied && l.span > 1); });
  EXPECT_TRUE(pruned) << "the block should be one pruned leaf";
  const octo::Esdf e = octo::compute_esdf(m);
  ASSERT_GT(e.nx * e.ny * e.nz, 1000u);
  std::vector<Eigen::Vector3d> occupied;
  m.for_each_leaf([&](const octo::Leaf& l) {
    if (!l.occupied) return;
    for (unsigned a = 0; a < l.span; ++a)
      for (unsigned b = 0; b < l.span; ++b)
        for (unsigned c = 0; c < l.span; ++c)
          occupied.push_back(l.centre - Eigen::Vector3d::Constant(l.size / 2 - 0.05) +
                             0.1 * Eigen::Vector3d(a, b, c));
  });
  EXPECT_EQ(e.occupied, occupied.size());
  for (std::size_t k = 0; k < e.nz; ++k)
    for (std::size_t j = 0; j < e.ny; ++j)
      for (std::size_t i = 0; i < e.nx; ++i) {
        const Eigen::Vector3d c = e.origin + 0.1 * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
        double want = HUGE_VAL;
        for (const auto& o : occupied) want = std::min(want, (c - o).norm());
        ASSERT_NEAR(e.at(i, j, k), want, 1e-5) << i << " " << j << " " << k;
        ASSERT_EQ(e.at(c), e.at(i, j, k));
      }
  // The file and its reader (the Python loader reads the same layout: PLANNING.md).
  const auto f = test::temp_dir() / "esdf.bin";
  octo::write_esdf(e, f);
  const octo::Esdf back = octo::read_esdf(f);
  EXPECT_EQ(back.nx, e.nx);
  EXPECT_EQ(back.nz, e.nz);
  EXPECT_EQ(back.origin, e.origin);
  EXPECT_EQ(back.distance, e.distance);
  EXPECT_THROW(octo::parse_esdf("SLPESDF1 too short", "x"), InputError);
}
