#include <gtest/gtest.h>
#include <octomap/OcTree.h>
#include <octomap/math/Utils.h>

#include <cmath>
#include <memory>
#include <sstream>

#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

// liboctomap's own InsertScan unit test: 360 x 360 rays from (0.01, 0.01, 0.02) to a sphere of
// radius 2, points generated exactly as there (octomath's float rotations).
std::vector<Eigen::Vector3d> octomap_test_sphere() {
  std::vector<Eigen::Vector3d> pts;
  const octomap::point3d origin(0.01f, 0.01f, 0.02f);
  octomap::point3d on_surface(2.01f, 0.01f, 0.01f);
  for (int i = 0; i < 360; ++i) {
    for (int j = 0; j < 360; ++j) {
      const octomap::point3d p = origin + on_surface;
      pts.emplace_back(p.x(), p.y(), p.z());
      on_surface.rotate_IP(0, 0, DEG2RAD(1.));
    }
    on_surface.rotate_IP(0, DEG2RAD(1.), 0);
  }
  return pts;
}

octo::OccupancyParams params(double res) {
  octo::OccupancyParams p;
  p.resolution = res;
  return p;
}

// A wall of points at x = 2 (y, z in [-1, 1]) seen from keyframes on the x axis.
PointCloud wall() {
  PointCloud c;
  for (int y = -20; y <= 20; ++y)
    for (int z = -20; z <= 20; ++z)
      c.positions.emplace_back(2.0f, 0.05f * static_cast<float>(y), 0.05f * static_cast<float>(z));
  return c;
}

Trajectory line_keyframes() {
  Trajectory t;
  for (int k = 0; k < 3; ++k)
    t.push_back(static_cast<double>(k), Eigen::Vector3d(0.1 * k, 0.0, 0.0),
                Eigen::Quaterniond::Identity());
  return t;
}

}  // namespace

TEST(OctoMap, ReproducesLiboctomapInsertScanTest) {
  const auto pts = octomap_test_sphere();
  // liboctomap's test inserts one ray per point (discretize false).
  auto p = params(0.05);
  p.discretize = false;
  octo::OccupancyMap m(p);
  m.insert_scan(pts, Eigen::Vector3d(0.01f, 0.01f, 0.02f));
  EXPECT_EQ(m.stats().tree_nodes, 53959u);
  // The same scan with rays cut at 1 m (docs/STUDY.md, section 5).
  p.max_range = 1.0;
  octo::OccupancyMap m1(p);
  m1.insert_scan(pts, Eigen::Vector3d(0.01f, 0.01f, 0.02f));
  EXPECT_EQ(m1.stats().tree_nodes, 6382u);
}

// discretize (the default): the tree liboctomap builds with its own discretize option, for
// points in range; points beyond the octree's range are skipped, where liboctomap wraps their
// keys into cells on the other side.
TEST(OctoMap, DiscretizedScansAreLiboctomapsAndSkipPointsOutOfRange) {
  auto pts = octomap_test_sphere();
  const Eigen::Vector3d origin(0.01f, 0.01f, 0.02f);
  for (double max_range : {-1.0, 1.0, 2.0}) {
    auto p = params(0.05);
    p.max_range = max_range;
    octo::OccupancyMap m(p);
    m.insert_scan(pts, origin);
    octomap::OcTree t(0.05);
    octomap::Pointcloud pc;
    for (const auto& q : pts) pc.push_back(octomap::point3d(q.x(), q.y(), q.z()));
    t.insertPointCloud(pc, octomap::point3d(0.01f, 0.01f, 0.02f), max_range, false, true);
    std::ostringstream os;
    t.write(os);
    const std::string theirs = os.str(), ours = m.serialize_ot();
    EXPECT_EQ(ours.substr(ours.find("data")), theirs.substr(theirs.find("data"))) << max_range;
    // .bt: liboctomap's own file, header included (slampost writes it without printing).
    std::ostringstream bt;
    t.writeBinaryConst(bt);
    EXPECT_TRUE(m.serialize_bt() == bt.str()) << max_range;
  }
  // Many points in one cell: one ray. A point 1e5 away (outside the 2^16-cell range at 0.05)
  // changes nothing.
  octo::OccupancyMap a(params(0.05)), b(params(0.05));
  a.insert_scan({{1.0, 0.0, 0.0}}, Eigen::Vector3d::Zero());
  EXPECT_EQ(
      b.insert_scan({{1.0, 0.0, 0.0}, {1.001, 0.002, 0.003}, {1.01, 0.01, 0.01}, {1e5, 0.0, 0.0}},
                    Eigen::Vector3d::Zero()),
      1u);
  EXPECT_EQ(a.serialize_ot(), b.serialize_ot());
  EXPECT_EQ(b.ray_end({1.01, 0.01, 0.01}), b.ray_end({1.0, 0.0, 0.0}));
  EXPECT_EQ(b.ray_end({1e5, 0.0, 0.0}), Eigen::Vector3d(1e5, 0.0, 0.0));
}

TEST(OctoMap, BtWrittenBySlampostReadsBackInLiboctomap) {
  const auto dir = test::temp_dir();
  octo::OccupancyMap m(params(0.05));
  m.insert_scan(octomap_test_sphere(), Eigen::Vector3d(0.01f, 0.01f, 0.02f));
  const auto before = m.stats();
  m.write_bt(dir / "m.bt");
  m.write_ot(dir / "m.ot");
  const auto after = m.stats();  // the const writer does not prune or change the tree
  EXPECT_EQ(before.tree_nodes, after.tree_nodes);
  EXPECT_EQ(before.leaves, after.leaves);
  // Read with liboctomap itself.
  octomap::OcTree t(0.1);
  ASSERT_TRUE(t.readBinary((dir / "m.bt").string()));
  EXPECT_EQ(t.getNumLeafNodes(), before.leaves);
  EXPECT_DOUBLE_EQ(t.getResolution(), 0.05);
  std::size_t occ = 0;
  for (auto it = t.begin_leafs(); it != t.end_leafs(); ++it) occ += t.isNodeOccupied(*it);
  EXPECT_EQ(occ, before.occupied_leaves);
  std::unique_ptr<octomap::AbstractOcTree> ot(
      octomap::AbstractOcTree::read((dir / "m.ot").string()));
  ASSERT_TRUE(ot);
  EXPECT_EQ(ot->size(), before.tree_nodes);
  // And through our reader.
  const auto back = octo::OccupancyMap::read_bt(dir / "m.bt");
  EXPECT_EQ(back.stats().leaves, before.leaves);
  EXPECT_EQ(back.stats().occupied_leaves, before.occupied_leaves);
  // .bt and .ot through read(), told apart by the first line: the same tree.
  for (const char* f : {"m.bt", "m.ot"}) {
    const auto r = octo::OccupancyMap::read(dir / f);
    EXPECT_EQ(r.stats().leaves, before.leaves) << f;
    EXPECT_EQ(r.stats().occupied_leaves, before.occupied_leaves) << f;
    EXPECT_DOUBLE_EQ(r.resolution(), 0.05) << f;
  }
  // The library never prints: liboctomap's readers and its .bt writer would.
  testing::internal::CaptureStderr();
  testing::internal::CaptureStdout();
  const std::string bt_bytes = m.serialize_bt(), ot_bytes = m.serialize_ot();
  const auto from_bt = octo::OccupancyMap::parse(bt_bytes, "m.bt");
  const auto from_ot = octo::OccupancyMap::parse(ot_bytes, "m.ot");
  m.write_bt(dir / "again.bt");
  (void)octo::OccupancyMap::read(dir / "m.ot");
  const std::string printed =
      testing::internal::GetCapturedStderr() + testing::internal::GetCapturedStdout();
  EXPECT_EQ(printed, "");
  EXPECT_EQ(from_bt.stats().tree_nodes, before.tree_nodes);
  EXPECT_EQ(from_ot.stats().tree_nodes, before.tree_nodes);
  EXPECT_TRUE(from_ot.serialize_ot() == ot_bytes);
  EXPECT_TRUE(from_bt.serialize_bt() == bt_bytes);
  // Bad file: a clear error.
  io::write_file_atomic(dir / "bad.bt", std::string("not an octree"));
  EXPECT_THROW(octo::OccupancyMap::read_bt(dir / "bad.bt"), InputError);
  EXPECT_THROW(octo::OccupancyMap::read(dir / "bad.bt"), InputError);
  // Trees liboctomap would read past their end, or below the finest level, are refused before
  // it sees them, with the byte offset; so are bad headers.
  const std::string bt = m.serialize_bt(), ots = m.serialize_ot();
  auto error_of = [](const std::string& bytes) {
    try {
      octo::OccupancyMap::parse(bytes, "t");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::size_t data = bt.find("data\n") + 5;
  EXPECT_NE(error_of(bt.substr(0, bt.size() - 1)).find("ends inside a node"), std::string::npos);
  EXPECT_NE(error_of(ots.substr(0, ots.size() - 3)).find("ends inside a node"), std::string::npos);
  EXPECT_NE(
      error_of(bt.substr(0, data) + std::string(40, '\xff')).find("below the octree's 16 levels"),
      std::string::npos);
  std::string ot_deep = ots.substr(0, ots.find("data\n") + 5);
  for (int i = 0; i < 20; ++i) ot_deep += std::string("\0\0\0\0\x01", 5);
  EXPECT_NE(error_of(ot_deep).find("below the octree's 16 levels"), std::string::npos);
  std::string bad_res = bt;
  bad_res.replace(bad_res.find("res "), 8, "res -1\n#");
  EXPECT_NE(error_of(bad_res).find("'res' must be"), std::string::npos) << error_of(bad_res);
  EXPECT_NE(error_of(bt.substr(0, data - 5)).find("without a 'data' line"), std::string::npos);
  std::string color = ots;
  color.replace(color.find("id OcTree"), 9, "id ColorOcTree");
  EXPECT_NE(error_of(color).find("not an occupancy OcTree"), std::string::npos);
  // Never over an input.
  EXPECT_THROW(m.write_bt(dir / "m.ot", {dir / "m.ot"}), ParameterError);
}

TEST(OctoMap, FreeSpaceFromKeyframeRays) {
  PointCloud c = wall();
  const Trajectory kf = line_keyframes();
  // Nearest-keyframe origins (no attribute).
  octo::OccupancyMap m = octo::build_occupancy_map(c, kf, params(0.05));
  EXPECT_EQ(m.build_stats.origin_from_nearest, c.size());
  EXPECT_EQ(m.build_stats.scans, 1u);  // every wall point is nearest to the last keyframe
  EXPECT_EQ(m.state({1.0, 0.0, 0.0}), octo::CellState::Free);
  EXPECT_EQ(m.state({2.0, 0.0, 0.0}), octo::CellState::Occupied);
  EXPECT_EQ(m.state({3.0, 0.0, 0.0}), octo::CellState::Unknown);
  // Observing-keyframe attribute: rays from keyframe 0 for half the points.
  Attribute& a = c.add_attribute("first_keyframe", ScalarType::Int32, 0.0);
  for (std::size_t i = 0; i < c.size(); i += 2) a.values[i] = 2;
  octo::OccupancyMap m2 = octo::build_occupancy_map(c, kf, params(0.05));
  EXPECT_EQ(m2.build_stats.origin_from_attribute, c.size());
  EXPECT_EQ(m2.build_stats.scans, 2u);
  EXPECT_EQ(m2.build_stats.rays, c.size());
  EXPECT_EQ(m2.state({0.05, 0.0, 0.0}), octo::CellState::Free);  // only keyframe 0's rays pass here
  a.values[3] = 7;                                               // no such keyframe
  EXPECT_THROW(octo::build_occupancy_map(c, kf, params(0.05)), InputError);
  // Occupied only: no free cells; rays without keyframes are a usage error.
  auto p = params(0.05);
  p.rays = false;
  const auto occ = octo::build_occupancy_map(c, Trajectory{}, p).stats();
  EXPECT_EQ(occ.free_leaves, 0u);
  EXPECT_GT(occ.occupied_leaves, 0u);
  EXPECT_THROW(octo::build_occupancy_map(c, Trajectory{}, params(0.05)), ParameterError);
}

// A thin edge: one point whose cell the rays of later keyframes cross on their way to points
// behind it. liboctomap's insertion carves the cell free (one hit, then five misses); with
// points_occupied the cell ends occupied at one hit's log-odds, and no other cell changes.
TEST(OctoMap, CellsHoldingPointsEndOccupied) {
  PointCloud c;
  const Eigen::Vector3f edge(1.02f, 0.025f, 0.025f);  // the cell [1, 1.05) x [0, 0.05)^2
  c.positions.push_back(edge);
  Trajectory kf;
  kf.push_back(0.0, Eigen::Vector3d(0.0, 0.025, 0.025), Eigen::Quaterniond::Identity());
  for (int k = 1; k <= 5; ++k) {
    const double y = 0.025 + 0.004 * k;
    kf.push_back(static_cast<double>(k), Eigen::Vector3d(0.0, y, 0.025),
                 Eigen::Quaterniond::Identity());
    c.positions.emplace_back(2.02f, static_cast<float>(y), 0.025f);
  }
  Attribute& a = c.add_attribute("first_keyframe", ScalarType::Int32, 0.0);
  for (std::size_t i = 1; i < c.size(); ++i) a.values[i] = static_cast<double>(i);
  auto p = params(0.05);
  p.points_occupied = false;
  const octo::OccupancyMap plain = octo::build_occupancy_map(c, kf, p);
  EXPECT_EQ(plain.state(edge.cast<double>()), octo::CellState::Free);
  EXPECT_EQ(plain.build_stats.cells_kept_occupied, 0u);
  p.points_occupied = true;
  const octo::OccupancyMap kept = octo::build_occupancy_map(c, kf, p);
  EXPECT_EQ(kept.state(edge.cast<double>()), octo::CellState::Occupied);
  EXPECT_EQ(kept.build_stats.cells_kept_occupied, 1u);
  // Only the edge's cell differs: the same leaves, one more occupied and one fewer free.
  const octo::OccupancyStats sp = plain.stats(), sk = kept.stats();
  EXPECT_EQ(sk.occupied_leaves, sp.occupied_leaves + 1);
  EXPECT_EQ(sk.free_leaves + 1, sp.free_leaves);
  EXPECT_EQ(kept.state({0.98, 0.025, 0.025}), octo::CellState::Free);
  EXPECT_EQ(kept.state({1.07, 0.025, 0.025}), octo::CellState::Free);
  // With observed points: only cells that hold one of them too are kept (a cell of upsampled
  // points only follows the rays).
  PointCloud elsewhere;
  elsewhere.positions.emplace_back(1.02f, 0.075f, 0.025f);  // the next cell along y
  const octo::OccupancyMap guessed = octo::build_occupancy_map(c, kf, p, &elsewhere);
  EXPECT_EQ(guessed.state(edge.cast<double>()), octo::CellState::Free);
  EXPECT_EQ(guessed.build_stats.cells_kept_occupied, 0u);
  PointCloud seen;
  seen.positions.emplace_back(1.001f, 0.001f, 0.049f);  // the edge's cell, another point
  const octo::OccupancyMap observed = octo::build_occupancy_map(c, kf, p, &seen);
  EXPECT_EQ(observed.state(edge.cast<double>()), octo::CellState::Occupied);
  EXPECT_EQ(observed.build_stats.cells_kept_occupied, 1u);
  // Rays cut at max_range leave their far end unmarked, and the rule leaves it so: the points
  // behind the edge (2.02 m from their keyframes) are beyond a 1.5 m range.
  auto cut = p;
  cut.max_range = 1.5;
  const octo::OccupancyMap ranged = octo::build_occupancy_map(c, kf, cut);
  EXPECT_EQ(ranged.state({2.02, 0.03, 0.025}), octo::CellState::Unknown);
  EXPECT_EQ(ranged.state(edge.cast<double>()), octo::CellState::Occupied);
  // Its value is one hit's log-odds (liboctomap reads the .ot's full log-odds back).
  std::istringstream ot(kept.serialize_ot());
  std::unique_ptr<octomap::AbstractOcTree> t(octomap::AbstractOcTree::read(ot));
  auto* tree = dynamic_cast<octomap::OcTree*>(t.get());
  ASSERT_NE(tree, nullptr);
  const octomap::OcTreeNode* n = tree->search(1.02, 0.025, 0.025);
  ASSERT_NE(n, nullptr);
  EXPECT_FLOAT_EQ(n->getLogOdds(), octomap::logodds(0.7));
}

TEST(OctoMap, PlanningFigures) {
  const PointCloud c = wall();
  const Trajectory kf = line_keyframes();
  const auto m = octo::build_occupancy_map(c, kf, params(0.05));
  auto f = octo::planning_figures(m, kf, octo::aerial_robot(0.3), &c);
  EXPECT_EQ(f.positions, 3u);
  EXPECT_EQ(f.blocked_positions, 0u);
  EXPECT_DOUBLE_EQ(f.precision, 1.0);
  EXPECT_DOUBLE_EQ(f.recall, 1.0);
  EXPECT_DOUBLE_EQ(f.iou, 1.0);
  // A false obstacle right on the path is counted.
  PointCloud bad = c;
  bad.positions.emplace_back(0.12f, 0.0f, 0.0f);
  const auto mb = octo::build_occupancy_map(bad, kf, params(0.05));
  f = octo::planning_figures(mb, kf, octo::aerial_robot(0.1), &c);
  EXPECT_GE(f.blocked_positions, 1u);
  EXPECT_LT(f.precision, 1.0);
  EXPECT_DOUBLE_EQ(f.recall, 1.0);
  // A robot radius reaching the wall (its cells start at x = 2.0) blocks the last keyframe
  // (x = 0.2, 1.8 away) only; a ball that just touches a cell (1.9 from x = 0.1) counts too.
  EXPECT_EQ(octo::planning_figures(m, kf, octo::aerial_robot(1.85), nullptr).blocked_positions, 1u);
  EXPECT_EQ(octo::planning_figures(m, kf, octo::aerial_robot(1.9), nullptr).blocked_positions, 2u);
}

TEST(OctoMap, BadParameters) {
  for (double r : {0.0, -1.0, std::nan("")})
    EXPECT_THROW(octo::OccupancyMap m(params(r)), ParameterError);
  auto p = params(0.1);
  p.prob_hit = 0.4;
  EXPECT_THROW(octo::OccupancyMap m(p), ParameterError);
  p = params(0.1);
  p.prob_miss = 0.6;
  EXPECT_THROW(octo::OccupancyMap m(p), ParameterError);
  PointCloud far;
  far.positions.emplace_back(1e6f, 0.f, 0.f);
  p = params(0.01);
  p.rays = false;
  EXPECT_THROW(octo::build_occupancy_map(far, Trajectory{}, p), InputError);
}
