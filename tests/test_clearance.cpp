// The clearance rule measured on the octree's cells (TrajectoryClearanceParams::cell_size): a
// point goes exactly when the cell holding it would touch the robot's body on the path. The
// oracle is cube_touches_body at dense samples of the path, with liboctomap's own cells.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/robot.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

/// Positions every `h` along the path's segments.
std::vector<Eigen::Vector3d> samples(const Trajectory& t, double h) {
  std::vector<Eigen::Vector3d> s;
  for (std::size_t i = 0; i + 1 < t.size(); ++i) {
    const Eigen::Vector3d a = t.positions[i], b = t.positions[i + 1];
    const int n = std::max(1, static_cast<int>(std::ceil((b - a).norm() / h)));
    for (int k = 0; k <= n; ++k) s.push_back(a + (static_cast<double>(k) / n) * (b - a));
  }
  return s;
}

/// The cell's centre as liboctomap's key gives it: key floor(x / c), centre (key + 0.5) c.
Eigen::Vector3d centre_of(const Eigen::Vector3f& p, double c) {
  Eigen::Vector3d m;
  for (int a = 0; a < 3; ++a) m[a] = (std::floor((1.0 / c) * static_cast<double>(p[a])) + 0.5) * c;
  return m;
}

bool touches(const Eigen::Vector3d& centre, double c, const std::vector<Eigen::Vector3d>& at,
             const RobotModel& r) {
  for (const auto& s : at)
    if (cube_touches_body(centre, c, s, r)) return true;
  return false;
}

struct Case {
  const char* name;
  RobotModel strict, relaxed;  ///< relaxed: a little larger everywhere, for "must stay"
  std::optional<filters::GroundBody> ground;
};

/// For every point: removed when the strict body touches its cell at a sample, kept when
/// even the relaxed body does not (the rest lies within the samples' error and is skipped).
/// Then the guarantee itself: liboctomap's cells of the kept points touch no sample.
void check(const Case& k, const PointCloud& cloud, const Trajectory& path, double cell) {
  SCOPED_TRACE(k.name);
  const std::vector<Eigen::Vector3d> at = samples(path, 0.002);
  std::vector<char> removed_by[2];
  for (const int threads : {1, 2}) {
    filters::TrajectoryClearanceParams p;
    p.clearance = k.strict.radius;
    p.cell_size = cell;
    p.ground = k.ground;
    p.parallel = Parallel{threads};
    const auto r = filters::trajectory_clearance_filter(cloud, path, p);
    ASSERT_EQ(r.kept.size() + r.removed.size(), cloud.size());
    auto& rm = removed_by[threads - 1];
    rm.assign(cloud.size(), 0);
    for (const auto i : r.removed) {
      rm[i] = 1;
      EXPECT_LE(r.distances[i], k.strict.radius + 1e-6);
    }
    for (const auto i : r.kept) EXPECT_TRUE(std::isinf(r.distances[i]));
  }
  EXPECT_EQ(removed_by[0], removed_by[1]);
  std::size_t must_go = 0, must_stay = 0;
  PointCloud kept;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d m = centre_of(cloud.positions[i], cell);
    const bool go = removed_by[0][i];
    if (!go) kept.positions.push_back(cloud.positions[i]);
    if (touches(m, cell, at, k.strict)) {
      ++must_go;
      EXPECT_TRUE(go) << "point " << i << " stays, its cell touches the body";
    } else if (!touches(m, cell, at, k.relaxed)) {
      ++must_stay;
      EXPECT_FALSE(go) << "point " << i << " goes, its cell is clear of the body";
    }
  }
  EXPECT_GT(must_go, 200u);
  EXPECT_GT(must_stay, 1000u);
  // liboctomap's own keys for the kept points: no cell touches the body anywhere sampled.
  std::size_t near = 0;
  for (const auto& key : octo::occupied_cells(kept, cell)) {
    Eigen::Vector3d m;
    for (int a = 0; a < 3; ++a) m[a] = (static_cast<double>(key[a]) - 32768.0 + 0.5) * cell;
    EXPECT_FALSE(touches(m, cell, at, k.strict)) << m.transpose();
    near += touches(m, cell, at, k.relaxed);
  }
  EXPECT_LT(near, 1000u);
}

}  // namespace

TEST(Clearance, CellsRemovedExactlyWhereTheyTouchTheBody) {
  std::mt19937 g(5);
  std::uniform_real_distribution<double> u(0.0, 4.0);
  PointCloud cloud;
  for (int i = 0; i < 6000; ++i)
    cloud.positions.emplace_back(static_cast<float>(u(g)), static_cast<float>(u(g) - 2.0),
                                 static_cast<float>(u(g) / 2.0));
  Trajectory path;  // a winding path, rising a little, with one repeated pose
  for (int i = 0; i < 14; ++i)
    path.push_back(i, {0.3 * i, 0.8 * std::sin(0.5 * i), 1.0 + 0.02 * i},
                   Eigen::Quaterniond::Identity());
  path.push_back(14, path.positions.back(), Eigen::Quaterniond::Identity());
  const double cell = 0.13;

  Case aerial{"aerial", octo::aerial_robot(0.3), octo::aerial_robot(0.31), std::nullopt};
  check(aerial, cloud, path, cell);

  // A ground robot on the floor 1.2 below the camera: step 0.15, height 0.7.
  RobotModel gr;
  gr.type = RobotType::Ground;
  gr.radius = 0.3;
  gr.camera_height = 1.2;
  gr.step = 0.15;
  gr.height = 0.7;
  RobotModel relaxed = gr;
  relaxed.radius += 0.01;
  relaxed.step -= 0.01;
  relaxed.height += 0.01;
  Case ground{"ground", gr, relaxed, filters::GroundBody{UpAxis::PosZ, 1.2, 0.15, 0.7}};
  check(ground, cloud, path, cell);

  // Up along -y (KITTI's camera frame): the same points and path with y and z swapped and y
  // negated, so heights are -y.
  PointCloud flipped;
  for (const auto& q : cloud.positions) flipped.positions.emplace_back(q.x(), -q.z(), q.y());
  Trajectory fpath;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const Eigen::Vector3d q = path.positions[i];
    fpath.push_back(path.stamps[i], {q.x(), -q.z(), q.y()}, Eigen::Quaterniond::Identity());
  }
  RobotModel gy = gr, ry = relaxed;
  gy.up = ry.up = UpAxis::NegY;
  Case kitti{"ground, up -y", gy, ry, filters::GroundBody{UpAxis::NegY, 1.2, 0.15, 0.7}};
  check(kitti, flipped, fpath, cell);
}

TEST(Clearance, CellSizeIsChecked) {
  PointCloud c = test::random_cloud(100, 1, 1.f);
  Trajectory t;
  t.push_back(0, {0, 0, 0}, Eigen::Quaterniond::Identity());
  filters::TrajectoryClearanceParams p;
  p.clearance = 0.1;
  for (const double bad :
       {-0.1, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::quiet_NaN()}) {
    p.cell_size = bad;
    EXPECT_THROW(filters::trajectory_clearance_filter(c, t, p), ParameterError);
  }
  // A single pose: the cells within the clearance of it go, with every point they hold.
  p.cell_size = 0.25;
  const auto r = filters::trajectory_clearance_filter(c, t, p);
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3d m = centre_of(c.positions[i], 0.25);
    const bool in = cube_touches_body(m, 0.25, Eigen::Vector3d::Zero(), octo::aerial_robot(0.1));
    EXPECT_EQ(std::isfinite(r.distances[i]), in) << i;
  }
}
