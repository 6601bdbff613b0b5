#include <gtest/gtest.h>

#include "io_helpers.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "test_util.hpp"

using namespace slampost;
using test::expect_input_error;

namespace {
Trajectory sample_trajectory() {
  Trajectory t;
  for (int i = 0; i < 20; ++i) {
    const double a = 0.1 * i;
    t.push_back(
        1311868164.363181 + 0.033 * i, {std::cos(a), std::sin(a), 0.01 * i},
        Eigen::Quaterniond(Eigen::AngleAxisd(a, Eigen::Vector3d(0.3, 0.5, 0.8).normalized())));
  }
  return t;
}
}  // namespace

TEST(TrajectoryIo, RoundTripEveryFormat) {
  const Trajectory t = sample_trajectory();
  for (auto f :
       {io::TrajectoryFormat::Tum, io::TrajectoryFormat::Kitti, io::TrajectoryFormat::Euroc}) {
    const io::TrajectoryData d =
        io::parse_trajectory(io::serialize(t, f), "t", io::TrajectoryFormat::Auto);
    EXPECT_EQ(d.report.format, io::to_string(f));
    ASSERT_EQ(d.trajectory.size(), t.size());
    for (std::size_t i = 0; i < t.size(); ++i) {
      EXPECT_NEAR((d.trajectory.positions[i] - t.positions[i]).norm(), 0.0, 1e-12);
      EXPECT_NEAR(d.trajectory.orientations[i].angularDistance(t.orientations[i]), 0.0, 1e-7);
      if (f == io::TrajectoryFormat::Tum) {
        EXPECT_EQ(d.trajectory.stamps[i], t.stamps[i]);
      }
      if (f == io::TrajectoryFormat::Euroc) {
        EXPECT_NEAR(d.trajectory.stamps[i], t.stamps[i], 1e-6);
      }
    }
    EXPECT_EQ(d.trajectory.has_stamps(), f != io::TrajectoryFormat::Kitti);
  }
}

TEST(TrajectoryIo, QuaternionOrderAndNanoseconds) {
  // TUM: scalar last; EuRoC: scalar first, nanoseconds.
  const io::TrajectoryData tum = io::parse_trajectory(
      "1.0 1 2 3 0 0 0.7071067811865476 0.7071067811865476\n", "t", io::TrajectoryFormat::Auto);
  EXPECT_NEAR(tum.trajectory.orientations[0].w(), 0.7071067811865476, 1e-12);
  EXPECT_NEAR(tum.trajectory.orientations[0].z(), 0.7071067811865476, 1e-12);
  const io::TrajectoryData eu = io::parse_trajectory(
      "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],q_RS_y [],q_RS_z "
      "[],v_x\n"
      "1403715273262142976,1,2,3,0.7071067811865476,0,0,0.7071067811865476,0.5\n",
      "e", io::TrajectoryFormat::Auto);
  EXPECT_EQ(eu.report.format, "euroc");
  EXPECT_NEAR(eu.trajectory.stamps[0], 1403715273.262142976, 1e-9);
  EXPECT_NEAR(eu.trajectory.orientations[0].z(), 0.7071067811865476, 1e-12);
  // ORB-SLAM3 writes TUM files with nanosecond stamps.
  const io::TrajectoryData ns =
      io::parse_trajectory("1403715273262142976 1 2 3 0 0 0 1\n1403715273312142976 1 2 3 0 0 0 1\n",
                           "n", io::TrajectoryFormat::Tum);
  EXPECT_NEAR(ns.trajectory.stamps[1], 1403715273.312142976, 1e-9);
  ASSERT_FALSE(ns.report.notes.empty());
}

TEST(TrajectoryIo, BadInput) {
  expect_input_error([] { io::parse_trajectory("", "e.txt", io::TrajectoryFormat::Auto); },
                     "^e\\.txt:0?:? ?empty file");
  expect_input_error(
      [] { io::parse_trajectory("1 2 3 4 5\n", "c.txt", io::TrajectoryFormat::Auto); },
      "^c\\.txt:1: cannot tell the trajectory format from 5 columns");
  expect_input_error(
      [] {
        io::parse_trajectory("1 2 3 4 0 0 0 1\n1 2 3 4 0 0 0\n", "t.txt",
                             io::TrajectoryFormat::Auto);
      },
      "^t\\.txt:2: expected 8 values");
  expect_input_error(
      [] {
        io::parse_trajectory("1 2 3 4 0 0 0 1\n1 2 x 4 0 0 0 1\n", "n.txt",
                             io::TrajectoryFormat::Auto);
      },
      "^n\\.txt:2: expected a number in column 3, found 'x'");
  expect_input_error(
      [] { io::parse_trajectory("1 2 3 4 0 0 0 0\n", "q.txt", io::TrajectoryFormat::Tum); },
      "^q\\.txt:1: zero quaternion");
  expect_input_error(
      [] {
        io::parse_trajectory("2 0 0 0 0 2 0 0 0 0 2 0\n", "k.txt", io::TrajectoryFormat::Auto);
      },
      "^k\\.txt:1: the 3x3 rotation block has determinant 8");
  EXPECT_THROW(io::parse_trajectory("1 0 0 0 0 1 0 0 0 0 1 0\n", "k.txt",
                                    io::TrajectoryFormat::Kitti, "0\n1\n", "times.txt"),
               InputError);
  EXPECT_THROW(io::trajectory_format_from_string("bag"), ParameterError);
}

TEST(TrajectoryIo, RealFilesLoadWithExpectedCounts) {
  SLAMPOST_REQUIRE_DATA("tum_fr2_desk/fr2_desk_groundtruth.txt");
  struct Case {
    const char* file;
    std::size_t poses;
    const char* format;
  };
  for (const Case& c :
       {Case{"tum_fr2_desk/fr2_desk_groundtruth.txt", 20957, "tum"},
        Case{"tum_fr2_desk/fr2_desk_ORB.txt", 2893, "tum"},
        Case{"tum_fr2_desk/fr2_desk_ORB_kf_mono.txt", 157, "tum"},
        Case{"kitti_00/KITTI_00_gt.txt", 4541, "kitti"},
        Case{"kitti_00/KITTI_00_ORB.txt", 4541, "kitti"},
        Case{"euroc_v101_orbslam2_stereo/KeyFrameTrajectory_TUM_Format.txt", 74, "tum"},
        Case{"euroc_v101_orbslam2_stereo/FrameTrajectory_TUM_Format.txt", 1116, "tum"},
        // The file has 2,872 lines: one comment line and 2,871 poses.
        Case{"euroc_v101_orbslam2_stereo/V101_leftcam_gt_tum.txt", 2871, "tum"}}) {
    const io::TrajectoryData d = io::read_trajectory(test::data_file(c.file));
    EXPECT_EQ(d.trajectory.size(), c.poses) << c.file;
    EXPECT_EQ(d.report.format, c.format) << c.file;
  }
  io::TrajectoryReadOptions o;
  o.kitti_times = test::data_file("kitti_00/KITTI_00_gt_times.txt");
  const io::TrajectoryData k = io::read_trajectory(test::data_file("kitti_00/KITTI_00_gt.txt"), o);
  ASSERT_TRUE(k.trajectory.has_stamps());
  EXPECT_NEAR(k.trajectory.stamps[1], 0.1037359, 1e-12);
}

TEST(TrajectoryIo, CommaSeparatedTumIsNotTakenForEuroc) {
  const io::TrajectoryData d = io::parse_trajectory("1.5,1,2,3,0,0,0,1\n2.5,1,2,4,0,0,0,1\n",
                                                    "c.csv", io::TrajectoryFormat::Auto);
  EXPECT_EQ(d.report.format, "tum");
  EXPECT_DOUBLE_EQ(d.trajectory.stamps[1], 2.5);
  EXPECT_NEAR(d.trajectory.orientations[0].w(), 1.0, 1e-12);
}

// `info FILE` tells a trajectory from a cloud by content: every examined row one format with a
// valid rotation.
TEST(TrajectoryIo, LooksLikeTrajectoryByContent) {
  using slampost::io::looks_like_trajectory;
  EXPECT_TRUE(looks_like_trajectory(
      "# t x y z qx qy qz qw\n1.0 0 0 0 0 0 0 1\n1.1 0.1 0 0 0 0 0.7071068 0.7071068\n"));
  EXPECT_TRUE(looks_like_trajectory("1 0 0 0 0 1 0 0 0 0 1 0\n0 -1 0 1 1 0 0 2 0 0 1 3\n"));
  EXPECT_TRUE(
      looks_like_trajectory("#timestamp,px,py,pz,qw,qx,qy,qz\n1403636579758555392,1,2,3,1,0,0,"
                            "0\n1403636579763555584,1,2,3,0,1,0,0\n"));
  // An 8-column cloud (x y z + attributes), a 3-column cloud, one pose, mixed formats.
  EXPECT_FALSE(looks_like_trajectory("0.1 0.2 0.3 4 5 6 7 8\n0.2 0.3 0.4 1 2 3 4 5\n"));
  EXPECT_FALSE(looks_like_trajectory("1 2 3\n4 5 6\n"));
  EXPECT_FALSE(looks_like_trajectory("1.0 0 0 0 0 0 0 1\n"));
  EXPECT_FALSE(looks_like_trajectory("1.0 0 0 0 0 0 0 1\n1 0 0 0 0 1 0 0 0 0 1 0\n"));
  EXPECT_FALSE(looks_like_trajectory(""));
}
