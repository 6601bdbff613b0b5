// End-to-end tests of the slampost executable: exit codes, JSON on stdout, errors on stderr.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <sys/wait.h>
#include <array>
#include <cstdio>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "slampost/octomap/occupancy.hpp"
#include "test_util.hpp"

namespace {

struct CliRun {
  int code = -1;
  std::string out;
};

CliRun run(const std::string& args) {
  const std::string cmd = std::string(SLAMPOST_CLI) + " " + args + " 2>/dev/null";
  CliRun r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
  const int st = pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

nlohmann::json json_of(const CliRun& r) {
  return nlohmann::json::parse(r.out);
}

}  // namespace

TEST(Cli, HelpAndUsageErrors) {
  EXPECT_EQ(run("--help").code, 0);
  EXPECT_EQ(run("").code, 2);
  EXPECT_EQ(run("nosuchcommand").code, 2);
  EXPECT_EQ(run("info").code, 2);
  EXPECT_EQ(run("filter statistical a.ply b.ply --k notanumber").code, 2);
}

// Help says every default: the options a first user met without one (issue 51, item 9), each
// option of every command that has a value but no "default" in its help (none may be left), and
// a command's help carries its own examples, not the top-level ones.
TEST(Cli, HelpShowsDefaultsAndTheCommandsOwnExamples) {
  // The help text of `option` in `help`: its line and the indented lines after it.
  auto option_help = [](const std::string& help, const std::string& option) {
    const auto at = help.find("  " + option + " ");
    if (at == std::string::npos) return std::string();
    auto end = help.find("\n  -", at + 1);
    return help.substr(at, end == std::string::npos ? std::string::npos : end - at);
  };
  const std::vector<std::pair<std::string, std::vector<std::string>>> named = {
      {"generate", {"--points", "--shape", "--size"}},
      {"align", {"--method"}},
      {"eval", {"--crop"}},
      {"upsample", {"--method", "--order"}},
      {"simulate", {"--outlier-rate", "--gross-outlier-rate", "--features", "--scale"}}};
  for (const auto& [command, options] : named) {
    const CliRun r = run(command + " --help");
    ASSERT_EQ(r.code, 0) << command;
    for (const auto& o : options) {
      const std::string h = option_help(r.out, o);
      ASSERT_FALSE(h.empty()) << command << " " << o;
      EXPECT_NE(h.find("default"), std::string::npos) << command << " " << o << ": " << h;
      EXPECT_EQ(h.find("(default -1)"), std::string::npos) << h;  // a sentinel is no default
    }
  }
  EXPECT_NE(option_help(run("upsample --help").out, "--method").find("fewer points out"),
            std::string::npos);
  for (const char* command : {"filter", "filter radius", "grid", "mesh", "report"}) {
    const CliRun r = run(std::string(command) + " --help");
    EXPECT_EQ(r.out.find("slampost info scans/office1.pcd"), std::string::npos) << command;
    EXPECT_NE(r.out.find("Example"), std::string::npos) << command;
  }
}

TEST(Cli, GenerateInfoFilterConvert) {
  const auto dir = slampost::test::temp_dir();
  const std::string in = (dir / "s.ply").string();
  CliRun g =
      run("generate " + in + " --shape planes --points 3000 --outliers 0.05 --seed 4 --json");
  ASSERT_EQ(g.code, 0);
  EXPECT_EQ(json_of(g)["output_points"], 3150);

  CliRun i = run("info " + in + " --json");
  ASSERT_EQ(i.code, 0);
  const auto ij = json_of(i);
  EXPECT_EQ(ij["points"], 3150);
  EXPECT_EQ(ij["format"], "ply");
  EXPECT_EQ(ij["dropped_non_finite"], 0);
  EXPECT_TRUE(ij.contains("bbox"));
  EXPECT_GT(ij["spacing"]["median"].get<double>(), 0.0);

  const std::string out = (dir / "clean.pcd").string(), rem = (dir / "removed.ply").string();
  CliRun f = run("filter statistical " + in + " " + out + " --k 20 --std 1.0 --removed " + rem +
                 " --json --threads 2");
  ASSERT_EQ(f.code, 0);
  const auto fj = json_of(f);
  for (const char* key :
       {"input_points", "kept", "removed", "seconds", "statistics", "labels", "output_points"})
    EXPECT_TRUE(fj.contains(key)) << key;
  EXPECT_EQ(fj["kept"].get<int>() + fj["removed"].get<int>(), 3150);
  EXPECT_GT(fj["labels"]["recall"].get<double>(), 0.5);
  EXPECT_EQ(json_of(run("info " + out + " --json"))["points"], fj["kept"]);
  EXPECT_EQ(json_of(run("info " + rem + " --json"))["points"], fj["removed"]);

  CliRun r = run("filter radius " + in + " " + (dir / "r.ply").string() +
                 " --radius 3x --min-neighbors 2 --json");
  ASSERT_EQ(r.code, 0);
  EXPECT_GT(json_of(r)["parameters"]["median_spacing"].get<double>(), 0.0);

  CliRun c = run("convert " + out + " " + (dir / "c.xyz").string() + " --json");
  ASSERT_EQ(c.code, 0);
  EXPECT_EQ(json_of(c)["output_points"], fj["kept"]);
}

TEST(Cli, InfoDescribesOctreesFromTheirFirstLine) {
  // An octree of liboctomap's making: 3 occupied cells and the free cells of their rays.
  using slampost::octo::OccupancyMap;
  slampost::octo::OccupancyParams p;
  p.resolution = 0.1;
  OccupancyMap m(p);
  m.insert_scan({{1.05, 0.05, 0.05}, {0.05, 1.05, 0.05}, {0.05, 0.05, 1.05}}, {0.05, 0.05, 0.05});
  const slampost::octo::OccupancyStats want = m.stats();
  const auto dir = slampost::test::temp_dir();
  // The extension does not decide: the first line does.
  const std::string bt = (dir / "map.bt").string(), ot = (dir / "tree.dat").string();
  m.write_bt(bt);
  m.write_ot(ot);
  for (const std::string& f : {bt, ot}) {
    SCOPED_TRACE(f);
    const CliRun r = run("info " + f + " --json");
    ASSERT_EQ(r.code, 0);
    const auto j = json_of(r);
    EXPECT_EQ(j["kind"], "octree");
    EXPECT_DOUBLE_EQ(j["resolution"].get<double>(), 0.1);
    EXPECT_EQ(j["occupied_leaves"], want.occupied_leaves);
    EXPECT_EQ(j["occupied_leaves"], 3u);
    EXPECT_EQ(j["free_leaves"], want.free_leaves);
    EXPECT_GT(want.free_leaves, 0u);
    EXPECT_NEAR(j["bbox"]["max"][0].get<double>(), 1.1, 1e-6);
  }
  // Not an octree, read as one: an input error that says what was expected.
  const std::string ply = (dir / "c.ply").string();
  ASSERT_EQ(run("generate " + ply + " --points 100 --outliers 0").code, 0);
  EXPECT_EQ(run("info " + ply + " --as octree").code, 1);
  EXPECT_EQ(json_of(run("info " + ply + " --json"))["points"], 100);
}

TEST(Cli, BadInputAndParametersHaveDistinctExitCodes) {
  const auto dir = slampost::test::temp_dir();
  const std::string bad = (dir / "bad.ply").string();
  std::ofstream(bad) << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n";
  EXPECT_EQ(run("info " + bad).code, 1);
  EXPECT_EQ(run("info " + (dir / "missing.pcd").string()).code, 1);
  const std::string good = (dir / "g.ply").string();
  ASSERT_EQ(run("generate " + good + " --points 100").code, 0);
  EXPECT_EQ(run("filter statistical " + good + " o.ply --k 0").code, 2);
  EXPECT_EQ(run("filter statistical " + good + " o.ply --std nan").code, 2);
  EXPECT_EQ(run("filter radius " + good + " o.ply --radius -1").code, 2);
  EXPECT_EQ(run("filter radius " + good + " o.ply --radius abc").code, 2);
  // Never overwrite an input.
  EXPECT_EQ(run("convert " + good + " " + good).code, 2);
  EXPECT_EQ(run("filter statistical " + good + " " + good).code, 2);
}

TEST(Cli, InfoOnRealData) {
  SLAMPOST_REQUIRE_DATA("scans/office1.pcd");
  const auto j =
      json_of(run("info " + slampost::test::data_file("scans/office1.pcd").string() + " --json"));
  EXPECT_EQ(j["points"], 254456);
  EXPECT_EQ(j["dropped_non_finite"], 307200 - 254456);
  const auto m = json_of(
      run("info " + slampost::test::data_file("euroc_v101_orbslam2_stereo/MapPoints.txt").string() +
          " --json"));
  EXPECT_EQ(m["points"], 6300);
  const auto t = json_of(
      run("info " + slampost::test::data_file("tum_fr2_desk/fr2_desk_groundtruth.txt").string() +
          " --as trajectory --json"));
  EXPECT_EQ(t["poses"], 20957);
}

TEST(Cli, VslamFilterCommands) {
  SLAMPOST_REQUIRE_DATA("euroc_v101_orbslam2_stereo/MapPoints.txt");
  const auto dir = slampost::test::temp_dir();
  const std::string map =
      slampost::test::data_file("euroc_v101_orbslam2_stereo/MapPoints.txt").string();
  const std::string kf =
      slampost::test::data_file("euroc_v101_orbslam2_stereo/KeyFrameTrajectory_TUM_Format.txt")
          .string();
  CliRun r = run("filter trajectory-distance " + map + " " + (dir / "near.ply").string() +
                 " --trajectory " + kf + " --max-distance 3 --json");
  ASSERT_EQ(r.code, 0);
  const auto j = json_of(r);
  EXPECT_EQ(j["trajectory_poses"], 74);
  EXPECT_EQ(j["kept"].get<int>() + j["removed"].get<int>(), 6300);
  EXPECT_GT(j["removed"].get<int>(), 0);
  CliRun c = run("filter trajectory-clearance " + map + " " + (dir / "clear.ply").string() +
                 " --trajectory " + kf + " --clearance 10x --json");
  ASSERT_EQ(c.code, 0);
  const auto jc = json_of(c);
  EXPECT_EQ(jc["filter"], "trajectory-clearance");
  EXPECT_EQ(jc["kept"].get<int>() + jc["removed"].get<int>(), 6300);
  EXPECT_GT(jc["parameters"]["clearance"].get<double>(), 0.0);
  EXPECT_EQ(run("filter trajectory-clearance " + map + " " + (dir / "c2.ply").string() +
                " --trajectory " + kf + " --clearance -1")
                .code,
            2);
  // No observation attribute in this export: a clear input error.
  EXPECT_EQ(run("filter observations " + map + " " + (dir / "o.ply").string() + " --min 2").code,
            1);
  CliRun m = run("filter statistical " + map + " " + (dir / "s.ply").string() +
                 " --duplicates merge --json");
  ASSERT_EQ(m.code, 0);
  EXPECT_EQ(json_of(m)["parameters"]["duplicates"], "merge");
}

TEST(Cli, AlignBringsTheRealMapIntoTheGroundTruthFrame) {
  SLAMPOST_REQUIRE_DATA("euroc_v101_orbslam2_stereo/MapPoints.txt");
  const auto dir = slampost::test::temp_dir();
  const std::string e = slampost::test::data_file("euroc_v101_orbslam2_stereo").string();
  const std::string out = (dir / "map_gt.ply").string();
  CliRun r = run("align --est " + e + "/KeyFrameTrajectory_TUM_Format.txt --gt " + e +
                 "/V101_leftcam_gt_tum.txt --map " + e + "/MapPoints.txt -o " + out +
                 " --aligned-trajectory " + (dir / "kf_gt.txt").string() + " --json");
  ASSERT_EQ(r.code, 0);
  const auto j = json_of(r);
  for (const char* k :
       {"pairs", "rmse", "mean", "median", "std", "min", "max", "scale", "rotation", "translation"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["pairs"], 73);
  EXPECT_NEAR(j["rmse"].get<double>(), 0.082048, 5e-7);
  EXPECT_EQ(j["map"]["output_points"], 6300);
  EXPECT_EQ(json_of(run("info " + out + " --json"))["points"], 6300);
  // The aligned keyframes now match the ground truth: aligning them again gives identity.
  CliRun again = run("align --est " + (dir / "kf_gt.txt").string() + " --gt " + e +
                     "/V101_leftcam_gt_tum.txt --method none --json");
  ASSERT_EQ(again.code, 0);
  EXPECT_NEAR(json_of(again)["rmse"].get<double>(), 0.082048, 5e-7);
  // Bad input: no overlapping stamps, and usage errors.
  const std::string shifted = (dir / "shifted.txt").string();
  std::ofstream(shifted) << "1 0 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n3 1 1 0 0 0 0 1\n4 0 1 1 0 0 0 1\n";
  EXPECT_EQ(run("align --est " + shifted + " --gt " + e + "/V101_leftcam_gt_tum.txt").code, 1);
  EXPECT_EQ(run("align --est " + shifted + " --gt " + shifted + " --method affine").code, 2);
  EXPECT_EQ(run("align --est " + shifted + " --gt " + shifted + " -o x.ply").code, 2);
}

TEST(Cli, EvalReportsTheDocumentedKeys) {
  const auto dir = slampost::test::temp_dir();
  const std::string ref = (dir / "ref.ply").string(), map = (dir / "map.ply").string();
  ASSERT_EQ(run("generate " + ref + " --shape planes --points 50000 --noise 0 --outliers 0").code,
            0);
  ASSERT_EQ(run("generate " + map +
                " --shape planes --points 5000 --noise 0.002 --outliers 0.05 --seed 3")
                .code,
            0);
  CliRun r = run("eval " + map + " --reference " + ref +
                 " --tau 0.01 --tau 0.05 --crop box --crop-margin 0.1 --json");
  ASSERT_EQ(r.code, 0);
  const auto j = json_of(r);
  for (const char* k :
       {"map_points", "accuracy_mean", "deviation_pct", "completeness_mean", "precision", "recall",
        "fscore", "per_tau", "chamfer", "hausdorff", "labels"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["map_points"], 5250);
  EXPECT_EQ(j["per_tau"].size(), 2u);
  EXPECT_EQ(j["labels"]["labelled_outliers"], 250);
  EXPECT_EQ(run("eval " + map + " --reference " + ref + " --tau -1").code, 2);
  EXPECT_EQ(run("eval " + map + " --reference " + (dir / "none.ply").string()).code, 1);
}

TEST(Cli, Upsample) {
  const auto dir = slampost::test::temp_dir();
  const std::string in = (dir / "s.ply").string();
  ASSERT_EQ(
      run("generate " + in + " --shape sphere --points 4000 --noise 0.002 --outliers 0 --seed 3 -q")
          .code,
      0);
  CliRun r = run("upsample " + in + " " + (dir / "v1.ply").string() +
                 " --method voxel-grid-dilation --search-radius 3x --voxel-size 0.5x --iterations "
                 "1 --normals --threads 1 --json");
  ASSERT_EQ(r.code, 0);
  const auto j = json_of(r);
  EXPECT_EQ(j["input_points"], 4000);
  EXPECT_GT(j["output_points"].get<int>(), 4000);
  for (const char* k : {"unfitted_points", "seconds", "parameters", "guard_rails"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_GT(j["parameters"]["median_spacing"].get<double>(), 0.0);
  EXPECT_TRUE(j["seconds"].contains("total"));
  // Same bytes for another thread count.
  ASSERT_EQ(run("upsample " + in + " " + (dir / "v2.ply").string() +
                " --method voxel-grid-dilation --search-radius 3x --voxel-size 0.5x --iterations 1 "
                "--normals --threads 2 -q")
                .code,
            0);
  auto bytes = [](const std::filesystem::path& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  EXPECT_EQ(bytes(dir / "v1.ply"), bytes(dir / "v2.ply"));
  // Usage errors: missing / inapplicable method parameters, bad values, unknown method.
  std::string o = " ";  // (built in two steps: GCC 12 warns falsely on " " + string)
  o += (dir / "o.ply").string();
  // (A method's parameters default to the registry's: sample-local-plane without
  // --upsampling-radius runs with 1.5x.)
  EXPECT_EQ(run("upsample " + in + o + " --search-radius 3x --density 10").code, 2);
  EXPECT_EQ(run("upsample " + in + o + " --search-radius -1").code, 2);
  EXPECT_EQ(run("upsample " + in + o + " --search-radius 3x --order 7").code, 2);
  EXPECT_EQ(run("upsample " + in + o + " --search-radius 3x --method magic").code, 2);
  EXPECT_EQ(run("upsample " + in + o +
                " --method sample-local-plane --search-radius 3x --upsampling-radius 2x --step "
                "0.1x --max-points 1000")
                .code,
            2);
  EXPECT_EQ(run("upsample " + in + " " + in + " --search-radius 3x").code, 2);
  EXPECT_EQ(run("upsample " + (dir / "missing.ply").string() + o + " --search-radius 3x").code, 1);
  r = run("upsample " + in + o +
          " --method sample-local-plane --search-radius 3x --upsampling-radius 2x --step 0.1x "
          "--max-points 1000 --cap --json");
  ASSERT_EQ(r.code, 0);
  EXPECT_LE(json_of(r)["output_points"].get<int>(), 1000);
}
