#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <unistd.h>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

std::string error_of(const std::string& yaml) {
  try {
    pipeline::parse_config(yaml, "p.yaml");
  } catch (const ParameterError& e) {
    return e.what();
  }
  return "";
}

const sim::SimResult& lab() {
  static const sim::SimResult r = [] {
    sim::SimParams p = sim::preset("lab-flight");
    p.seed = 3;
    return sim::simulate(p);
  }();
  return r;
}

pipeline::Inputs lab_inputs() {
  pipeline::Inputs in;
  in.map = lab().map;
  in.keyframes = lab().keyframes;
  in.groundtruth = lab().groundtruth;
  TriangleMesh ref;
  ref.vertices = lab().reference;
  in.reference = ref;
  return in;
}

std::string bytes(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

int run_cli(const std::string& args, std::string* err = nullptr) {
  const std::string e = (std::filesystem::temp_directory_path() /
                         ("slampost_pipeline_stderr_" + std::to_string(::getpid())))
                            .string();
  const std::string cmd = std::string(SLAMPOST_CLI) + " " + args + " >/dev/null 2>" + e;
  const int st = std::system(cmd.c_str());
  if (err) *err = bytes(e);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace

TEST(PipelineConfig, DefaultsAreTheMeasuredChain) {
  const auto c = pipeline::default_config();
  ASSERT_EQ(c.chain.size(), 4u);
  EXPECT_EQ(c.chain[0].type, "statistical");
  EXPECT_DOUBLE_EQ(c.chain[0].number("std"), 1.8);
  EXPECT_EQ(c.chain[1].type, "visibility");
  EXPECT_EQ(c.chain[1].integer("min_rays"), 2);
  EXPECT_TRUE(c.chain[1].flag("skip_without_keyframes"));
  EXPECT_EQ(c.chain[2].type, "trajectory-clearance");
  EXPECT_TRUE(c.chain[2].flag("after_upsampling"));
  EXPECT_TRUE(c.chain[2].flag("skip_without_keyframes"));
  EXPECT_EQ(c.chain[3].integer("iterations"), 5);
  EXPECT_EQ(c.chain[3].length("search_radius"), (search::Length{10.0, true}));
  EXPECT_TRUE(c.chain[3].flag("trim_edges"));
  EXPECT_TRUE(c.chain[3].flag("free_space"));
  EXPECT_TRUE(c.chain[3].flag("skip_without_keyframes"));
  EXPECT_TRUE(c.chain[3].flag("keep_input"));
  EXPECT_EQ(c.chain[3].role(), pipeline::StageRole::Upsampler);
  EXPECT_EQ(c.chain[3].type, "voxel-grid-dilation");
  EXPECT_TRUE(c.octomap.enabled);
  EXPECT_TRUE(c.octomap.rays);
}

TEST(PipelineConfig, ParsesEverySection) {
  const auto c = pipeline::parse_config(R"(
align: {method: se3, t_max_diff: 0.02}
chain:
  - radius: {radius: 3x, min_neighbors: 5}
  - statistical: {k: 20, std: 1.0, duplicates: merge}
  - trajectory-distance: {max_distance: 8}
  - trajectory-clearance: {clearance: 0.3, after_upsampling: false}
  - sample-local-plane: {search_radius: 0.05, upsampling_radius: 1.5x, step: 0.5x}
evaluate: {tau: [0.02, 0.05], crop: none}
octomap: {resolution: 0.05, rays: false, robot_radius: 0.2, prob_hit: 0.8, prob_miss: 0.3,
          points_occupied: false, discretize: false}
outputs: {stages: true}
)",
                                        "p.yaml");
  EXPECT_EQ(c.align.method, align::Method::SE3);
  ASSERT_EQ(c.chain.size(), 5u);
  EXPECT_EQ(c.chain[0].type, "radius");
  EXPECT_TRUE(c.chain[0].length("radius").relative);
  EXPECT_EQ(c.chain[1].text("duplicates"), "merge");
  EXPECT_EQ(c.chain[2].where, "p.yaml:6");
  EXPECT_DOUBLE_EQ(c.chain[2].length("max_distance").value, 8.0);
  EXPECT_EQ(c.chain[3].type, "trajectory-clearance");
  EXPECT_DOUBLE_EQ(c.chain[3].length("clearance").value, 0.3);
  EXPECT_FALSE(c.chain[3].length("clearance").relative);
  EXPECT_FALSE(c.chain[3].flag("after_upsampling"));
  EXPECT_EQ(c.chain[4].type, "sample-local-plane");
  EXPECT_DOUBLE_EQ(c.chain[4].length("search_radius").value, 0.05);
  EXPECT_EQ(c.evaluate.taus.size(), 2u);
  EXPECT_FALSE(c.octomap.rays);
  EXPECT_FALSE(c.octomap.points_occupied);
  EXPECT_TRUE(pipeline::default_config().octomap.points_occupied);
  EXPECT_FALSE(c.octomap.discretize);
  EXPECT_TRUE(pipeline::default_config().octomap.discretize);
  EXPECT_DOUBLE_EQ(c.octomap.prob_hit, 0.8);
  EXPECT_DOUBLE_EQ(c.octomap.prob_miss, 0.3);
  EXPECT_TRUE(c.write_stages);
  EXPECT_TRUE(pipeline::parse_config("chain: []\n", "p").chain.empty());
  // The older form is refused with the chain it meant (issue 49).
  EXPECT_EQ(error_of("filters: []\nupsample: {method: off}\n"),
            "p.yaml:1:10: filters: the older form (filters: / upsample:) is no longer read: its "
            "upsample: kept the default upsampler's settings it left out, so it meant another "
            "map than a chain with the same entries. This file meant:\nchain: []\n");
}

TEST(PipelineConfig, PlannerSection) {
  const auto c = pipeline::parse_config(
      "planner: {pairs: 25, seed: 4, unknown: occupied, max_iterations: 800, min_separation: 0.4,"
      " margin: 0.5, padding: 1.25}\n",
      "p.yaml");
  EXPECT_EQ(c.planner.pairs, 25u);
  EXPECT_EQ(c.planner.seed, 4u);
  EXPECT_EQ(c.planner.unknown, planning::UnknownSpace::Occupied);
  EXPECT_EQ(c.planner.max_iterations, 800u);
  EXPECT_DOUBLE_EQ(c.planner.min_separation, 0.4);
  EXPECT_DOUBLE_EQ(c.planner.margin, 0.5);
  EXPECT_DOUBLE_EQ(c.planner.padding, 1.25);
  EXPECT_DOUBLE_EQ(pipeline::parse_config("planner: {}\n", "p").planner.padding, 0.5);
  EXPECT_FALSE(pipeline::parse_config("planner: {enabled: false}\n", "p").planner.enabled);
  std::string e = error_of("planner:\n  unknown: maybe\n");
  EXPECT_NE(e.find("p.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("occupied"), std::string::npos) << e;
  e = error_of("planner: {max_iterations: 0}\n");
  EXPECT_NE(e.find("planner.max_iterations"), std::string::npos) << e;
  e = error_of("planner: {min_separation: 1.5}\n");
  EXPECT_NE(e.find("planner.min_separation"), std::string::npos) << e;
  e = error_of("planner: {padding: -0.5}\n");
  EXPECT_NE(e.find("planner.padding"), std::string::npos) << e;
  e = error_of("planner: {timeout: 3}\n");
  EXPECT_NE(e.find("timeout"), std::string::npos) << e;
}

TEST(PipelineConfig, ErrorsNameLineColumnAndAllowedValues) {
  std::string e = error_of("filters:\n  - statistical: {k: 50}\n  - median: {size: 3}\n");
  EXPECT_NE(e.find("p.yaml:3:5"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown filter 'median'"), std::string::npos) << e;
  EXPECT_NE(e.find("statistical, radius"), std::string::npos) << e;
  e = error_of("upsample:\n  method: mls\n");
  EXPECT_NE(e.find("p.yaml:2:11"), std::string::npos) << e;
  EXPECT_NE(e.find("voxel-grid-dilation"), std::string::npos) << e;
  e = error_of("filters:\n  - statistical: {k: many}\n");
  EXPECT_NE(e.find("p.yaml:2:22"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
  e = error_of("filters:\n  - radius: {radius: -3x}\n");
  EXPECT_NE(e.find("p.yaml:2:"), std::string::npos) << e;
  e = error_of("octomap: {resolution: 0.05, colour: red}\n");
  EXPECT_NE(e.find("unknown key 'colour'"), std::string::npos) << e;
  e = error_of("octomap: {points_occupied: 3}\n");
  EXPECT_NE(e.find("octomap.points_occupied"), std::string::npos) << e;
  e = error_of("octomap: {discretize: maybe}\n");
  EXPECT_NE(e.find("octomap.discretize"), std::string::npos) << e;
  e = error_of("octomap: {prob_hit: 0.3}\n");
  EXPECT_NE(e.find("octomap.prob_hit"), std::string::npos) << e;
  e = error_of("outlier_removal: {}\n");
  EXPECT_NE(e.find("p.yaml:1:1"), std::string::npos) << e;
  e = error_of("filters: [statistical: {k: 5}\n");
  EXPECT_NE(e.find("YAML syntax error"), std::string::npos) << e;
  e = error_of("filters:\n  - statistical: {k: 0}\n");
  EXPECT_NE(e.find("outside"), std::string::npos) << e;
  // Found by fuzz_config: a robot that is a scalar beside the older octomap.robot_radius.
  e = error_of("robot: x1\noctomap:\n  robot_radius: 3x\n");
  EXPECT_EQ(e, "p.yaml:1:8: robot: expected a mapping of key: value");
}

TEST(Pipeline, SimulatedMapEndToEnd) {
  const pipeline::Inputs in = lab_inputs();
  pipeline::Config cfg = pipeline::default_config();
  cfg.evaluate.taus = {0.02, 0.05};
  const auto r = pipeline::run(in, cfg);
  ASSERT_TRUE(r.alignment);
  EXPECT_LT(r.alignment->ape.rmse, 0.05);
  ASSERT_TRUE(r.raw.eval && r.final.eval);
  // Upsampling densifies; the deviation improves; the false obstacles on the path do not grow.
  EXPECT_GT(r.final.points, 5 * r.raw.points);
  EXPECT_LT(r.final.eval->deviation_pct, r.raw.eval->deviation_pct);
  EXPECT_GT(r.final.eval->per_tau[0].fscore, r.raw.eval->per_tau[0].fscore);
  EXPECT_LE(r.final.planning.blocked_positions, r.raw.planning.blocked_positions);
  EXPECT_GT(r.final.planning.iou, r.raw.planning.iou);
  ASSERT_TRUE(r.octomap);
  EXPECT_GT(r.final.octomap.free_leaves, 0u);
  EXPECT_GT(r.labelled_outliers, 0u);
  // Removed points carry their stage.
  ASSERT_NE(r.removed.find_attribute("removed_by_stage"), nullptr);
  EXPECT_EQ(r.removed.size() + r.stages[3].output_points, in.map.size());
  // The clearance tube around the flown path (the ground truth, which the map is aligned to) is
  // empty in the final map.
  ASSERT_EQ(r.stages[3].name, "trajectory-clearance");
  ASSERT_EQ(r.stages[5].name, "trajectory-clearance-after-upsampling");
  const double clearance = r.stages[3].parameters.at(0).second;
  EXPECT_GT(clearance, 0.0);
  ASSERT_TRUE(in.groundtruth);
  const Trajectory& kf = *in.groundtruth;
  for (const auto& q : r.map.positions) {
    double best = 1e300;
    for (std::size_t s = 0; s + 1 < kf.size(); ++s) {
      const Eigen::Vector3d a = kf.positions[s], ab = kf.positions[s + 1] - a;
      const double u = std::clamp((q.cast<double>() - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
      best = std::min(best, (q.cast<double>() - (a + u * ab)).norm());
    }
    ASSERT_GE(best, clearance);
  }
  // The filters take outliers, not surface: labelled outliers are at least 3 times as common
  // among the removed points as in the map. The visibility filter removes some that the
  // statistical filter kept. (The default chain trades outlier recall for completeness:
  // docs/PIPELINE.md, "Choosing the default chain".)
  std::size_t removed = 0;
  for (const auto& s : r.stages) removed += s.removed_labelled_outliers;
  EXPECT_GT(removed * in.map.size(), 3 * r.removed.size() * r.labelled_outliers)
      << removed << " of " << r.removed.size() << " removed, " << r.labelled_outliers << " of "
      << in.map.size();
  ASSERT_EQ(r.stages[2].name, "visibility");
  EXPECT_GT(r.stages[2].removed_labelled_outliers, 0u);
  const auto j = pipeline::summary_json(r, cfg);
  EXPECT_EQ(j["stages"].size(), r.stages.size());
  EXPECT_TRUE(j["final"].contains("planning"));
  EXPECT_TRUE(j.contains("labelled_outliers"));
  // The stage table's "removed" is what left: points in - points out for every stage that does
  // not add points (the report's table; the after-upsampling clearance included).
  for (const auto& st : j["stages"]) {
    const auto in_pts = st["input_points"].get<std::size_t>();
    const auto out_pts = st["output_points"].get<std::size_t>();
    if (out_pts <= in_pts) {
      EXPECT_EQ(st["removed"].get<std::size_t>(), in_pts - out_pts) << st;
    }
  }
}

TEST(Pipeline, ClearanceStageIsSkippedAndReportedWithoutKeyframes) {
  pipeline::Inputs in;
  in.map = lab_inputs().map;
  pipeline::Config cfg = pipeline::default_config();
  pipeline::remove_stages(cfg, pipeline::StageRole::Upsampler);
  cfg.octomap.enabled = false;
  const auto r = pipeline::run(in, cfg);
  ASSERT_EQ(r.stages.size(), 4u);
  EXPECT_EQ(r.stages[2].name, "trajectory-clearance");
  EXPECT_EQ(r.stages[2].removed, 0u);
  ASSERT_EQ(r.stages[2].parameters.size(), 1u);
  EXPECT_EQ(r.stages[2].parameters[0].first, "skipped_no_keyframes");
  // Said, not only in the stage's parameters (issue 51): both skipped filters warn.
  const auto said = [&](const std::string& part) {
    return std::any_of(r.warnings.begin(), r.warnings.end(),
                       [&](const std::string& w) { return w.find(part) != std::string::npos; });
  };
  EXPECT_TRUE(said("stage 'visibility' skipped: no keyframe trajectory")) << r.warnings.size();
  EXPECT_TRUE(said("stage 'trajectory-clearance' skipped")) << r.warnings.size();
  // The default upsampler's free space says so too.
  cfg = pipeline::default_config();
  cfg.octomap.enabled = false;
  const auto u = pipeline::run(in, cfg);
  EXPECT_TRUE(std::any_of(u.warnings.begin(), u.warnings.end(), [](const std::string& w) {
    return w.find("free_space skipped: no keyframe trajectory") != std::string::npos;
  }));
  cfg = pipeline::default_config();
  pipeline::remove_stages(cfg, pipeline::StageRole::Upsampler);
  cfg.octomap.enabled = false;
  // Asked for explicitly (skip_without_keyframes off), a missing trajectory is an error.
  cfg.chain[2].set("skip_without_keyframes", false);
  EXPECT_THROW(pipeline::run(in, cfg), ParameterError);
}

namespace {

/// The pipeline with the default chain and a metric robot on `in`.
pipeline::Result run_with_robot(const pipeline::Inputs& in, const pipeline::RobotStage& robot) {
  pipeline::Config cfg = pipeline::default_config();
  cfg.robot = robot;
  return pipeline::run(in, cfg);
}

pipeline::RobotStage metric_robot(RobotType type, double radius, double height = 0,
                                  double camera_height = 0) {
  pipeline::RobotStage r;
  r.type = type;
  r.radius = {radius, false};
  r.height = {height, false};
  r.camera_height = {camera_height, false};
  return r;
}

}  // namespace

TEST(Pipeline, MetricRobotLeavesNoFalseObstacleOnTheFlownPath) {
  // The default chain's clearance is the robot's body (padded for the planner) along the flown
  // path, measured on the octree's cells: no occupied cell touches the robot at any
  // ground-truth position, on every preset (aerial robots indoors, ground robots in the corridor
  // and the street) and on the real EuRoC map.
  struct Case {
    const char* preset;
    pipeline::RobotStage robot;
  };
  const std::vector<Case> all = {{"lab-flight", metric_robot(RobotType::Aerial, 0.25)},
                                 {"tum-indoor-10m", metric_robot(RobotType::Ground, 0.3, 1.0, 1.5)},
                                 {"fr2-desk", metric_robot(RobotType::Aerial, 0.15)},
                                 {"malaga-10m", metric_robot(RobotType::Ground, 0.9, 1.8, 1.6)}};
#if defined(SLAMPOST_TEST_ASAN)
  // About 10x slower under ASan (464 s for all of them): one aerial and one ground preset there,
  // and no EuRoC. The Release suite runs everything.
  const std::vector<Case> cases(all.begin(), all.begin() + 2);
  constexpr bool kWithEuroc = false;
#else
  const std::vector<Case>& cases = all;
  constexpr bool kWithEuroc = true;
#endif
  for (const Case& c : cases) {
    sim::SimParams p = sim::preset(c.preset);
    p.seed = 2;
    const sim::SimResult s = sim::simulate(p);
    pipeline::Inputs in;
    in.map = s.map;
    in.keyframes = s.keyframes;
    in.groundtruth = s.groundtruth;
    in.reference = TriangleMesh{};
    in.reference->vertices = s.reference;
    const pipeline::Result r = run_with_robot(in, c.robot);
    EXPECT_GT(r.raw.planning.blocked_positions, 0u) << c.preset << ": nothing to clear";
    EXPECT_EQ(r.final.planning.blocked_positions, 0u) << c.preset;
    // The planner's check (OMPL): the processed map finds at least as many plans, and no more of
    // them touch the truth.
    ASSERT_TRUE(r.raw.plans && r.final.plans) << c.preset;
    EXPECT_EQ(r.final.plans->plans.size(), 10u) << c.preset;
    EXPECT_GE(r.final.plans->found, r.raw.plans->found) << c.preset;
    EXPECT_EQ(r.final.plans->found, 10u) << c.preset;
    EXPECT_GE(r.raw.plans->colliding, 0) << c.preset;
    EXPECT_LE(r.final.plans->colliding, r.raw.plans->colliding) << c.preset;
    EXPECT_EQ(r.final.planning.positions, s.groundtruth.size()) << c.preset;
    // The planner's body is padded by half a cell, and the clearance cleared that body.
    std::map<std::string, std::map<std::string, double>> stage;
    for (const auto& st : r.stages)
      for (const auto& [k, v] : st.parameters) stage[st.name][k] = v;
    auto& planner = stage["planner"];
    auto& octree = stage["evaluate+octomap"];
    auto& clearance = stage["trajectory-clearance"];
    ASSERT_GT(octree["resolution"], 0) << c.preset;
    EXPECT_NEAR(planner["padding"], 0.5 * octree["resolution"], 1e-12) << c.preset;
    EXPECT_NEAR(clearance["clearance"], c.robot.radius.value + planner["padding"], 1e-12)
        << c.preset;
    EXPECT_DOUBLE_EQ(clearance["cell_size"], octree["resolution"]) << c.preset;
    if (c.robot.type == RobotType::Ground) {
      ASSERT_TRUE(r.grid) << c.preset;
      EXPECT_GT(r.grid->free, 0u) << c.preset;
      EXPECT_GT(r.grid->occupied, 0u) << c.preset;
    }
  }
  if (!kWithEuroc) return;
  const auto dir = test::data_dir() / "euroc_v101_orbslam2_stereo";
  if (!std::filesystem::exists(dir / "MapPoints.txt"))
    GTEST_SKIP() << "shared data " << dir << " not found (set SLAMPOST_DATA)";
  pipeline::Inputs in;
  in.map = io::read_cloud(dir / "MapPoints.txt").cloud;
  in.keyframes = io::read_trajectory(dir / "KeyFrameTrajectory_TUM_Format.txt").trajectory;
  in.groundtruth = io::read_trajectory(dir / "V101_leftcam_gt_tum.txt").trajectory;
  const pipeline::Result r = run_with_robot(in, metric_robot(RobotType::Aerial, 0.3));
  EXPECT_GT(r.raw.planning.blocked_positions, 100u);
  EXPECT_EQ(r.final.planning.blocked_positions, 0u);
}

TEST(Pipeline, ARobotOfRadiusZeroStillGetsThePlannersCheck) {
  pipeline::Config cfg = pipeline::default_config();
  cfg.robot.radius = {0.0, false};
  const pipeline::Result r = pipeline::run(lab_inputs(), cfg);
  ASSERT_TRUE(r.raw.plans && r.final.plans);
  EXPECT_GE(r.final.plans->colliding, 0);
  EXPECT_EQ(r.final.plans->plans.size(), 10u);
}

TEST(Pipeline, AChainThatRemovesEveryPointStillScoresTheRawMap) {
  // The raw map's octree and figures need no final point: the resolution comes from the raw
  // map's spacing.
  pipeline::Config cfg = pipeline::parse_config(
      "chain:\n  - radius: {radius: 1x, min_neighbors: 100000}\n", "all.yaml");
  const pipeline::Result r = pipeline::run(lab_inputs(), cfg);
  EXPECT_EQ(r.final.points, 0u);
  EXPECT_EQ(r.raw.points, lab().map.size());
  EXPECT_EQ(r.raw.planning.positions, lab().groundtruth.size());
  EXPECT_GT(r.raw.octomap.leaves, 0u);
  EXPECT_GT(r.raw.planning.occupied_cells, 0u);
  EXPECT_FALSE(r.octomap);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("removed"), std::string::npos) << r.warnings.front();
}

TEST(Pipeline, SameResultForAnyThreadCountAndRun) {
  const pipeline::Inputs in = lab_inputs();
  pipeline::Config cfg = pipeline::default_config();
  const auto a = pipeline::run(in, cfg, Parallel{1});
  const auto b = pipeline::run(in, cfg, Parallel{2});
  EXPECT_EQ(a.map.positions, b.map.positions);
  EXPECT_EQ(a.octomap->serialize_bt(), b.octomap->serialize_bt());
  EXPECT_EQ(a.octomap->serialize_ot(), b.octomap->serialize_ot());
  // The planner's plans too (paths.json less the timings).
  ASSERT_TRUE(a.final.plans && b.final.plans);
  EXPECT_GT(a.final.plans->found, 0u);
  auto plans = [](const pipeline::Result& r) {
    auto j = pipeline::paths_json(r);
    for (const char* m : {"raw", "final"})
      for (auto& p : j[m]["plans"]) p.erase("seconds");
    return j.dump();
  };
  EXPECT_EQ(plans(a), plans(b));
  EXPECT_EQ(plans(a), plans(pipeline::run(in, cfg, Parallel{2})));
}

TEST(Pipeline, CliProcessTakesTumKeyframesInNanosecondsWithKittiGroundTruthAndTimes) {
  // The usual KITTI case: ground truth as 3x4 poses with a times file (seconds from 0), the
  // keyframes as TUM lines whose stamps count nanoseconds from 0.
  const auto dir = test::temp_dir();
  sim::write_sim_outputs(dir / "sim", lab());
  const Trajectory& gt = lab().groundtruth;
  const double t0 = gt.stamps.front();
  std::string times;
  for (const double t : gt.stamps) times += std::to_string(t - t0) + "\n";
  io::write_file_atomic(dir / "times.txt", times);
  io::write_trajectory(dir / "gt.txt", gt, io::TrajectoryFormat::Kitti);
  Trajectory kf_ns;
  const Trajectory& kf = lab().keyframes;
  for (std::size_t i = 0; i < kf.size(); ++i)
    kf_ns.push_back(std::round((kf.stamps[i] - t0) * 1e9), kf.positions[i], kf.orientations[i]);
  io::write_trajectory(dir / "kf.txt", kf_ns, io::TrajectoryFormat::Tum);
  const std::string cmd = "process --map " + (dir / "sim" / "map.ply").string() + " --keyframes " +
                          (dir / "kf.txt").string() + " --gt " + (dir / "gt.txt").string() +
                          " --gt-format kitti --gt-times " + (dir / "times.txt").string() +
                          " --no-upsample --no-octomap -q --out ";
  ASSERT_EQ(run_cli(cmd + (dir / "out").string()), 0);
  const auto j = nlohmann::json::parse(bytes(dir / "out" / "summary.json"));
  EXPECT_EQ(j["alignment"]["pairs"].get<std::size_t>(), kf.size());
  EXPECT_LT(j["alignment"]["ape_rmse"].get<double>(), 0.05);
  EXPECT_NE(j["warnings"].dump().find("nanoseconds"), std::string::npos) << j["warnings"];
  // Without the times file the KITTI poses have no stamps: the error says what it saw.
  std::string err;
  EXPECT_EQ(run_cli("process --map " + (dir / "sim" / "map.ply").string() + " --keyframes " +
                        (dir / "kf.txt").string() + " --gt " + (dir / "gt.txt").string() +
                        " --gt-format kitti -q --out " + (dir / "out2").string(),
                    &err),
            1);
  EXPECT_NE(err.find("index association"), std::string::npos) << err;
}

TEST(Pipeline, CliProcessWritesEverythingAndRerunsIdentically) {
  const auto dir = test::temp_dir();
  const auto simdir = dir / "sim";
  sim::write_sim_outputs(simdir, lab());
  const std::string common = "process --map " + (simdir / "map.ply").string() + " --keyframes " +
                             (simdir / "keyframes.txt").string() + " --gt " +
                             (simdir / "groundtruth_trajectory.txt").string() + " --reference " +
                             (simdir / "reference.ply").string() + " -q --out ";
  ASSERT_EQ(run_cli(common + (dir / "a").string()), 0);
  ASSERT_EQ(run_cli(common + (dir / "b").string() + " --threads 1"), 0);
  for (const char* f : {"map.ply", "removed.ply", "map.bt", "map.ot"}) {
    ASSERT_TRUE(std::filesystem::exists(dir / "a" / f)) << f;
    EXPECT_EQ(bytes(dir / "a" / f), bytes(dir / "b" / f)) << f;
  }
  const auto j = nlohmann::json::parse(bytes(dir / "a" / "summary.json"));
  for (const char* k : {"stages", "raw", "final", "alignment", "seconds_total"})
    EXPECT_TRUE(j.contains(k)) << k;
  // The planner's check: its figures in the summary, its plans in paths.json (the same plans
  // with one thread or two).
  const auto& plans = j["final"]["planning"]["plans"];
  EXPECT_EQ(plans["pairs"].get<std::size_t>(), 10u);
  EXPECT_TRUE(plans.contains("colliding_with_truth"));
  auto paths = [&](const char* run) {
    auto p = nlohmann::json::parse(bytes(dir / run / "paths.json"));
    for (const char* m : {"raw", "final"})
      for (auto& x : p[m]["plans"]) x.erase("seconds");
    return p;
  };
  const auto pa = paths("a");
  EXPECT_EQ(pa, paths("b"));
  ASSERT_EQ(pa["final"]["plans"].size(), 10u);
  EXPECT_EQ(j["outputs"]["paths"].get<std::string>(), (dir / "a" / "paths.json").string());
  std::size_t found = 0;
  for (const auto& x : pa["final"]["plans"]) {
    if (!x["found"].get<bool>()) continue;
    ++found;
    EXPECT_GE(x["waypoints"].size(), 2u);
    EXPECT_TRUE(x.contains("collides_with_truth"));
  }
  EXPECT_EQ(found, plans["found"].get<std::size_t>());
  // liboctomap reads the .bt back with the leaf counts of the summary.
  const auto back = octo::OccupancyMap::read_bt(dir / "a" / "map.bt");
  EXPECT_EQ(back.stats().leaves, j["final"]["octomap"]["leaves"].get<std::size_t>());
  // A bad config is a usage error naming the line, before any output is written.
  io::write_file_atomic(dir / "bad.yaml",
                        std::string("filters:\n  - statistical: {k: 50}\n  - median: {}\n"));
  std::string err;
  EXPECT_EQ(
      run_cli(common + (dir / "c").string() + " --config " + (dir / "bad.yaml").string(), &err), 2);
  EXPECT_NE(err.find("bad.yaml:3:5"), std::string::npos) << err;
  EXPECT_FALSE(std::filesystem::exists(dir / "c"));
  // Never over an input.
  EXPECT_EQ(run_cli("process --map " + (simdir / "map.ply").string() + " --out " + simdir.string() +
                    " -q --no-octomap"),
            2);
}
