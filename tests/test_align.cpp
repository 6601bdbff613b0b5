#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "slampost/align/align.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/sim/shapes.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

// The table prints 6 decimals: agree to half a unit of the last digit (plus 1e-6 relative).
void expect_value(double got, double want, const std::string& what) {
  EXPECT_LE(std::abs(got - want), 5e-7 + 1e-6 * std::abs(want))
      << what << ": got " << got << ", evo " << want;
}

struct Row {
  const char* ref;
  const char* est;
  align::Method method;
  double t_max_diff;
  std::size_t pairs;
  double rmse, mean, median, std, min, max, scale;  // NaN = not in the table
};

void check(const Row& r) {
  const Trajectory ref = io::read_trajectory(test::data_file(r.ref)).trajectory;
  const Trajectory est = io::read_trajectory(test::data_file(r.est)).trajectory;
  align::AlignParams p;
  p.method = r.method;
  p.association.t_max_diff = r.t_max_diff;
  const align::AlignResult a = align::align_trajectories(ref, est, p);
  const std::string what = std::string(r.est) + " " + std::string(align::to_string(r.method));
  EXPECT_EQ(a.ape.pairs, r.pairs) << what;
  const double got[] = {a.ape.rmse, a.ape.mean, a.ape.median,     a.ape.std,
                        a.ape.min,  a.ape.max,  a.alignment.scale};
  const double want[] = {r.rmse, r.mean, r.median, r.std, r.min, r.max, r.scale};
  const char* names[] = {"rmse", "mean", "median", "std", "min", "max", "scale"};
  for (int i = 0; i < 7; ++i)
    if (!std::isnan(want[i])) expect_value(got[i], want[i], what + " " + names[i]);
}

const double NA = std::nan("");

}  // namespace

TEST(Align, ReproducesEvoReferenceTable) {
  SLAMPOST_REQUIRE_DATA("tum_fr2_desk/fr2_desk_groundtruth.txt");
  const char* gt = "tum_fr2_desk/fr2_desk_groundtruth.txt";
  const char* orb = "tum_fr2_desk/fr2_desk_ORB.txt";
  using M = align::Method;
  const Row rows[] = {
      {gt, orb, M::Sim3, 0.01, 2174, 0.006123, 0.005586, 0.005305, 0.002507, 0.000190, 0.021477,
       0.996970},
      {gt, orb, M::SE3, 0.01, 2174, 0.008119, 0.007492, 0.007415, 0.003129, 0.000350, 0.024300,
       1.0},
      {gt, orb, M::None, 0.01, 2174, 3.173994, 2.949694, 2.594642, 1.171982, 1.460344, 5.066735,
       1.0},
      {gt, orb, M::SE3, 0.02, 2225, 0.008146, NA, NA, NA, NA, NA, NA},
      {gt, "tum_fr2_desk/fr2_desk_ORB_kf_mono.txt", M::Sim3, 0.01, 118, 0.007729, 0.007104,
       0.007100, 0.003046, 0.001216, 0.015689, 2.228022},
      {"kitti_00/KITTI_00_gt.txt", "kitti_00/KITTI_00_ORB.txt", M::SE3, 0.01, 4541, 1.303450,
       1.156997, 1.065625, 0.600282, 0.069313, 3.587949, 1.0},
      {"kitti_00/KITTI_00_gt.txt", "kitti_00/KITTI_00_ORB.txt", M::Sim3, 0.01, 4541, 0.937709,
       0.872693, 0.844691, 0.343083, 0.179515, 2.693500, 1.004698},
      {"euroc_v101_orbslam2_stereo/V101_leftcam_gt_tum.txt",
       "euroc_v101_orbslam2_stereo/FrameTrajectory_TUM_Format.txt", M::SE3, 0.01, 1104, 0.073005,
       0.050872, 0.039155, 0.052362, 0.001212, 0.928834, 1.0},
      {"euroc_v101_orbslam2_stereo/V101_leftcam_gt_tum.txt",
       "euroc_v101_orbslam2_stereo/FrameTrajectory_TUM_Format.txt", M::Sim3, 0.01, 1104, 0.071895,
       0.048643, 0.038216, 0.052941, 0.002109, 0.931548, 1.006817},
      {"euroc_v101_orbslam2_stereo/V101_leftcam_gt_tum.txt",
       "euroc_v101_orbslam2_stereo/KeyFrameTrajectory_TUM_Format.txt", M::Sim3, 0.01, 73, 0.082048,
       0.061617, 0.044901, 0.054177, 0.007012, 0.270074, 1.005790},
  };
  for (const Row& r : rows) check(r);
}

TEST(Align, RecoversAKnownSimilarity) {
  // A synthetic trajectory with non-collinear motion, transformed by a known Sim(3).
  Trajectory ref, est;
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(4, -2, 1);
  const double c = 0.37;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Vector3d p(std::cos(0.2 * i), std::sin(0.3 * i), 0.05 * i);
    ref.push_back(i * 0.1, c * (R * p) + t, Eigen::Quaterniond(R));
    est.push_back(i * 0.1 + 0.003, p, Eigen::Quaterniond::Identity());
  }
  const align::AlignResult a = align::align_trajectories(ref, est, {});
  EXPECT_NEAR(a.alignment.scale, c, 1e-12);
  EXPECT_NEAR((a.alignment.rotation - R).norm(), 0, 1e-12);
  EXPECT_NEAR((a.alignment.translation - t).norm(), 0, 1e-12);
  EXPECT_LT(a.ape.rmse, 1e-12);
  // The map follows its trajectory.
  PointCloud map;
  map.positions = {{1, 2, 3}, {-1, 0, 0.5f}};
  const PointCloud m = align::apply(a.alignment, map);
  EXPECT_NEAR((m.positions[0].cast<double>() - (c * (R * Eigen::Vector3d(1, 2, 3)) + t)).norm(), 0,
              1e-5);
  // Per-axis scaling with an anisotropic scale on top.
  Trajectory ref2 = ref;
  const Eigen::Vector3d s(0.5, 2.0, 1.0);
  for (auto& p : ref2.positions) p = s.cwiseProduct(p);
  align::AlignParams pa;
  pa.method = align::Method::PerAxis;
  const auto b = align::align_trajectories(ref2, est, pa);
  EXPECT_LT(b.ape.rmse, align::align_trajectories(ref2, est, {}).ape.rmse);
  // Origin alignment puts the first pose exactly onto the first reference pose.
  pa.method = align::Method::Origin;
  const auto o = align::align_trajectories(ref, est, pa);
  EXPECT_NEAR(o.ape.errors[0], 0.0, 1e-12);
  // n_to_align: align on the first 10 pairs, APE over all.
  align::AlignParams pn;
  pn.n_to_align = 10;
  EXPECT_EQ(align::align_trajectories(ref, est, pn).ape.pairs, 50u);
  // The result serialises itself (what `slampost align --json` prints).
  const nlohmann::ordered_json j = a;
  EXPECT_EQ(j["method"], "sim3");
  EXPECT_EQ(j["association"], "timestamps");
  EXPECT_EQ(j["pairs"].get<std::size_t>(), 50u);
  EXPECT_EQ(j["rmse"].get<double>(), a.ape.rmse);
  EXPECT_EQ(j["scale"].get<double>(), a.alignment.scale);
  EXPECT_EQ(j["rotation"][1][2].get<double>(), a.alignment.rotation(1, 2));
  EXPECT_EQ(j["translation"][0].get<double>(), a.alignment.translation.x());
  EXPECT_FALSE(j.contains("axis_scale"));
  const nlohmann::ordered_json jb = b;
  EXPECT_EQ(jb["axis_scale"][1].get<double>(), b.alignment.axis_scale.y());
}

TEST(Align, BadInputIsAClearError) {
  Trajectory a, b;
  for (int i = 0; i < 10; ++i) {
    a.push_back(i, {double(i), 0, 0}, Eigen::Quaterniond::Identity());
    b.push_back(i + 100.0, {double(i), 0, 0}, Eigen::Quaterniond::Identity());
  }
  EXPECT_THROW(align::align_trajectories(a, b, {}), InputError);  // no overlapping stamps
  Trajectory c = a;
  EXPECT_THROW(align::align_trajectories(a, c, {}), InputError);  // collinear motion
  Trajectory two;
  two.push_back(0, {0, 0, 0}, Eigen::Quaterniond::Identity());
  two.push_back(1, {1, 1, 0}, Eigen::Quaterniond::Identity());
  EXPECT_THROW(align::align_trajectories(two, two, {}), InputError);  // < 3 pairs
  Trajectory k1, k2;
  k1.push_back({0, 0, 0}, Eigen::Quaterniond::Identity());
  EXPECT_THROW(align::associate(k1, k2), InputError);  // KITTI lengths differ
  EXPECT_THROW(align::method_from_string("affine"), ParameterError);
  align::AssociationParams bad;
  bad.t_max_diff = -1;
  EXPECT_THROW(align::associate(a, b, bad), ParameterError);
}

TEST(Align, AssociationMatchesEvoSemantics) {
  Trajectory ref, est;
  for (double t : {0.0, 1.0, 2.0, 3.0}) ref.push_back(t, {t, 0, 0}, Eigen::Quaterniond::Identity());
  for (double t : {0.005, 0.5, 2.995, 3.02})
    est.push_back(t, {t, 0, 0}, Eigen::Quaterniond::Identity());
  // Equal lengths: est is not longer, so the reference is the long one, offset by -t_offset.
  const align::Association a = align::associate(ref, est, {0.01, 0.0});
  EXPECT_EQ(a.est, (std::vector<std::uint32_t>{0, 2}));
  EXPECT_EQ(a.ref, (std::vector<std::uint32_t>{0, 3}));
  // The offset is added to the estimate: 3.02 - 0.02 matches 3.0 exactly.
  const align::Association b = align::associate(ref, est, {0.01, -0.02});
  EXPECT_EQ(b.est, (std::vector<std::uint32_t>{3}));
  EXPECT_EQ(b.ref, (std::vector<std::uint32_t>{3}));
}

TEST(Align, NanosecondsCountedFromZeroAreDetectedFromTheTimeRanges) {
  // A reference in seconds from 0 and an estimate of every 5th pose in nanoseconds from 0
  // (below the readers' 1e14 threshold, so read as seconds).
  Trajectory ref, est_ns, est_s;
  for (int i = 0; i < 200; ++i) {
    const double t = 0.1 * i;
    const Eigen::Vector3d p(std::cos(0.05 * i), std::sin(0.07 * i), 0.01 * i);
    ref.push_back(t, p, Eigen::Quaterniond::Identity());
    if (i % 5 == 0) {
      est_ns.push_back(t * 1e9, 2.0 * p, Eigen::Quaterniond::Identity());
      est_s.push_back(t, 2.0 * p, Eigen::Quaterniond::Identity());
    }
  }
  EXPECT_EQ(align::stamp_unit_factor(ref, est_s, {}), 1.0);
  EXPECT_EQ(align::stamp_unit_factor(ref, est_ns, {}), 1e-9);
  EXPECT_EQ(align::stamp_unit_factor(est_ns, ref, {}), 1e9);
  const align::AlignResult a = align::align_trajectories(ref, est_ns, {});
  EXPECT_EQ(a.ape.pairs, 40u);
  EXPECT_EQ(a.association.est_stamp_scale, 1e-9);
  EXPECT_NE(a.association.note.find("nanoseconds"), std::string::npos) << a.association.note;
  EXPECT_NEAR(a.alignment.scale, 0.5, 1e-9);
  // The same poses in seconds associate identically, without a note.
  const align::AlignResult b = align::align_trajectories(ref, est_s, {});
  EXPECT_EQ(b.association.est, a.association.est);
  EXPECT_EQ(b.association.ref, a.association.ref);
  EXPECT_TRUE(b.association.note.empty());
  // Another epoch is not a unit: the error names both time ranges and the options to try.
  Trajectory shifted;
  for (std::size_t i = 0; i < est_s.size(); ++i)
    shifted.push_back(est_s.stamps[i] + 1000.0, est_s.positions[i], est_s.orientations[i]);
  EXPECT_EQ(align::stamp_unit_factor(ref, shifted, {}), 1.0);
  try {
    align::align_trajectories(ref, shifted, {});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    for (const char* want : {"only 0 of 40", "0 .. 19.9 (span 19.9)", "1000 .. 1019.5 (span 19.5)",
                             "--t-offset", "--t-max-diff"})
      EXPECT_NE(m.find(want), std::string::npos) << want << " in: " << m;
  }
  // Two pairs are too few for Sim(3): the same message, with the count.
  Trajectory few;
  for (int i : {0, 1}) few.push_back(est_s.stamps[i], est_s.positions[i], est_s.orientations[i]);
  for (int i : {2, 3})
    few.push_back(est_s.stamps[i] + 1000, est_s.positions[i], est_s.orientations[i]);
  try {
    align::align_trajectories(ref, few, {});
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("only 2 of 4"), std::string::npos) << e.what();
  }
}
