// The planner's check (issue 17): OMPL plans in constructed maps, checked by brute force.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "slampost/core/error.hpp"
#include "slampost/planning/planner.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

namespace slampost {
namespace {

constexpr double kRes = 0.1;

/// Cell centres of the wall x in [0, res), y and z in [-2.6, 2.6], less the cells whose centre
/// lies in the hole (|y - hy| < hw and |z| < hw).
std::vector<Eigen::Vector3d> wall(double hy, double hw) {
  std::vector<Eigen::Vector3d> w;
  for (int j = -26; j < 26; ++j)
    for (int k = -26; k < 26; ++k) {
      const double y = (j + 0.5) * kRes, z = (k + 0.5) * kRes;
      if (std::abs(y - hy) < hw && std::abs(z) < hw) continue;
      w.emplace_back(0.05, y, z);
    }
  return w;
}

octo::OccupancyMap octree_of(const std::vector<Eigen::Vector3d>& occupied) {
  octo::OccupancyParams op;
  op.resolution = kRes;
  octo::OccupancyMap m(op);
  m.insert_occupied(occupied);
  return m;
}

/// A straight flight from (-1, 0, z) to (1, 0, z) through the wall, 21 poses, 0.1 s apart.
Trajectory straight_path(double z = 0.0) {
  Trajectory t;
  for (int i = 0; i <= 20; ++i)
    t.push_back(0.1 * i, Eigen::Vector3d(-1.0 + 0.1 * i, 0, z), Eigen::Quaterniond::Identity());
  return t;
}

planning::PlannerParams box_params(int threads = 1) {
  planning::PlannerParams p;
  p.lo = Eigen::Vector3d(-1.5, -2.5, -2.5);
  p.hi = Eigen::Vector3d(1.5, 2.5, 2.5);
  p.parallel = Parallel{threads};
  return p;
}

std::vector<Eigen::Vector3f> as_float(const std::vector<Eigen::Vector3d>& v) {
  std::vector<Eigen::Vector3f> f;
  for (const auto& p : v) f.push_back(p.cast<float>());
  return f;
}

/// Brute force: the smallest distance from the polyline (sampled every res / 16) to the cubes
/// of the cells centred at `cells`.
double min_distance_to_cubes(const std::vector<Eigen::Vector3d>& w,
                             const std::vector<Eigen::Vector3d>& cells) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < w.size(); ++i) {
    const int n = static_cast<int>(std::ceil((w[i + 1] - w[i]).norm() / (kRes / 16))) + 1;
    for (int s = 0; s <= n; ++s) {
      const Eigen::Vector3d p = w[i] + (w[i + 1] - w[i]) * (static_cast<double>(s) / n);
      for (const auto& c : cells) {
        const Eigen::Vector3d gap =
            ((p - c).cwiseAbs() - Eigen::Vector3d::Constant(kRes / 2)).cwiseMax(0.0);
        best = std::min(best, gap.norm());
      }
    }
  }
  return best;
}

TEST(Planning, AerialPlanGoesThroughTheDoorAndKeepsItsRadiusFromTheWall) {
  const auto cells = wall(1.3, 0.35);  // a 0.7 m door at y = 1.3
  const octo::OccupancyMap m = octree_of(cells);
  const Trajectory path = straight_path();
  const RobotModel robot = octo::aerial_robot(0.2);
  const std::vector<planning::PlanPair> pairs = {{0, 20, 2.0}};
  planning::PlanReport r = planning::plan_in_octree(m, path, pairs, robot, box_params());
  ASSERT_EQ(r.plans.size(), 1u);
  const planning::Plan& p = r.plans[0];
  ASSERT_TRUE(p.found) << p.status;
  EXPECT_EQ(r.found, 1u);
  EXPECT_EQ(p.waypoints.front(), path.positions[0]);
  EXPECT_EQ(p.waypoints.back(), path.positions[20]);
  // Around the wall through the door: longer than the straight line, every point clear of the
  // wall's cubes by the radius (less what a motion check every half cell can miss).
  EXPECT_GT(p.length, 2.0 + 1.0);
  EXPECT_GT(min_distance_to_cubes(p.waypoints, cells), 0.2 - kRes / 4);
  EXPECT_NEAR(r.mean_length_ratio, p.length / 2.0, 1e-12);
  // The truth is the same wall: the plan does not touch it.
  const planning::Truth truth(as_float(cells), robot, 0.0);
  planning::check_against_truth(r, truth, 0.2 - kRes / 2, kRes / 4);
  EXPECT_EQ(r.colliding, 0);
  EXPECT_EQ(r.plans[0].collides_truth, 0);
  EXPECT_GT(r.plans[0].truth_clearance, 0.2 - kRes / 2);
}

TEST(Planning, AHoleInTheMapLetsThePlanThroughAWallOfTheTruth) {
  // The map misses a 0.8 m patch of the wall on the straight line; the truth has it.
  const octo::OccupancyMap m = octree_of(wall(0.0, 0.4));
  const Trajectory path = straight_path();
  const RobotModel robot = octo::aerial_robot(0.2);
  planning::PlanReport r = planning::plan_in_octree(m, path, {{0, 20, 2.0}}, robot, box_params());
  ASSERT_TRUE(r.plans[0].found);
  EXPECT_LT(r.plans[0].length, 2.5);  // through the hole, not around
  const planning::Truth truth(as_float(wall(1.3, 0.35)), robot, 0.0);
  planning::check_against_truth(r, truth, 0.2, kRes / 4);
  EXPECT_EQ(r.colliding, 1);
  EXPECT_EQ(r.plans[0].collides_truth, 1);
  EXPECT_LT(r.plans[0].truth_clearance, 0.1);
  EXPECT_EQ(r.closest_to_truth, r.plans[0].truth_clearance);
}

TEST(Planning, SamePlansForAnyThreadCountAndRun) {
  const octo::OccupancyMap m = octree_of(wall(1.3, 0.35));
  const Trajectory path = straight_path();
  const RobotModel robot = octo::aerial_robot(0.2);
  const std::vector<planning::PlanPair> pairs = {
      {0, 20, 2}, {2, 18, 1.6}, {20, 1, 1.9}, {3, 16, 1.3}};
  const auto a = planning::plan_in_octree(m, path, pairs, robot, box_params(1));
  const auto b = planning::plan_in_octree(m, path, pairs, robot, box_params(2));
  const auto c = planning::plan_in_octree(m, path, pairs, robot, box_params(2));
  ASSERT_EQ(a.found, 4u);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    EXPECT_EQ(a.plans[k].waypoints, b.plans[k].waypoints) << k;
    EXPECT_EQ(a.plans[k].waypoints, c.plans[k].waypoints) << k;
    EXPECT_EQ(a.plans[k].iterations, b.plans[k].iterations) << k;
  }
  // Another seed, other plans (the sampler follows the seed).
  planning::PlannerParams q = box_params(1);
  q.seed = 7;
  const auto d = planning::plan_in_octree(m, path, pairs, robot, q);
  bool differs = false;
  for (std::size_t k = 0; k < pairs.size(); ++k)
    differs |= d.plans[k].waypoints != a.plans[k].waypoints;
  EXPECT_TRUE(differs);
}

TEST(Planning, UnknownSpaceOccupiedNeedsCarvedSpaceAndRefusedStartsAreReported) {
  const octo::OccupancyMap m = octree_of(wall(1.3, 0.35));  // no rays: all else unknown
  const Trajectory path = straight_path();
  planning::PlannerParams p = box_params();
  p.unknown = planning::UnknownSpace::Occupied;
  // The flown body's cells are known free (the robot went through them), so the start is
  // valid, but the wall cuts them and the door is unknown: no plan.
  const auto r = planning::plan_in_octree(m, path, {{0, 20, 2}}, octo::aerial_robot(0.2), p);
  EXPECT_FALSE(r.plans[0].found);
  EXPECT_NE(r.plans[0].status, "Invalid start state");
  EXPECT_EQ(r.found, 0u);
  // Without the wall (one occupied cell far away, all else unknown) the flown path is a plan.
  // A gap in the record (record_gap: 10 median steps) is not flown: across it, no plan.
  const octo::OccupancyMap far = octree_of({{1.45, 2.45, 2.45}});
  Trajectory jump;
  for (int i = 0; i <= 20; ++i)
    jump.push_back(0.1 * i + (i > 10 ? 5.0 : 0.0),
                   Eigen::Vector3d(i <= 10 ? -1.0 + 0.1 * i : -0.5 + 0.1 * i, 0, 0),
                   Eigen::Quaterniond::Identity());
  const auto gap = planning::plan_in_octree(far, jump, {{0, 20, 2}}, octo::aerial_robot(0.2), p);
  EXPECT_FALSE(gap.plans[0].found);
  jump.stamps.clear();  // no stamps: every segment is joined
  const auto joined = planning::plan_in_octree(far, jump, {{0, 20, 2}}, octo::aerial_robot(0.2), p);
  ASSERT_TRUE(joined.plans[0].found) << joined.plans[0].status;
  for (const Eigen::Vector3d& w : joined.plans[0].waypoints)
    EXPECT_LE(std::hypot(w.y(), w.z()), 0.2 + kRes) << w.transpose();  // in the flown body's cells
  // A start inside the wall's reach with unknown space free: refused the same way.
  const auto s =
      planning::plan_in_octree(m, path, {{10, 0, 1}}, octo::aerial_robot(0.2), box_params());
  EXPECT_EQ(s.plans[0].status, "Invalid start state");
  EXPECT_EQ(planning::unknown_space_from_string("occupied"), planning::UnknownSpace::Occupied);
  EXPECT_THROW(planning::unknown_space_from_string("maybe"), ParameterError);
  EXPECT_THROW(planning::plan_in_octree(
                   m, path, {}, RobotModel{RobotType::Ground, 0.2, 1, 0.5, 0.1}, box_params()),
               ParameterError);
  planning::PlannerParams bad = box_params();
  bad.hi.x() = bad.lo.x();
  EXPECT_THROW(planning::plan_in_octree(m, path, {}, octo::aerial_robot(0.2), bad), ParameterError);
  bad = box_params();
  bad.max_cells = 1000;
  EXPECT_THROW(planning::plan_in_octree(m, path, {}, octo::aerial_robot(0.2), bad), ParameterError);
}

TEST(Planning, GroundPlanInTheGridKeepsItsFootprintFromOccupiedCells) {
  // A 4 x 4 m free grid with a wall across x in [0, 0.1) and a 0.6 m gap at y in [0.8, 1.4).
  octo::OccupancyGrid g;
  g.resolution = kRes;
  g.origin_u = g.origin_v = -2.0;
  g.width = g.height = 40;
  g.cells.assign(g.width * g.height, octo::kGridFree);
  std::vector<Eigen::Vector3d> occupied;  // cell centres, at height 0
  for (std::size_t j = 0; j < g.height; ++j) {
    if (j >= 28 && j < 34) continue;
    g.cells[j * g.width + 20] = octo::kGridOccupied;
    occupied.emplace_back(0.05, -2.0 + (static_cast<double>(j) + 0.5) * kRes, 0.0);
  }
  const RobotModel robot{RobotType::Ground, 0.2, 1.0, 0.5, 0.1, UpAxis::PosZ};
  const Trajectory path = straight_path(0.5);  // the camera 0.5 m above the floor
  planning::PlannerParams p;
  p.lo = Eigen::Vector3d(-1.9, -1.9, -1);
  p.hi = Eigen::Vector3d(1.9, 1.9, 1);
  auto r = planning::plan_in_grid(g, path, {{0, 20, 2}}, robot, 0.0, p);
  ASSERT_TRUE(r.plans[0].found) << r.plans[0].status;
  for (const auto& w : r.plans[0].waypoints) EXPECT_DOUBLE_EQ(w.z(), 0.5);
  // In the plane: the wall's squares (as cubes at height 0, the waypoints projected to it).
  std::vector<Eigen::Vector3d> flat = r.plans[0].waypoints;
  for (auto& w : flat) w.z() = 0;
  EXPECT_GT(min_distance_to_cubes(flat, occupied), 0.2 - kRes / 4);
  EXPECT_GT(r.plans[0].length, 2.0 + 1.0);  // through the gap at y ~ 1.1
  // The truth in the band (0.1, 1.0]: the wall's points at 0.5 m count, points on the floor do
  // not; the plan keeps clear of the wall.
  std::vector<Eigen::Vector3f> truth_pts;
  for (const auto& c : occupied) truth_pts.emplace_back(c.x(), c.y(), 0.5f);
  for (int i = -20; i < 20; ++i) truth_pts.emplace_back(0.1f * i, 0.0f, 0.02f);  // the floor
  const planning::Truth truth(truth_pts, robot, 0.0);
  EXPECT_GT(truth.path_clearance(path, record_gap(path), kRes / 4), 0.0);
  EXPECT_NEAR(truth.clearance(Eigen::Vector3d(-1.0, 0.0, 0.5)), std::hypot(1.05, 0.05), 1e-6);
  planning::check_against_truth(r, truth, 0.2 - kRes / 2, kRes / 4);
  EXPECT_EQ(r.colliding, 0);
  // Unknown space occupied: the wall's gap is free, so the plan goes through it. In a grid
  // that knows nothing, only the cells of the flown footprint (through the wall's cells, here
  // unknown) are free, as far as the path is joined: across a gap in the record, no plan.
  p.unknown = planning::UnknownSpace::Occupied;
  EXPECT_TRUE(planning::plan_in_grid(g, path, {{0, 20, 2}}, robot, 0.0, p).plans[0].found);
  octo::OccupancyGrid blank = g;
  blank.cells.assign(blank.width * blank.height, octo::kGridUnknown);
  planning::PlannerParams off = p;  // a box neither square nor centred (u and v not mixed up)
  off.lo = Eigen::Vector3d(-1.5, -0.7, -1);
  off.hi = Eigen::Vector3d(1.9, 1.3, 1);
  const auto along = planning::plan_in_grid(blank, path, {{0, 20, 2}}, robot, 0.0, off);
  ASSERT_TRUE(along.plans[0].found) << along.plans[0].status;
  off.max_cells = 100;  // the box's 35 x 21 cells of flown footprint
  EXPECT_THROW(planning::plan_in_grid(blank, path, {{0, 20, 2}}, robot, 0.0, off), ParameterError);
  for (const auto& w : along.plans[0].waypoints) EXPECT_LE(std::abs(w.y()), 0.2 + kRes) << w.y();
  Trajectory split = path;
  for (std::size_t i = 11; i < split.size(); ++i) split.stamps[i] += 5.0;
  for (std::size_t i = 11; i < split.size(); ++i) split.positions[i].x() += 0.5;
  EXPECT_FALSE(planning::plan_in_grid(blank, split, {{0, 20, 2}}, robot, 0.0, p).plans[0].found);
  p.unknown = planning::UnknownSpace::Free;
  // Wrong robot or up axis: refused.
  EXPECT_THROW(planning::plan_in_grid(g, path, {}, octo::aerial_robot(0.2), 0.0, p),
               ParameterError);
  RobotModel down = robot;
  down.up = UpAxis::NegY;
  EXPECT_THROW(planning::plan_in_grid(g, path, {}, down, 0.0, p), ParameterError);
}

TEST(Planning, PairsAreFarEnoughApartDeterministicAndPreferred) {
  Trajectory path;
  for (int i = 0; i < 200; ++i)
    path.push_back(0.1 * i, Eigen::Vector3d(0.05 * i, std::sin(0.05 * i), 0),
                   Eigen::Quaterniond::Identity());
  planning::PairParams pp;
  pp.pairs = 25;
  pp.min_share = 0.3;
  const auto a = planning::choose_pairs(path, pp);
  ASSERT_EQ(a.size(), 25u);
  const double total = path.path_length();
  std::vector<double> s(path.size(), 0.0);
  for (std::size_t i = 1; i < path.size(); ++i)
    s[i] = s[i - 1] + (path.positions[i] - path.positions[i - 1]).norm();
  for (const auto& p : a) {
    EXPECT_NE(p.start, p.goal);
    EXPECT_GE(std::abs(s[p.goal] - s[p.start]), 0.3 * total - 1e-9);
    EXPECT_NEAR(p.flown_length, std::abs(s[p.goal] - s[p.start]), 1e-9);
  }
  const auto b = planning::choose_pairs(path, pp);
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].start, b[k].start);
    EXPECT_EQ(a[k].goal, b[k].goal);
  }
  // A preference is honoured when a candidate meets it.
  const auto c =
      planning::choose_pairs(path, pp, [](std::size_t x, std::size_t y) { return y > x; });
  for (const auto& p : c) EXPECT_GT(p.goal, p.start);
  Trajectory still;
  still.push_back(0, Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity());
  still.push_back(1, Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity());
  EXPECT_TRUE(planning::choose_pairs(still, pp).empty());
  pp.min_share = 1.0;
  EXPECT_THROW(planning::choose_pairs(path, pp), ParameterError);
}

TEST(Planning, FlownClearanceSkipsGapsInTheRecord) {
  // Poses every 0.1 s at x = -1, then, 10 s later, at x = +1: the wall at x = 0 lies across
  // the gap, which was not flown.
  Trajectory path;
  for (int i = 0; i < 10; ++i)
    path.push_back(0.1 * i, Eigen::Vector3d(-1, 0.01 * i, 0), Eigen::Quaterniond::Identity());
  for (int i = 0; i < 10; ++i)
    path.push_back(10 + 0.1 * i, Eigen::Vector3d(1, 0.01 * i, 0), Eigen::Quaterniond::Identity());
  const planning::Truth truth(as_float(wall(5.0, 0.0)), octo::aerial_robot(0.2), 0.0);
  EXPECT_NEAR(truth.path_clearance(path, record_gap(path), 0.01), std::hypot(0.95, 0.05), 1e-6);
  EXPECT_LT(truth.path_clearance(path, std::numeric_limits<double>::infinity(), 0.01), 0.06);
  EXPECT_THROW(truth.path_clearance(path, 1.0, 0.0), ParameterError);
}

}  // namespace
}  // namespace slampost

namespace slampost {
namespace {
TEST(Planning, AnEmptyGridIsUnknownEverywhere) {
  const octo::OccupancyGrid g;  // no cell: every state is in unknown space
  const RobotModel robot{RobotType::Ground, 0.2, 1.0, 0.5, 0.1, UpAxis::PosZ};
  const Trajectory path = straight_path(0.5);  // the camera 0.5 m above the floor
  planning::PlannerParams p;
  p.lo = Eigen::Vector3d(-2, -2, -1);
  p.hi = Eigen::Vector3d(2, 2, 1);
  const auto free = planning::plan_in_grid(g, path, {{0, 20, 2}}, robot, 0.0, p);
  ASSERT_TRUE(free.plans[0].found) << free.plans[0].status;
  EXPECT_NEAR(free.plans[0].length, 2.0, 1e-9);  // straight: nothing is in the way
  // Unknown space occupied: only the flown footprint is known free (the robot went through it).
  p.unknown = planning::UnknownSpace::Occupied;
  const auto along = planning::plan_in_grid(g, path, {{0, 20, 2}}, robot, 0.0, p);
  ASSERT_TRUE(along.plans[0].found) << along.plans[0].status;
  EXPECT_NEAR(along.plans[0].length, 2.0, 1e-9);
}

// The simulator's obstacles (SimParams::obstacles) give the planner's check pairs whose straight
// line the truth blocks, which the built-in paths alone hardly have, and the paths go round them
// with the robots of PLANNING.md clear of every surface.
TEST(Planning, SimulatedObstaclesBlockStraightLinesAndThePathsGoRoundThem) {
  struct Case {
    const char* preset;
    RobotModel robot;
    double duration;  ///< the same route in fewer frames (the lab's loop takes 30 s)
  };
  auto robot = [](RobotType type, double radius, double height) {
    RobotModel r;
    r.type = type;
    r.radius = radius;
    r.height = height;
    r.camera_height = 1.5;
    r.step = 0.2;  // above the street's 0.15 m curbs; the floors and the road are at z = 0
    return r;
  };
  const std::vector<Case> cases = {{"fr2-desk", robot(RobotType::Aerial, 0.15, 0), 25},
                                   {"lab-flight", robot(RobotType::Aerial, 0.25, 0), 30},
                                   {"tum-indoor-10m", robot(RobotType::Ground, 0.3, 1.0), 10},
                                   {"malaga-10m", robot(RobotType::Ground, 0.9, 1.8), 2.5}};
#if defined(SLAMPOST_TEST_ASAN)
  // About 10x slower under ASan: one aerial and one ground preset there; Release runs all four.
  const std::vector<Case> run(cases.begin() + 1, cases.begin() + 3);
#else
  const std::vector<Case>& run = cases;
#endif
  for (const Case& c : run) {
    std::size_t blocked[2] = {0, 0};
    for (const bool obstacles : {false, true}) {
      sim::SimParams p = sim::preset(c.preset);
      p.duration = c.duration;
      p.frame_rate = 5;            // the route is the same
      p.reference_spacing = 0.05;  // the truth every 5 cm: far below the radii and clearances
      p.obstacles = obstacles;
      const sim::SimResult s = sim::simulate(p, Parallel{2});
      const planning::Truth truth(s.reference.positions, c.robot, 0.0);
      const Trajectory& gt = s.groundtruth;
      EXPECT_GT(truth.path_clearance(gt, record_gap(gt), 0.02), c.robot.radius)
          << c.preset << (obstacles ? " with obstacles" : "");
      // 40 chords, each from a position to the one half the path further on.
      const std::size_t n = gt.size();
      for (std::size_t k = 0; k < 40; ++k) {
        const std::size_t a = k * n / 40, b = (a + n / 2) % n;
        if (truth.clearance({gt.positions[a], gt.positions[b]}, 0.02) < c.robot.radius)
          ++blocked[obstacles];
      }
    }
    EXPECT_GT(blocked[1], blocked[0]) << c.preset;
    EXPECT_GE(blocked[1], 4u) << c.preset;
  }
}
}  // namespace
}  // namespace slampost
