// The stage engine (pipeline/stage.hpp): the registry, checked values, lengths, and run_stage
// against the filter and MLS functions called directly (the oracle).
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <set>
#include <string>

#include "slampost/core/error.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/filters/visibility.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/sim/shapes.hpp"
#include "slampost/upsample/mls.hpp"
#include "slampost/upsample/surface.hpp"
#include "test_util.hpp"

using namespace slampost;
using slampost::test::error_of;
using namespace slampost::pipeline;

namespace {

PointCloud planes(std::size_t n = 6000) {
  return test::noisy_planes(n, 0.002, 0.05, 9);
}

}  // namespace

TEST(Stage, RegistryHasEveryStageWithValidDefaults) {
  std::set<std::string> names;
  for (const StageType& t : stage_types()) {
    EXPECT_TRUE(names.insert(t.name).second) << t.name;
    EXPECT_FALSE(t.summary.empty()) << t.name;
    const Stage s = make_stage(t.name);
    EXPECT_NO_THROW(validate(s)) << t.name;  // every default is a valid value
    for (const ParamSpec& p : t.params) EXPECT_FALSE(p.help.empty()) << t.name << "." << p.name;
  }
  for (const char* n : {"statistical", "radius", "trajectory-distance", "observations",
                        "viewing-distance", "trajectory-clearance", "mls-smoothing",
                        "sample-local-plane", "random-uniform-density", "voxel-grid-dilation"})
    EXPECT_TRUE(names.count(n)) << n;
  const std::string e = error_of([] { stage_type("median"); });
  EXPECT_NE(e.find("unknown stage 'median'"), std::string::npos) << e;
  EXPECT_NE(e.find("voxel-grid-dilation"), std::string::npos) << e;
}

TEST(Stage, SetChecksTypeRangeAndChoicesAndNamesWhere) {
  Stage s = make_stage("radius", "p.yaml:4");
  EXPECT_THROW(s.set("radius", search::Length{0.0, false}), ParameterError);  // > 0
  EXPECT_THROW(s.set("radius", 3.0), ParameterError);                         // not a length
  EXPECT_THROW(s.set("min_neighbors", 2.5), ParameterError);                  // not an integer
  EXPECT_THROW(s.set("min_neighbors", -1.0), ParameterError);
  EXPECT_THROW(s.set("duplicates", std::string("drop")), ParameterError);
  EXPECT_THROW(s.set("k", 5.0), ParameterError);  // a parameter radius does not have
  const std::string e = error_of([&] { s.set("min_neighbors", -1.0); });
  EXPECT_EQ(e.rfind("p.yaml:4: radius.min_neighbors: ", 0), 0u) << e;
  s.set("min_neighbors", 7.0);
  EXPECT_EQ(s.integer("min_neighbors"), 7);
  // validate() catches what was written around set().
  s.values[0] = search::Length{std::nan(""), false};
  EXPECT_THROW(validate(s), ParameterError);
  Stage u = make_stage("voxel-grid-dilation");
  EXPECT_THROW(u.set("margin", std::string("wide")), ParameterError);
  EXPECT_NO_THROW(u.set("margin", std::string("2x")));
  EXPECT_NO_THROW(u.set("margin", std::string("off")));
}

TEST(Stage, FiltersEqualTheFilterFunctions) {
  const PointCloud c = planes();
  const Parallel par{2};
  Stage st = make_stage("statistical");
  st.set("k", 20.0);
  st.set("std", 1.5);
  const StageResult a = run_stage(st, c, {nullptr, par});
  filters::StatisticalParams sp;
  sp.k = 20;
  sp.std_mul = 1.5;
  const auto oa = filters::statistical_outlier_removal(c, sp);
  EXPECT_EQ(a.filter.kept, oa.kept);
  EXPECT_EQ(a.filter.removed, oa.removed);
  EXPECT_EQ(a.median_spacing, 0.0);  // no relative length
  ASSERT_EQ(a.statistics.size(), 3u);
  EXPECT_EQ(a.statistics[2].second, oa.threshold);

  Stage rd = make_stage("radius");
  rd.set("radius", search::Length{4.0, true});
  rd.set("min_neighbors", 3.0);
  const StageResult b = run_stage(rd, c, {nullptr, par});
  const double sp_median = search::compute_spacing(c, par).median;
  EXPECT_EQ(b.median_spacing, sp_median);
  filters::RadiusParams rp;
  rp.radius = 4.0 * sp_median;
  rp.min_neighbors = 3;
  EXPECT_EQ(b.filter.kept, filters::radius_outlier_removal(c, rp).kept);
  EXPECT_EQ(b.parameters[0].second, rp.radius);
}

TEST(Stage, UpsamplerEqualsMlsAndKeyframesAreRequired) {
  const PointCloud c = planes(3000);
  const Parallel par{1};
  Stage v = make_stage("voxel-grid-dilation");
  v.set("search_radius", search::Length{3.0, true});
  v.set("iterations", 1.0);
  const StageResult r = run_stage(v, c, {nullptr, par});
  EXPECT_EQ(r.name, "upsample:voxel-grid-dilation");
  const double m = search::compute_spacing(c, par).median;
  upsample::MlsParams p;
  p.method = upsample::Method::VoxelGridDilation;
  p.search_radius = 3 * m;
  p.voxel_size = m;
  p.dilation_iterations = 1;
  p.max_output_points = 20'000'000;
  const auto o = upsample::mls(c, p);
  EXPECT_EQ(r.mls.cloud.positions, o.cloud.positions);

  // Keyframes: required, or skipped when asked.
  Stage tc = make_stage("trajectory-clearance", "here");
  const std::string e = error_of([&] { run_stage(tc, c, {nullptr, par}); });
  EXPECT_NE(e.find("here: trajectory-clearance needs the keyframe trajectory"), std::string::npos)
      << e;
  tc.set("skip_without_keyframes", true);
  const StageResult s = run_stage(tc, c, {nullptr, par});
  EXPECT_TRUE(s.skipped);
  EXPECT_EQ(s.filter.kept.size(), c.size());
}

TEST(Stage, RelativeLengthOverCoincidentPointsIsAnInputError) {
  PointCloud c;
  c.positions.assign(100, Eigen::Vector3f(1, 2, 3));
  Stage rd = make_stage("radius");
  const std::string e = error_of([&] { run_stage(rd, c, {nullptr, Parallel{1}}); });
  EXPECT_NE(e.find("radius.radius: the median spacing of the input is 0"), std::string::npos) << e;
  rd.set("radius", search::Length{0.5, false});
  EXPECT_EQ(run_stage(rd, c, {nullptr, Parallel{1}}).filter.kept.size(), 100u);
}

TEST(StageConfig, TheOlderFormIsRefusedWithTheChainItMeant) {
  const Config a = parse_config(R"(
chain:
  - statistical: {k: 30, std: 2}
  - radius: {radius: 5x, min_neighbors: 1}
  - sample-local-plane: {search_radius: 4x, step: 0.25x, smooth_radius: 4x, min_neighbors: 5,
                         trim_edges: true, edge_offset: 0.4, free_space: true,
                         free_space_tolerance: 1.5x,
                         skip_without_keyframes: true, keep_input: true, refine_radius: 6x,
                         refine_iterations: 2, max_distance: 3x}
)",
                                "a.yaml");
  // The older form's upsampler kept what it did not set of the default chain's (its smoothing,
  // fit size, edge trim, free space, keep_input, refine and max_distance): another stage than the
  // chain entry with the same spelling. It is refused; the message is the chain it meant, which
  // parses back to the chain above.
  const std::string e = error_of([] {
    parse_config(R"(
filters:
  - statistical: {k: 30, std: 2}
  - radius: {radius: 5x, min_neighbors: 1}
upsample: {method: sample-local-plane, search_radius: 4x, step: 0.25x, voxel_size: 3x}
)",
                 "b.yaml");
  });
  const std::string meant = "This file meant:\n";
  ASSERT_NE(e.find("b.yaml:3:3: filters: the older form"), std::string::npos) << e;
  ASSERT_NE(e.find(meant), std::string::npos) << e;
  const Config b = parse_config(e.substr(e.find(meant) + meant.size()), "b.yaml");
  ASSERT_EQ(a.chain.size(), 3u);
  ASSERT_EQ(b.chain.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(a.chain[i].type, b.chain[i].type);
    EXPECT_EQ(a.chain[i].values, b.chain[i].values) << i;
  }
  EXPECT_EQ(stage_yaml(a.chain[1]), "radius: {radius: 5x, min_neighbors: 1}");
  EXPECT_EQ(stage_yaml(make_stage("radius")), "radius");
  // An upsample: section alone is refused too, at its line.
  EXPECT_NE(error_of([] {
              parse_config("upsample: {method: none}\n", "c.yaml");
            }).find("c.yaml:1:11: upsample: the older form"),
            std::string::npos);
  // A bare name is the stage with its defaults; an empty chain has no stages.
  EXPECT_EQ(parse_config("chain: [radius]\n", "c").chain[0].values, make_stage("radius").values);
  EXPECT_TRUE(parse_config("chain: []\n", "c").chain.empty());
}

TEST(StageConfig, ErrorsNameLineColumn) {
  auto err = [](const char* yaml) { return error_of([&] { parse_config(yaml, "p.yaml"); }); };
  std::string e = err("chain:\n  - radius: {radius: 3x}\n  - median: {}\n");
  EXPECT_NE(e.find("p.yaml:3:5: unknown stage 'median'"), std::string::npos) << e;
  e = err("chain:\n  - radius: {min_neighbors: -1}\n");
  EXPECT_NE(e.find("p.yaml:2:29: chain.radius.min_neighbors: -1 is outside [0, 1e+06]"),
            std::string::npos)
      << e;
  e = err("chain:\n  - voxel-grid-dilation: {step: 1x}\n");
  EXPECT_NE(e.find("chain.voxel-grid-dilation: unknown key 'step'"), std::string::npos) << e;
  e = err("chain: [radius]\nfilters: []\n");
  EXPECT_NE(e.find("p.yaml:2:"), std::string::npos) << e;
  EXPECT_NE(e.find("give one form"), std::string::npos) << e;
}

TEST(StageConfig, EditsAndValidation) {
  Config c = default_config();
  c.chain[3].set("search_radius", search::Length{5.0, true});
  replace_upsampler(c, "random-uniform-density");
  ASSERT_EQ(c.chain.back().type, "random-uniform-density");
  EXPECT_EQ(c.chain.back().length("search_radius"), (search::Length{5.0, true}));  // kept
  EXPECT_EQ(c.chain.back().integer("density"), 100);                               // default
  remove_stages(c, StageRole::Filter);
  ASSERT_EQ(c.chain.size(), 1u);
  replace_upsampler(c, "off");
  EXPECT_TRUE(c.chain.empty());
  Config d = default_config();
  EXPECT_NO_THROW(validate(d));
  d.evaluate.taus = {-1};
  EXPECT_THROW(validate(d), ParameterError);
  d = default_config();
  d.octomap.resolution = {0.0, false};
  EXPECT_THROW(validate(d), ParameterError);
  // The default chain's names, as run() reports them.
  Inputs in;
  in.keyframes.positions.push_back(Eigen::Vector3d::Zero());
  in.keyframes.orientations.push_back(Eigen::Quaterniond::Identity());
  in.map.positions.push_back(Eigen::Vector3f::Zero());  // an empty map gets no planner check
  const auto names = stage_names(in, default_config());
  const std::vector<std::string> want{"statistical",
                                      "visibility",
                                      "trajectory-clearance",
                                      "upsample:voxel-grid-dilation",
                                      "trajectory-clearance-after-upsampling",
                                      "evaluate+octomap",
                                      "planner"};
  EXPECT_EQ(names, want);
  // No planner check without the octree, or with no pairs.
  Config off = default_config();
  off.planner.pairs = 0;
  EXPECT_EQ(stage_names(in, off).back(), "evaluate+octomap");
  off = default_config();
  off.octomap.enabled = false;
  EXPECT_EQ(stage_names(in, off).back(), "evaluate+octomap");
  Inputs empty = in;
  empty.map = {};
  EXPECT_EQ(stage_names(empty, default_config()).back(), "evaluate+octomap");
}

// Results serialise themselves: the JSON of a stage result carries its counts, resolved
// parameters and statistics, and an upsampler's MLS figures (upsample::to_json), the same
// numbers as the structs.
TEST(Stage, ResultsSerialiseThemselves) {
  const PointCloud c = planes(3000);
  const Parallel par{1};
  Stage s = make_stage("statistical");
  s.set("k", 20.0);
  const StageResult f = run_stage(s, c, {nullptr, par});
  const nlohmann::ordered_json jf = f;
  EXPECT_EQ(jf["name"], "statistical");
  EXPECT_EQ(jf["role"], "filter");
  EXPECT_EQ(jf["kept"].get<std::size_t>(), f.filter.kept.size());
  EXPECT_EQ(jf["removed"].get<std::size_t>(), f.filter.removed.size());
  EXPECT_EQ(jf["kept"].get<std::size_t>() + jf["removed"].get<std::size_t>(), c.size());
  EXPECT_EQ(jf["parameters"]["k"].get<double>(), 20.0);
  EXPECT_EQ(jf["statistics"]["threshold"].get<double>(), f.statistics.back().second);
  EXPECT_FALSE(jf.contains("mls"));

  Stage v = make_stage("voxel-grid-dilation");
  v.set("search_radius", search::Length{3.0, true});
  v.set("iterations", 1.0);
  const StageResult u = run_stage(v, c, {nullptr, par});
  const nlohmann::ordered_json ju = u;
  EXPECT_EQ(ju["role"], "upsampler");
  EXPECT_EQ(ju["output_points"].get<std::size_t>(), u.mls.cloud.size());
  EXPECT_EQ(ju["median_spacing"].get<double>(), u.median_spacing);
  EXPECT_GT(u.median_spacing, 0.0);
  const auto& m = ju["mls"];
  EXPECT_EQ(m["input_points"].get<std::size_t>(), c.size());
  EXPECT_EQ(m["fits"]["fitted"].get<std::size_t>(), u.mls.fitted);
  EXPECT_EQ(m["guard_rails"]["voxels"].get<std::size_t>(), u.mls.voxels);
  EXPECT_EQ(m["guard_rails"]["iterations_done"].get<int>(), 1);
  EXPECT_EQ(m["guard_rails"]["bounds_margin"].get<double>(), u.mls.bounds_margin);
  EXPECT_EQ(m["seconds"]["total"].get<double>(), u.mls.seconds.total);
  // Round trip through text: the numbers are exact.
  EXPECT_EQ(nlohmann::ordered_json::parse(ju.dump()), ju);
}

// An upsampler's free_space equals the visibility filter with the input as the rays' ends, on
// the upsampler's own output: the same kept points in the same order; a false-match cluster in
// front of a wall loses the blob the dilation grew around it, the wall keeps its own.
TEST(Stage, UpsamplerFreeSpaceDropsWhatTheRaysPassThrough) {
  PointCloud c;
  std::vector<double> kf;
  for (int i = -30; i <= 30; ++i)
    for (int j = -30; j <= 30; ++j) {  // the wall at y = 3, seen from the origin
      c.positions.emplace_back(0.02f * static_cast<float>(i), 3.0f, 0.02f * static_cast<float>(j));
      kf.push_back(0);
    }
  for (int i = 0; i < 5; ++i)  // a cluster of false matches at y = 1.5, on the rays to the wall
    for (int j = 0; j < 5; ++j) {
      c.positions.emplace_back(0.01f * static_cast<float>(i), 1.5f, 0.01f * static_cast<float>(j));
      kf.push_back(1);
    }
  c.add_attribute("first_keyframe", ScalarType::Int32).values = kf;
  Trajectory cams;
  cams.push_back(0.0, Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity());
  cams.push_back(1.0, Eigen::Vector3d(0.1, 0, 0), Eigen::Quaterniond::Identity());
  const Parallel par{2};
  Stage v = make_stage("voxel-grid-dilation", "here");
  v.set("search_radius", search::Length{3.0, true});
  v.set("iterations", 2.0);
  const StageResult plain = run_stage(v, c, {&cams, par});
  v.set("free_space", true);
  const StageResult carved = run_stage(v, c, {&cams, par});
  // The oracle: the filter called directly on the plain output.
  const double m = search::compute_spacing(c, par).median;
  filters::VisibilityParams vp;
  vp.ray_ends = &c;
  vp.tolerance = 0.5 * m;
  vp.margin = 4 * m;
  vp.min_rays = 1;
  vp.support_radius = 3 * m;
  vp.support_neighbors = 4;
  const auto f = filters::visibility_filter(plain.mls.cloud, cams, vp);
  ASSERT_GT(f.removed.size(), 0u);
  EXPECT_EQ(carved.mls.cloud.positions, plain.mls.cloud.select(f.kept).positions);
  std::size_t near_cluster = 0, near_wall_plain = 0, near_wall_carved = 0;
  for (const auto& q : plain.mls.cloud.positions) near_wall_plain += q.y() > 2.9f;
  for (const auto& q : carved.mls.cloud.positions) {
    near_wall_carved += q.y() > 2.9f;
    near_cluster += q.y() < 2.0f;
  }
  EXPECT_LE(near_cluster, 10u);  // at most the cluster's far face (within the margin)
  EXPECT_EQ(near_wall_carved, near_wall_plain);
  // Without keyframes it is an error naming the stage.
  const std::string e = error_of([&] { run_stage(v, c, {nullptr, par}); });
  EXPECT_NE(e.find("here: voxel-grid-dilation with free_space needs the keyframe"),
            std::string::npos)
      << e;
}

// The surface stage equals upsample::surface with its lengths resolved against the input's
// spacing and the normals toward each point's first_keyframe.
TEST(Stage, SurfaceEqualsTheSurfaceFunction) {
  if (!upsample::surface_available()) GTEST_SKIP() << "built without Open3D";
  PointCloud c = planes(3000);
  std::vector<double> kf(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) kf[i] = static_cast<double>(i % 2);
  c.add_attribute("first_keyframe", ScalarType::Int32).values = kf;
  Trajectory cams;
  cams.push_back(0.0, Eigen::Vector3d(0.5, 0.5, 3), Eigen::Quaterniond::Identity());
  cams.push_back(1.0, Eigen::Vector3d(3, 0.5, 0.5), Eigen::Quaterniond::Identity());
  const Parallel par{2};
  Stage s = make_stage("surface");
  s.set("depth", 7.0);
  const StageResult r = run_stage(s, c, {&cams, par});
  EXPECT_EQ(r.name, "upsample:surface");
  const double m = search::compute_spacing(c, par).median;
  std::vector<Eigen::Vector3d> views(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) views[i] = cams.positions[i % 2];
  upsample::SurfaceParams p;
  p.depth = 7;
  p.max_distance = 2 * m;
  p.spacing = 0.5 * m;
  p.viewpoints = views;
  p.parallel = par;
  const upsample::SurfaceResult o = upsample::surface(c, p);
  ASSERT_GT(o.cloud.size(), c.size());
  EXPECT_EQ(r.mls.cloud.positions, o.cloud.positions);
}

TEST(Stage, SmoothRadiusMovesTheInputOntoItsFitsFirst) {
  // The oracle: the input smoothed by the library's MLS (method none, unfitted points kept where
  // they are), then the same stage without smoothing; absolute lengths, so that both stages
  // resolve the same radii.
  PointCloud c = planes(3000);
  const Parallel par{2};
  const double m = search::compute_spacing(c, par).median;
  Stage v = make_stage("voxel-grid-dilation");
  v.set("search_radius", search::Length{6 * m, false});
  v.set("voxel_size", search::Length{m, false});
  v.set("iterations", 1.0);
  v.set("trim_edges", true);
  v.set("edge_radius", search::Length{8 * m, false});
  v.set("keep_input", true);
  Stage smoothed = v;
  smoothed.set("smooth_radius", search::Length{4 * m, false});
  const StageResult r = run_stage(smoothed, c, {nullptr, par});
  upsample::MlsParams p;
  p.method = upsample::Method::None;
  p.search_radius = 4 * m;
  p.parallel = par;
  const auto sm = upsample::mls(c, p);
  PointCloud expect_in = c;
  for (std::size_t k = 0; k < sm.source.size(); ++k)
    expect_in.positions[sm.source[k]] = sm.cloud.positions[k];
  const StageResult o = run_stage(v, expect_in, {nullptr, par});
  EXPECT_EQ(r.mls.cloud.positions, o.mls.cloud.positions);
  EXPECT_EQ(r.mls.source, o.mls.source);
  EXPECT_GT(sm.source.size(), c.size() / 2);
  bool reported = false;
  for (const auto& [k, val] : r.statistics)
    if (k == "smoothed") reported = val == static_cast<double>(sm.source.size());
  EXPECT_TRUE(reported);
  // The kept input is the smoothed input, in its order: the last c.size() outputs.
  ASSERT_GE(r.mls.cloud.size(), c.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    ASSERT_EQ(r.mls.cloud.positions[r.mls.cloud.size() - c.size() + i], expect_in.positions[i]);
  // Off (0) is the stage as before.
  Stage off = v;
  off.set("smooth_radius", search::Length{0.0, true});
  EXPECT_EQ(run_stage(off, c, {nullptr, par}).mls.cloud.positions,
            run_stage(v, c, {nullptr, par}).mls.cloud.positions);
}
