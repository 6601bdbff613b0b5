// The study's projective deviation where it is used: camera files, `process`, the sweep's rows
// and objective, and `slampost eval` (the metric itself: test_projective.cpp).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <fstream>
#include <nlohmann/json.hpp>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/sim/simulator.hpp"
#include "slampost/sweep/sweep.hpp"
#include "sweep_util.hpp"
#include "test_util.hpp"

using namespace slampost;
using namespace slampost::pipeline;

namespace {

std::string camera_error(const std::string& text) {
  try {
    parse_camera(text, "c.yaml");
  } catch (const InputError& e) {  // a camera file is input (exit 1), issue 48
    return e.what();
  }
  return "";
}

// 20 s of fr2-desk, simulated once.
const sim::SimResult& desk() {
  static const sim::SimResult r = [] {
    sim::SimParams p = sim::preset("fr2-desk");
    p.seed = 2;
    p.duration = 20;
    return sim::simulate(p, Parallel{2});
  }();
  return r;
}

Inputs desk_inputs(bool camera) {
  Inputs in;
  in.map = desk().map;
  in.keyframes = desk().keyframes;
  in.groundtruth = desk().groundtruth;
  TriangleMesh ref;
  ref.vertices = desk().reference;
  in.reference = ref;
  if (camera) in.camera = desk().params.camera;
  return in;
}

}  // namespace

TEST(StudyDeviation, CameraFilesInEveryForm) {
  const PinholeCamera want{640, 480, 517.3, 516.5, 318.6, 255.3};
  EXPECT_EQ(parse_camera("width: 640\nheight: 480\nfx: 517.3\nfy: 516.5\ncx: 318.6\ncy: 255.3\n",
                         "a.yaml"),
            want);
  // The simulator's scenario.json keeps it under "camera".
  EXPECT_EQ(parse_camera(R"({"seed": 1, "camera": {"width": 640, "height": 480, "fx": 517.3,
                           "fy": 516.5, "cx": 318.6, "cy": 255.3}})",
                         "scenario.json"),
            want);
  // ORB-SLAM2 / ORB-SLAM3 settings files (OpenCV's YAML 1.0 directive first).
  EXPECT_EQ(parse_camera("%YAML:1.0\nCamera.type: \"PinHole\"\nCamera.fx: 517.3\nCamera.fy: "
                         "516.5\nCamera.cx: 318.6\nCamera.cy: 255.3\nCamera.k1: 0.26\n"
                         "Camera.width: 640\nCamera.height: 480\n",
                         "TUM1.yaml"),
            want);
  EXPECT_EQ(parse_camera("%YAML:1.0\nCamera1.fx: 517.3\nCamera1.fy: 516.5\nCamera1.cx: 318.6\n"
                         "Camera1.cy: 255.3\nCamera.width: 640\nCamera.height: 480\n",
                         "TUM3.yaml"),
            want);
  const std::string missing = camera_error("width: 640\nheight: 480\nfx: 1\nfy: 1\ncx: 1\n");
  EXPECT_NE(missing.find("c.yaml:1:1"), std::string::npos) << missing;
  EXPECT_NE(missing.find("missing 'cy'"), std::string::npos) << missing;
  const std::string half = camera_error("width: 640.5\nheight: 480\nfx: 1\nfy: 1\ncx: 1\ncy: 1\n");
  EXPECT_NE(half.find("c.yaml:1:8"), std::string::npos) << half;
  EXPECT_NE(half.find("whole number"), std::string::npos) << half;
  EXPECT_NE(camera_error("width: 640\nheight: 480\nfx: -1\nfy: 1\ncx: 1\ncy: 1\n").find("c.yaml:3"),
            std::string::npos);
  EXPECT_NE(camera_error("[1, 2]").find("expected a mapping"), std::string::npos);
}

TEST(StudyDeviation, ProcessReportsItForTheRawAndFinalMaps) {
  Config cfg = default_config();
  cfg.octomap.enabled = false;
  const Result r = run(desk_inputs(true), cfg, Parallel{2});
  ASSERT_TRUE(r.raw.projective && r.final.projective && r.raw.eval && r.final.eval);
  for (const MapFigures* f : {&r.raw, &r.final}) {
    const metrics::ProjectiveResult& p = *f->projective;
    EXPECT_EQ(p.keyframes, r.keyframes.size());
    EXPECT_EQ(p.map_points, f->points);
    EXPECT_GT(p.correspondences, p.matched_map_points);  // points are seen by several keyframes
    EXPECT_GT(p.matched_share, 0.5);
    EXPECT_LE(p.matched_share, 1.0);
    // The denominator is the nearest-neighbour deviation's.
    EXPECT_EQ(p.reference_diagonal, f->eval->reference_diagonal);
    EXPECT_NEAR(p.deviation_pct[3], 100 * p.mean_abs[3] / p.reference_diagonal, 1e-12);
    EXPECT_LE(p.median_abs[3], p.mean_abs[3]);  // a long tail: edges and outliers in front
  }
  // The same as the metric called directly on the outputs (the aligned keyframes, the reference).
  const auto pref = projective_reference(*desk_inputs(true).reference, r.keyframes,
                                         desk().params.camera, cfg.evaluate, Parallel{1});
  const auto direct = metrics::evaluate_projective(r.map, pref, r.final.eval->reference_diagonal);
  EXPECT_EQ(direct.correspondences, r.final.projective->correspondences);
  EXPECT_EQ(direct.deviation_pct, r.final.projective->deviation_pct);
  const auto j = summary_json(r, cfg);
  ASSERT_TRUE(j["final"].contains("study_deviation"));
  EXPECT_EQ(j["final"]["study_deviation"]["correspondences"].get<std::size_t>(),
            r.final.projective->correspondences);

  // No camera: nothing (auto); projective: true then refuses; false: nothing.
  cfg.chain.resize(1);  // the statistical filter: quicker
  const Result none = run(desk_inputs(false), cfg, Parallel{2});
  EXPECT_FALSE(none.final.projective);
  EXPECT_FALSE(summary_json(none, cfg)["final"].contains("study_deviation"));
  cfg.evaluate.projective = ProjectiveMode::On;
  EXPECT_THROW(run(desk_inputs(false), cfg, Parallel{2}), ParameterError);
  cfg.evaluate.projective = ProjectiveMode::Off;
  EXPECT_FALSE(run(desk_inputs(true), cfg, Parallel{2}).final.projective);
  EXPECT_THROW(parse_config("evaluate: {projective: maybe}\n", "p.yaml"), ParameterError);
  EXPECT_THROW(parse_config("evaluate: {depth_tolerance: -1}\n", "p.yaml"), ParameterError);
}

TEST(StudyDeviation, SweepRowsEqualProcessAndTheObjectiveUsesThem) {
  const auto dir = test::temp_dir();
  sim::write_sim_outputs(dir, desk());
  const std::string d = dir.string() + "/";
  const std::string datasets = "datasets: [{map: " + d + "map.ply, keyframes: " + d +
                               "keyframes.txt, gt: " + d +
                               "groundtruth_trajectory.txt, reference: " + d +
                               "reference.ply, camera: " + d + "scenario.json}]\n";
  const std::string chain = "chain:\n  - one-of: [none, {statistical: {k: 20, std: [0.5, 2.0]}}]\n";
  const SweepConfig cfg =
      parse_sweep_config(datasets + chain + "objective: study-deviation\n", "s.yaml");
  const SweepPlan plan = make_plan(cfg);
  SweepCounts counts;
  const std::vector<Row> rows = test::run_all(plan, 2, &counts);
  ASSERT_EQ(rows.size(), 3u);
  Inputs in = test::read_sim_inputs(dir);
  in.camera = read_camera(dir / "scenario.json");
  Config pc = default_config();
  pc.octomap.enabled = false;
  pc.evaluate = cfg.evaluate;
  pc.chain.clear();
  std::size_t best = 0;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    ASSERT_TRUE(rows[i].study) << i;
    if (i > 0) {
      Stage st = make_stage("statistical");
      st.set("k", 20.0);
      st.set("std", i == 1 ? 0.5 : 2.0);
      pc.chain = {st};
    }
    const Result r = run(in, pc, Parallel{2});
    ASSERT_TRUE(r.final.projective);
    EXPECT_EQ(rows[i].points, r.final.points) << i;
    EXPECT_EQ(rows[i].study_deviation_pct[0], r.final.projective->deviation_pct[3]) << i;
    EXPECT_EQ(rows[i].study_deviation_pct[1], r.final.projective->deviation_pct[0]) << i;
    EXPECT_EQ(rows[i].study_matched_share, r.final.projective->matched_share) << i;
    if (rows[i].study_deviation_pct[0] < rows[best].study_deviation_pct[0]) best = i;
  }
  const SweepSummary s = summarize(rows, plan, counts);
  ASSERT_FALSE(s.best.empty());
  EXPECT_EQ(s.best.back().method, "best combination");
  EXPECT_DOUBLE_EQ(s.best.back().study_deviation_pct, rows[best].study_deviation_pct[0]);
  EXPECT_NE(summary_markdown(s).find("study deviation %"), std::string::npos);
  const std::string csv = rows_csv(rows, cfg);
  EXPECT_NE(csv.substr(0, csv.find('\n')).find(",seconds_eval,study_deviation_pct,"),
            std::string::npos);
  // A row survives the log's round trip with its figures; a log line without them still reads.
  const Row back = row_from_json(row_to_json(rows[1]));
  EXPECT_TRUE(back.study);
  EXPECT_EQ(back.study_deviation_pct, rows[1].study_deviation_pct);

  // projective: false keeps the older fingerprint and leaves the columns out.
  const SweepConfig off =
      parse_sweep_config(datasets + chain + "evaluate: {projective: false}\n", "s.yaml");
  const SweepConfig on = parse_sweep_config(datasets + chain, "s.yaml");
  EXPECT_EQ(config_fingerprint(off).find("projective"), std::string::npos);
  EXPECT_NE(config_fingerprint(on).find("projective"), std::string::npos);
  Row plain = rows[0];
  plain.study = false;
  EXPECT_EQ(rows_csv({plain}, off).find("study"), std::string::npos);
  EXPECT_FALSE(row_from_json(row_to_json(plain)).study);
  // The objective needs the figures.
  EXPECT_THROW(parse_sweep_config(
                   datasets + chain + "evaluate: {projective: false}\nobjective: study-deviation\n",
                   "s.yaml"),
               ParameterError);
  const SweepConfig no_camera = parse_sweep_config(
      "datasets: [{map: " + d + "map.ply, keyframes: " + d + "keyframes.txt, reference: " + d +
          "reference.ply}]\n" + chain + "objective: study-deviation\n",
      "s.yaml");
  EXPECT_THROW(prepare_dataset(make_plan(no_camera), 0), ParameterError);
}

TEST(StudyDeviation, EvalCommandPrintsBothMetrics) {
  // A plane x = 0 seen from (-10, 0, 0) along +x; the map is the plane 0.01 behind it.
  const auto dir = test::temp_dir();
  PointCloud ref, map;
  for (int a = -400; a <= 400; ++a)
    for (int b = -300; b <= 300; b += 2) {
      ref.positions.emplace_back(0.0f, a / 64.0f, b / 64.0f);
      if (a % 9 == 0 && b % 18 == 0 && std::abs(a) <= 288 && std::abs(b) <= 216)
        map.positions.emplace_back(0.01f, a / 64.0f, b / 64.0f);
    }
  io::write_cloud(dir / "ref.ply", ref);
  io::write_cloud(dir / "map.ply", map);
  io::write_trajectory(dir / "kf.txt", test::looking_along_x(), io::TrajectoryFormat::Tum);
  io::write_file_atomic(dir / "cam.yaml",
                        "width: 640\nheight: 480\nfx: 640\nfy: 640\ncx: 320\n"
                        "cy: 240\n");
  const std::string base = "eval " + (dir / "map.ply").string() + " --reference " +
                           (dir / "ref.ply").string() + " --keyframes " + (dir / "kf.txt").string();
  std::string out;
  ASSERT_EQ(
      test::run_cli_merged(base + " --camera " + (dir / "cam.yaml").string() + " --json", &out), 0)
      << out;
  const auto j = nlohmann::json::parse(out.substr(out.find('{')));
  ASSERT_TRUE(j.contains("study_deviation"));
  const auto& s = j["study_deviation"];
  EXPECT_EQ(s["correspondences"].get<std::size_t>(), map.size());
  EXPECT_NEAR(s["mean_abs"][0].get<double>(), 0.01, 1e-6);
  EXPECT_NEAR(s["mean_abs"][1].get<double>(), 0.0, 0.008);  // within half a pixel's footprint
  EXPECT_GT(j["accuracy_mean"].get<double>(), 0.0);
  ASSERT_EQ(test::run_cli_merged(base + " --camera " + (dir / "cam.yaml").string(), &out), 0);
  EXPECT_NE(out.find("study's deviation"), std::string::npos) << out;
  EXPECT_NE(test::run_cli_merged(base, &out), 0);
  EXPECT_NE(out.find("both --keyframes and --camera"), std::string::npos) << out;
}
