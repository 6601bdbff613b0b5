// Parameter sweeps: the shared-computation primitives against the filters (the oracle), the
// configuration parser, the runner against pipeline::run, the resumable log.
#include <gtest/gtest.h>

#include <fstream>
#include <set>

#include "slampost/core/error.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/sim/shapes.hpp"
#include "slampost/sim/simulator.hpp"
#include "slampost/sweep/sweep.hpp"
#include "slampost/upsample/surface.hpp"
#include "sweep_util.hpp"
#include "test_util.hpp"

using namespace slampost;
using namespace slampost::pipeline;

namespace {

/// A room corner with noise and 8 % uniform outliers, plus exact duplicates and points on an
/// integer lattice (exact distance ties at the radii tested).
PointCloud cloud_with_outliers(std::size_t n, std::uint64_t seed) {
  const PointCloud c = test::noisy_planes(n, 0.004, 0.08, seed);
  PointCloud out;
  out.positions = c.positions;
  for (std::size_t i = 0; i < 40; ++i) out.positions.push_back(out.positions[i * 7]);  // duplicates
  for (int x = 0; x < 6; ++x)
    for (int y = 0; y < 6; ++y)
      out.positions.emplace_back(2.0f + 0.0625f * static_cast<float>(x),
                                 2.0f + 0.0625f * static_cast<float>(y), 2.0f);
  return out;
}

/// The message parse_sweep_config gives for `yaml` read as s.yaml, or "no error".
std::string msg(const std::string& yaml) {
  try {
    parse_sweep_config(yaml, "s.yaml");
  } catch (const ParameterError& e) {
    return std::string(e.what());
  }
  return std::string("no error");
}

}  // namespace

TEST(SweepPrimitives, StatisticalEqualsFilterForEveryH) {
  const PointCloud c = cloud_with_outliers(4000, 3);
  for (int k : {1, 4, 16, 40}) {
    StatisticalSweepParams sp;
    sp.k = k;
    sp.parallel.threads = 2;
    const StatisticalSweep s = statistical_sweep(c, sp);
    for (double h : {-1.0, -0.3, 0.0, 0.25, 0.5, 1.0, 1.8, 2.5, 4.0, 10.0}) {
      filters::StatisticalParams p;
      p.k = k;
      p.std_mul = h;
      p.parallel.threads = 1;
      const auto ref = filters::statistical_outlier_removal(c, p);
      EXPECT_EQ(s.kept(h), ref.kept) << "k " << k << " h " << h;
      EXPECT_EQ(s.threshold(h), ref.threshold);
    }
  }
  // Thread count does not change the shared pass.
  StatisticalSweepParams a, b;
  a.k = b.k = 10;
  a.parallel.threads = 1;
  b.parallel.threads = 2;
  EXPECT_EQ(statistical_sweep(c, a).mean_distances, statistical_sweep(c, b).mean_distances);
}

TEST(SweepPrimitives, RadiusEqualsFilterForEveryRadiusAndB) {
  const PointCloud c = cloud_with_outliers(4000, 5);
  // 0.0625 and its multiples are exact lattice distances: ties at the radius are inclusive.
  const std::vector<double> radii = {0.01, 0.02, 0.0625, 0.0884, 0.125, 0.2};
  RadiusSweepParams rp;
  rp.max_radius = 0.2;
  rp.max_neighbors = 12;
  rp.parallel.threads = 2;
  const RadiusSweep s = radius_sweep(c, rp);
  std::size_t differing = 0;
  std::vector<std::uint32_t> prev;
  for (double r : radii)
    for (int b = 0; b <= 12; ++b) {
      filters::RadiusParams p;
      p.radius = r;
      p.min_neighbors = b;
      p.parallel.threads = 1;
      const auto ref = filters::radius_outlier_removal(c, p);
      const auto got = s.kept(r, b);
      EXPECT_EQ(got, ref.kept) << "r " << r << " b " << b;
      differing += got != prev;
      prev = got;
      for (std::size_t i = 0; i < c.size(); i += 97)
        EXPECT_EQ(std::min<std::size_t>(s.neighbors(i, r), static_cast<std::size_t>(b)),
                  ref.neighbor_counts[i])
            << i;
    }
  EXPECT_GT(differing, 40u);  // the grid really exercises different sets
  EXPECT_THROW(s.kept(0.3, 2), ParameterError);
  EXPECT_THROW(s.kept(0.1, 13), ParameterError);
  RadiusSweepParams one = rp;
  one.parallel.threads = 1;
  const RadiusSweep s1 = radius_sweep(c, one);
  EXPECT_EQ(s1.sq_dists, s.sq_dists);
  EXPECT_EQ(s1.offsets, s.offsets);
}

TEST(SweepPrimitives, IndexSetHashSeparatesSets) {
  EXPECT_EQ(index_set_hash({1, 2, 3}), index_set_hash({1, 2, 3}));
  EXPECT_NE(index_set_hash({1, 2, 3}), index_set_hash({1, 2, 4}));
  EXPECT_NE(index_set_hash({}), index_set_hash({0}));
}

TEST(SweepConfig, ExpandsGridsAndRanges) {
  const SweepConfig c = parse_sweep_config(R"(
datasets:
  - preset: fr2-desk
    segments: {from: 0, to: 2, step: 1}
filters:
  statistical: {k: [10, 50], std: {from: 0.5, to: 2.0, step: 0.5}}
  radius: {radius: [3x, 6x], min_neighbors: [1, 2, 3]}
upsample:
  sample-local-plane: {search_radius: 4x, upsampling_radius: [1x, 1.5x], step: 0.5x}
  random-uniform-density: {density: [10, 20, 40]}
  voxel-grid-dilation: {voxel_size: {from: 1x, to: 2x, step: 0.5x}, iterations: [1, 3]}
evaluate: {tau: [0.02, 0.05]}
objective: deviation
)",
                                           "t.yaml");
  ASSERT_EQ(c.datasets.size(), 1u);
  EXPECT_EQ(c.datasets[0].segments, (std::vector<std::uint64_t>{0, 1, 2}));
  ASSERT_EQ(c.chain.size(), 2u);
  EXPECT_EQ(c.chain[0].choices.size(), 1u + 2 * 4 + 2 * 3);
  EXPECT_EQ(c.chain[1].choices.size(), 1u + 2 + 3 + 3 * 2);
  EXPECT_FALSE(c.chain[0].choices[0].stage);  // none first
  EXPECT_EQ(c.chain[0].choices[4].label(), "k=10;h=2");
  EXPECT_EQ(c.chain[0].choices[9].label(), "r=3x;b=1");
  EXPECT_EQ(c.chain[1].choices[1].label(), "R=4x;u_r=1x;u_sz=0.5x");
  EXPECT_EQ(c.chain[1].choices[3].label(), "R=8x;d=10");
  EXPECT_EQ(c.chain[1].choices.back().label(), "R=8x;s_vs=2x;d_i=3");
  EXPECT_EQ(c.chain[0].column + "," + c.chain[0].params_column + "," + c.chain[1].column + "," +
                c.chain[1].params_column,
            "filter,filter_params,upsampler,upsample_params");
  EXPECT_EQ(c.objective, Objective::Deviation);
  const SweepPlan p = make_plan(c);
  EXPECT_EQ(p.combinations(), 3u * 15 * 12);
  EXPECT_EQ(p.id(0), "fr2-desk/seed1/seg0|none(-)|none(-)");
  const std::size_t last = p.combinations() - 1;
  EXPECT_EQ(p.dataset_of(last), 2u);
  EXPECT_EQ(p.choice_of(last, 0), 14u);
  EXPECT_EQ(p.choice_of(last, 1), 11u);
  EXPECT_EQ(config_fingerprint(c), config_fingerprint(parse_sweep_config(
                                       R"(
datasets: [{preset: fr2-desk, segments: [0, 1, 2]}]
filters:
  statistical: {k: [10, 50], std: [0.5, 1.0, 1.5, 2.0]}
  radius: {radius: [3x, 6x], min_neighbors: {from: 1, to: 3, step: 1}}
upsample:
  sample-local-plane: {search_radius: 4x, upsampling_radius: [1x, 1.5x], step: 0.5x}
  random-uniform-density: {density: [10, 20, 40]}
  voxel-grid-dilation: {voxel_size: [1x, 1.5x, 2x], iterations: [1, 3]}
evaluate: {tau: [0.02, 0.05]}
)",
                                       "u.yaml")));
}

TEST(SweepConfig, ErrorsNameFileLineColumnAndAllowedValues) {
  EXPECT_EQ(msg("datasets:\n  - preset: fr2\n"),
            "s.yaml:2:13: datasets.preset: 'fr2' is not one of: fr2-desk, tum-indoor-10m, "
            "malaga-10m, lab-flight, scan-office, scan-table, scan-milk, scan-bunny");
  EXPECT_EQ(msg("datasets: [{preset: fr2-desk}]\nfilters:\n  median: {k: 3}\n"),
            "s.yaml:3:3: filters: unknown key 'median' (allowed: statistical, radius)");
  EXPECT_EQ(msg("datasets: [{preset: fr2-desk}]\nupsample:\n  mls: {}\n"),
            "s.yaml:3:3: upsample: unknown key 'mls' (allowed: sample-local-plane, "
            "random-uniform-density, voxel-grid-dilation, max_points)");
  EXPECT_EQ(
      msg("datasets: [{preset: fr2-desk}]\nfilters:\n  statistical: {k: [5, many], std: 1}\n"),
      "s.yaml:3:24: filters.statistical.k: expected a number, got 'many'");
  EXPECT_NE(msg("datasets: [{preset: fr2-desk}]\nfilters:\n  statistical: {std: {from: 2, to: 1, "
                "step: 0.1}}\n")
                .find("s.yaml:3:36: filters.statistical.std: to must be >= from"),
            std::string::npos);
  EXPECT_EQ(msg("datasets: []\n"), "s.yaml:1:11: sweep: 'datasets' must be a non-empty list");
  EXPECT_EQ(msg("datasets: [{preset: fr2-desk}]\nobjective: speed\n"),
            "s.yaml:2:12: objective: 'speed' is not one of: fscore, deviation, chamfer, "
            "study-deviation");
  EXPECT_NE(
      msg("datasets: [{preset: fr2-desk}]\nfilters: {radius: {radius: -1, min_neighbors: 2}}\n")
          .find("s.yaml:2:"),
      std::string::npos);
  EXPECT_NE(msg("datasets: [{map: a.ply, gt: g.txt}]\n").find("'gt' needs 'keyframes'"),
            std::string::npos);
  // Found by fuzz_config: a scalar where a filter's mapping belongs.
  EXPECT_EQ(msg("datasets: [{preset: fr2-desk}]\nfilters:\n  statistical: 3}\n"),
            "s.yaml:3:16: filters.statistical: expected a mapping of key: value");
  EXPECT_EQ(msg("datasets: [{preset: fr2-desk}]\nfilters:\n  radius: [1]\n"),
            "s.yaml:3:11: filters.radius: expected a mapping of key: value");
}

TEST(SweepPlan, UnitsAreAssignedOnceAndBalanced) {
  SweepConfig c = parse_sweep_config(R"(
datasets: [{preset: fr2-desk, segments: [0, 1]}]
upsample:
  voxel-grid-dilation: {voxel_size: [1x, 2x], iterations: [1, 2, 3]}
  random-uniform-density: {density: [10, 20]}
)",
                                     "t.yaml");
  const SweepPlan p = make_plan(c);
  for (int procs : {1, 2, 3}) {
    const auto units = work_units(p, procs);
    EXPECT_EQ(units.size(), 2u * c.chain[1].choices.size());  // few datasets: per (dataset, choice)
    const auto a = assign_units(units, procs);
    ASSERT_EQ(a.size(), static_cast<std::size_t>(procs));
    std::multiset<std::size_t> all;
    std::vector<double> load;
    for (const auto& v : a) {
      double l = 0;
      for (auto u : v) all.insert(u), l += units[u].cost;
      load.push_back(l);
    }
    EXPECT_EQ(all.size(), units.size());
    EXPECT_EQ(std::set<std::size_t>(all.begin(), all.end()).size(), units.size());
    double mx = 0, tot = 0, big = 0;
    for (double l : load) mx = std::max(mx, l), tot += l;
    for (const auto& u : units) big = std::max(big, u.cost);
    EXPECT_LE(mx, tot / procs + big);  // greedy bound
    EXPECT_EQ(a, assign_units(units, procs));
  }
  c.datasets[0].segments = {0, 1, 2, 3, 4, 5, 6, 7};
  EXPECT_EQ(work_units(make_plan(c), 2).size(), 8u);  // many datasets: one unit each
}

namespace {

/// A small file dataset: a noisy room corner with outliers and a dense exact reference.
struct FileDataset {
  std::filesystem::path dir, map, ref;
  explicit FileDataset(const std::filesystem::path& d)
      : dir(d), map(d / "map.ply"), ref(d / "ref.ply") {
    io::write_cloud(map, test::noisy_planes(1500, 0.01, 0.06, 11));
    io::write_cloud(ref, test::noisy_planes(12000, 0, 0, 12));
  }
  std::string yaml(const std::string& rest) const {
    return "datasets:\n  - {map: " + map.string() + ", reference: " + ref.string() + "}\n" + rest;
  }
};

/// `process` on the dataset's files with `chain_yaml` and the sweep's evaluation, no OctoMap.
Result process_files(const FileDataset& ds, const SweepConfig& cfg, const std::string& chain_yaml) {
  Config pc = parse_config(chain_yaml, "p.yaml");
  pc.evaluate = cfg.evaluate;
  pc.octomap.enabled = false;
  Inputs in;
  in.map = io::read_cloud(ds.map).cloud;
  in.reference = io::read_mesh(ds.ref).mesh;
  return run(in, pc, Parallel{1});
}

using test::run_all;

}  // namespace

TEST(SweepRunner, RowsEqualPipelineRunAndShareWork) {
  const FileDataset ds(test::temp_dir());
  const SweepConfig cfg = parse_sweep_config(ds.yaml(R"(
filters:
  statistical: {k: [8, 20], std: [0.5, 1.0, 30, 31, 32]}
  radius: {radius: [3x, 5x], min_neighbors: [0, 2, 4]}
upsample:
  voxel-grid-dilation: {search_radius: 6x, voxel_size: 1.5x, iterations: [1]}
  random-uniform-density: {search_radius: 4x, density: [30]}
  sample-local-plane: {search_radius: 4x, upsampling_radius: 1.2x, step: 0.6x}
evaluate: {tau: [0.02, 0.05]}
)"),
                                             "t.yaml");
  const SweepPlan plan = make_plan(cfg);
  SweepCounts counts;
  const std::vector<Row> rows = run_all(plan, 2, &counts);
  ASSERT_EQ(rows.size(), plan.combinations());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(rows[i].combination, i);
    EXPECT_EQ(rows[i].id, plan.id(i));
    EXPECT_TRUE(rows[i].evaluated);
  }
  // Sharing: h 30/31/32 keep every point (the same set as no filter), b = 0 too.
  EXPECT_EQ(counts.knn_passes, 2u);
  EXPECT_EQ(counts.radius_passes, 1u);
  const std::size_t F = cfg.chain[0].choices.size();
  EXPECT_EQ(counts.filter_settings, F);
  EXPECT_LT(counts.distinct_filter_sets, F - 6);
  EXPECT_EQ(counts.upsample_runs, counts.distinct_filter_sets * 3);
  EXPECT_EQ(counts.upsample_naive, F * 3);
  EXPECT_LE(counts.evaluations, counts.distinct_filter_sets * 4);
  EXPECT_EQ(counts.evaluation_naive, plan.combinations());

  // Every row equals pipeline::run with the same single filter and upsampler.
  Inputs in;
  in.map = io::read_cloud(ds.map).cloud;
  in.reference = io::read_mesh(ds.ref).mesh;
  for (std::size_t ci : {std::size_t{0}, plan.combinations() - 1, std::size_t{4 * 4 + 1},
                         std::size_t{12 * 4 + 3}, std::size_t{15 * 4 + 2}}) {
    Config pc;
    pc.chain.clear();
    for (std::size_t slot = 0; slot < 2; ++slot)
      if (const auto& st = cfg.chain[slot].choices[plan.choice_of(ci, slot)].stage)
        pc.chain.push_back(*st);
    pc.evaluate = cfg.evaluate;
    pc.octomap.enabled = false;
    const Result r = run(in, pc, Parallel{1});
    ASSERT_TRUE(r.final.eval) << ci;
    const Row& row = rows[ci];
    EXPECT_EQ(row.points, r.final.points) << plan.id(ci);
    EXPECT_EQ(row.deviation_pct, r.final.eval->deviation_pct) << plan.id(ci);
    EXPECT_EQ(row.chamfer, r.final.eval->chamfer) << plan.id(ci);
    ASSERT_EQ(row.per_tau.size(), 2u);
    EXPECT_EQ(row.per_tau[1].fscore, r.final.eval->per_tau[1].fscore) << plan.id(ci);
  }

  // Deterministic for any thread count (timings aside).
  const std::vector<Row> one = run_all(plan, 1);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    EXPECT_EQ(one[i].points, rows[i].points);
    EXPECT_EQ(one[i].deviation_pct, rows[i].deviation_pct);
    EXPECT_EQ(one[i].per_tau[0].fscore, rows[i].per_tau[0].fscore);
  }

  // The summary: best per method and a Pareto front that no row dominates.
  const SweepSummary s = summarize(rows, plan, counts);
  ASSERT_GE(s.best.size(), 6u);
  EXPECT_EQ(s.best.front().method, "raw map");
  EXPECT_EQ(s.best.back().method, "best combination");
  double best_f = 0;
  for (const auto& r : rows) best_f = std::max(best_f, r.per_tau[0].fscore);
  EXPECT_EQ(s.best.back().fscore, best_f);
  ASSERT_FALSE(s.pareto.empty());
  for (const auto& e : s.pareto)
    for (const auto& r : rows)
      EXPECT_FALSE(r.deviation_pct<e.deviation_pct&& static_cast<double>(r.points)> e.points);
  const std::string md = summary_markdown(s);
  EXPECT_NE(md.find("| algorithm | parameters | deviation % | time s | map points |"),
            std::string::npos);
}

TEST(SweepLog, RoundTripAndResumeAfterPartialLine) {
  const auto dir = test::temp_dir();
  Row r;
  r.combination = 7;
  r.id = "d|statistical(k=5;h=1)|none(-)";
  r.dataset = "d";
  r.chain = {{"statistical", "k=5;h=1"}, {"none", "-"}};
  r.points = 123;
  r.evaluated = true;
  r.deviation_pct = 0.1 + 0.2;  // not exactly representable in short decimal
  r.per_tau = {{0.02, 1.0 / 3, 2.0 / 3, 4.0 / 9}};
  r.seconds_eval = 0.5;
  const Row back = row_from_json(row_to_json(r));
  EXPECT_EQ(back.deviation_pct, r.deviation_pct);
  EXPECT_EQ(back.per_tau[0].fscore, r.per_tau[0].fscore);
  EXPECT_EQ(row_to_json(back), row_to_json(r));
  EXPECT_THROW(row_from_json("{\"combination\": 1"), InputError);

  const auto path = dir / "rows.jsonl";
  {
    RowLog log(path, "fp", false);
    Row a = r, b = r;
    b.combination = 8;
    log.append({a, b});
  }
  EXPECT_THROW(RowLog(path, "fp", false), ParameterError);  // exists, no --resume
  EXPECT_THROW(RowLog(path, "other", true), ParameterError);
  {
    std::ofstream f(path, std::ios::app);
    f << row_to_json(r).substr(0, 40);  // a crash in the middle of a line
  }
  const auto size_before = std::filesystem::file_size(path);
  {
    RowLog log(path, "fp", true);
    EXPECT_EQ(log.existing().size(), 2u);
    EXPECT_EQ(log.dropped_partial_bytes(), 40u);
    Row c = r;
    c.combination = 9;
    log.append({c});
  }
  EXPECT_GT(std::filesystem::file_size(path), size_before - 40);
  const auto rows = read_row_log(path, "fp");
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[2].combination, 9u);
  EXPECT_EQ(final_table(rows, 10).size(), 3u);
  EXPECT_THROW(final_table(rows, 9), InputError);
}

// The sweep reads the align section with the pipeline's parser: t_offset (which the fingerprint
// hashes) is accepted, and a different offset is a different configuration.
TEST(SweepConfigParse, AlignSectionIsThePipelines) {
  const std::string base = "datasets:\n  - preset: fr2-desk\nalign: {method: se3, t_max_diff: 0.02";
  const SweepConfig a = parse_sweep_config(base + ", t_offset: 0.5}\n", "s.yaml");
  EXPECT_EQ(a.align.method, align::Method::SE3);
  EXPECT_DOUBLE_EQ(a.align.t_offset, 0.5);
  const SweepConfig b = parse_sweep_config(base + "}\n", "s.yaml");
  EXPECT_NE(config_fingerprint(a), config_fingerprint(b));
  EXPECT_THROW(parse_sweep_config(base + ", offset: 1}\n", "s.yaml"), ParameterError);
}

// A sweep over a 3-slot chain: 2 x 1 x 3 = 6 rows, and the row with std 1.8 and 3 iterations
// equals pipeline::run (what `slampost process` runs) with that chain.
TEST(SweepChain, ThreeSlotChainRowEqualsProcess) {
  const FileDataset ds(test::temp_dir());
  const SweepConfig cfg = parse_sweep_config(ds.yaml(R"(
chain:
  - statistical: {k: 50, std: [1.0, 1.8]}
  - radius: {radius: 6x, min_neighbors: 2}
  - one-of: [none, {voxel-grid-dilation: {search_radius: 8x, voxel_size: 1x, iterations: [1, 3]}}]
evaluate: {tau: [0.02, 0.05]}
)"),
                                             "c.yaml");
  ASSERT_EQ(cfg.chain.size(), 3u);
  const SweepPlan plan = make_plan(cfg);
  ASSERT_EQ(plan.combinations(), 6u);
  const std::vector<Row> rows = run_all(plan, 2);
  ASSERT_EQ(rows.size(), 6u);
  const Row& row = rows[5];  // std 1.8 (choice 1), radius (0), iterations 3 (choice 2)
  EXPECT_EQ(row.id,
            ds.map.string() +
                "|statistical(k=50;h=1.8)|radius(r=6x;b=2)|voxel-grid-dilation(R=8x;s_vs=1x;"
                "d_i=3)");
  const std::string csv = rows_csv(rows, cfg);
  EXPECT_EQ(csv.substr(0, csv.find(",input_points")),
            "combination,id,dataset,filter,filter_params,filter2,filter2_params,upsampler,"
            "upsample_params");

  const Result r = process_files(ds, cfg, R"(
chain:
  - statistical: {k: 50, std: 1.8}
  - radius: {radius: 6x, min_neighbors: 2}
  - voxel-grid-dilation: {search_radius: 8x, voxel_size: 1x, iterations: 3}
)");
  ASSERT_TRUE(r.final.eval);
  ASSERT_EQ(r.stages.size(), 4u);  // 3 stages + evaluate
  EXPECT_EQ(row.filtered_points, r.stages[1].output_points);
  EXPECT_EQ(row.points, r.final.points);
  EXPECT_EQ(row.deviation_pct, r.final.eval->deviation_pct);
  EXPECT_EQ(row.completeness_mean, r.final.eval->completeness_mean);
  EXPECT_EQ(row.chamfer, r.final.eval->chamfer);
  ASSERT_EQ(row.per_tau.size(), 2u);
  EXPECT_EQ(row.per_tau[0].fscore, r.final.eval->per_tau[0].fscore);
  EXPECT_EQ(row.per_tau[1].fscore, r.final.eval->per_tau[1].fscore);
  // The rows without dilation: the radius filter's output.
  EXPECT_EQ(rows[3].points, rows[3].filtered_points);
  EXPECT_EQ(rows[3].points, r.stages[1].output_points);
}

// The shipped default chain's stages (statistical + visibility + trajectory clearance + dilation
// with edge trim and free space) as
// a sweep on a simulated preset, with a wider tube and coarser voxels so that dilation reaches
// into it: the clearance is applied again after dilation, as in `process`.
TEST(SweepChain, ShippedDefaultChainEqualsProcessOnAPreset) {
  // A 30 s stretch of fr2-desk, written as files: the sweep reads them as a file dataset and
  // process gets the same files read back (the whole 99 s preset took 299 s under ASan).
  const auto dir = test::temp_dir();
  sim::SimParams sp = sim::preset("fr2-desk");
  sp.seed = 3;
  sp.duration = 30;
  sim::write_sim_outputs(dir, sim::simulate(sp, Parallel{2}));
  const std::string d = dir.string() + "/";
  const SweepConfig cfg = parse_sweep_config(
      "datasets: [{map: " + d + "map.ply, keyframes: " + d + "keyframes.txt, gt: " + d +
          "groundtruth_trajectory.txt, reference: " + d + "reference.ply}]\n" + R"(chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {clearance: 50x, skip_without_keyframes: true}
  - one-of: [none, {voxel-grid-dilation: {smooth_radius: 4x, search_radius: 10x, voxel_size: 3x,
                                           iterations: 5, min_neighbors: 5, trim_edges: true,
                                           edge_offset: 0.4, free_space: true,
                                           free_space_tolerance: 1.5x,
                                           skip_without_keyframes: true, keep_input: true,
                                           refine_radius: 6x, refine_iterations: 2,
                                           max_distance: 3x}},
             {voxel-grid-dilation: {smooth_radius: 4x, search_radius: 10x, voxel_size: 3x,
                                    iterations: 5, min_neighbors: 5, trim_edges: true,
                                    edge_offset: 0.4, keep_input: true, refine_radius: 6x, refine_iterations: 2,
                                    max_distance: 3x}}]
evaluate: {tau: [0.05]}
)",
      "d.yaml");
  EXPECT_EQ(cfg.chain[2].choices[0].label(), "clearance=50x;skip_without_keyframes=true");
  EXPECT_EQ(cfg.chain[3].choices[1].label(),
            "R=10x;s_vs=3x;d_i=5;min_neighbors=5;refine_radius=6x;refine_iterations=2;"
            "max_distance=3x;smooth_radius=4x;keep_input=true;trim_edges=true;edge_offset=0.4;"
            "free_space=true;free_space_tolerance=1.5x;skip_without_keyframes=true");
  const SweepPlan plan = make_plan(cfg);
  const std::vector<Row> rows = run_all(plan, 2);
  ASSERT_EQ(rows.size(), 3u);

  Inputs in = test::read_sim_inputs(dir);
  Config pc = default_config();
  pc.chain[2].set("robot", false);
  pc.chain[2].set("clearance", search::Length{50.0, true});
  pc.chain[3].set("voxel_size", search::Length{3.0, true});
  pc.evaluate = cfg.evaluate;
  pc.octomap.enabled = false;
  const Result r = run(in, pc, Parallel{2});
  ASSERT_TRUE(r.final.eval);
  std::size_t tube_points = 0, again_removed = 0;
  for (const auto& st : r.stages) {
    if (st.name == "trajectory-clearance") tube_points = st.output_points;
    if (st.name == "trajectory-clearance-after-upsampling") again_removed = st.removed;
  }
  EXPECT_GT(again_removed, 0u);  // the tube is carved again after dilation
  EXPECT_EQ(rows[0].points, tube_points);
  EXPECT_EQ(rows[1].filtered_points, tube_points);
  EXPECT_EQ(rows[1].points, r.final.points);
  EXPECT_EQ(rows[1].deviation_pct, r.final.eval->deviation_pct);
  EXPECT_EQ(rows[1].per_tau[0].fscore, r.final.eval->per_tau[0].fscore);
  // The edge trim and keep_input without free space are the stage's too, not a plain MLS run.
  pc.chain[3].set("free_space", false);
  const Result t = run(in, pc, Parallel{2});
  ASSERT_TRUE(t.final.eval);
  EXPECT_GT(t.final.points, r.final.points);  // free space removed some outputs above
  EXPECT_EQ(rows[2].points, t.final.points);
  EXPECT_EQ(rows[2].deviation_pct, t.final.eval->deviation_pct);
}

// A preset dataset with the simulator's obstacles: its own name and fingerprint, the obstacles'
// map in its rows, refused where there are none to add.
TEST(SweepConfig, PresetDatasetsTakeTheSimulatorsObstacles) {
  EXPECT_EQ(msg("datasets: [{map: a.ply, obstacles: true}]\nchain: [radius]\n"),
            "s.yaml:1:36: datasets: 'obstacles' needs 'preset'");
  EXPECT_EQ(msg("datasets: [{preset: scan-milk, obstacles: true}]\nchain: [radius]\n"),
            "s.yaml:1:43: datasets.obstacles: only the built-in scenes have them (not scan-milk)");
  EXPECT_NE(msg("datasets: [{preset: lab-flight, obstacles: 2}]\nchain: [radius]\n"), "no error");
  const std::string chain = "chain:\n  - one-of: [none, {statistical: {k: 10, std: 1.0}}]\n";
  const SweepConfig with = parse_sweep_config(
      "datasets:\n  - {preset: tum-indoor-10m, seed: 2, obstacles: true}\n" + chain, "o.yaml");
  const SweepConfig without =
      parse_sweep_config("datasets:\n  - {preset: tum-indoor-10m, seed: 2}\n" + chain, "o.yaml");
  EXPECT_NE(config_fingerprint(with), config_fingerprint(without));
  const SweepPlan plan = make_plan(with);
  ASSERT_EQ(plan.datasets.size(), 1u);
  EXPECT_EQ(plan.datasets[0].name, "tum-indoor-10m+obstacles/seed2/seg0");
  const std::vector<Row> rows = run_all(plan, 2);
  ASSERT_EQ(rows.size(), 2u);
  sim::SimParams p = sim::preset("tum-indoor-10m");
  p.seed = 2;
  p.obstacles = true;
  EXPECT_EQ(rows[0].points, sim::simulate(p, Parallel{2}).map.size());  // the raw map
}

TEST(SweepChain, ParseErrorsNameTheSlot) {
  auto msg = [](const std::string& y) {
    try {
      parse_sweep_config("datasets: [{preset: fr2-desk}]\n" + y, "s.yaml");
    } catch (const ParameterError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(
      msg("chain:\n  - median: {k: 3}\n"),
      "s.yaml:3:5: chain[1]: 'median' is not one of: statistical, radius, "
      "trajectory-distance, observations, viewing-distance, visibility, trajectory-clearance, "
      "mls-smoothing, sample-local-plane, random-uniform-density, voxel-grid-dilation, surface, "
      "mesh");
  EXPECT_EQ(msg("chain:\n  - radius: {radius: 6x, min_neighbors: [1, x]}\n"),
            "s.yaml:3:45: chain[1].radius.min_neighbors: expected a number, got 'x'");
  EXPECT_EQ(msg("chain:\n  - one-of: [none, {radius: {radius: 6x, b: 2}}]\n"),
            "s.yaml:3:42: chain[1].one-of.radius: unknown key 'b' (allowed: radius, "
            "min_neighbors, duplicates, negative)");
  EXPECT_EQ(msg("chain: []\n"),
            "s.yaml:2:8: chain: expected a non-empty list of slots (a stage or {one-of: [...]})");
  EXPECT_EQ(msg("chain:\n  - trajectory-clearance: {robot: true}\n"),
            "s.yaml:3:35: chain[1].trajectory-clearance.robot: the sweep has no robot (that is "
            "`slampost process`'s robot section): give a clearance");
  EXPECT_EQ(msg("chain: [radius]\nfilters: {}\n"),
            "s.yaml:3:10: sweep: 'filters' is the older form of 'chain': give one of them");
  EXPECT_EQ(msg("chain:\n  - statistical: {k: {from: 1, to: 3, step: 1}, duplicates: [keep, "
                "merge]}\n")
                .substr(0, 8),
            "no error");
}

// A surface slot (a stage the sweep runs through run_stage, not its shared MLS path) gives the
// row `process` gives with the same chain.
TEST(SweepChain, SurfaceSlotRowEqualsProcess) {
  if (!upsample::surface_available()) GTEST_SKIP() << "built without Open3D";
  const FileDataset ds(test::temp_dir());
  const SweepConfig cfg = parse_sweep_config(ds.yaml(R"(
chain:
  - statistical: {k: 50, std: 1.8}
  - one-of: [none, {surface: {depth: 6}}]
evaluate: {tau: [0.02, 0.05]}
)"),
                                             "c.yaml");
  const std::vector<Row> rows = run_all(make_plan(cfg), 2);
  ASSERT_EQ(rows.size(), 2u);
  const Result r = process_files(
      ds, cfg, "chain:\n  - statistical: {k: 50, std: 1.8}\n  - surface: {depth: 6}\n");
  ASSERT_TRUE(r.final.eval);
  EXPECT_GT(rows[1].points, 2 * rows[1].filtered_points);
  EXPECT_EQ(rows[1].points, r.final.points);
  EXPECT_EQ(rows[1].deviation_pct, r.final.eval->deviation_pct);
  EXPECT_EQ(rows[1].per_tau[1].fscore, r.final.eval->per_tau[1].fscore);
}

// Parameters added after the fingerprint's format (the edge trim, skip_without_keyframes on the
// visibility filter and the upsamplers) count only when set: an older log's fingerprint holds.
TEST(SweepConfig, LaterParametersLeaveOlderFingerprintsAlone) {
  auto fp = [](const std::string& up) {
    return config_fingerprint(parse_sweep_config(
        "datasets: [{preset: fr2-desk}]\nchain:\n  - visibility: {}\n  - " + up + "\n", "f.yaml"));
  };
  const std::string plain = fp("voxel-grid-dilation: {iterations: 2}");
  EXPECT_EQ(plain.find("trim_edges"), std::string::npos) << plain;
  EXPECT_EQ(plain.find("keep_input"), std::string::npos) << plain;
  EXPECT_EQ(plain.find("edge_radius"), std::string::npos) << plain;
  EXPECT_EQ(plain.find("skip_without_keyframes"), std::string::npos) << plain;
  EXPECT_NE(plain.find("iterations=2"), std::string::npos) << plain;
  const std::string trimmed = fp("voxel-grid-dilation: {iterations: 2, trim_edges: true}");
  EXPECT_NE(trimmed, plain);
  EXPECT_NE(trimmed.find("trim_edges=true"), std::string::npos) << trimmed;
  EXPECT_NE(fp("voxel-grid-dilation: {iterations: 2, edge_offset: 0.5}"), plain);
  // The clearance's skip_without_keyframes was always part of it.
  const std::string tube = config_fingerprint(parse_sweep_config(
      "datasets: [{preset: fr2-desk}]\nchain: [{trajectory-clearance: {clearance: 3x}}]\n", "t"));
  EXPECT_NE(tube.find("skip_without_keyframes=false"), std::string::npos) << tube;
}
