// Hostile inputs, round 2 (issue 48): the commands. Each case asserts the exit code, what the
// message names, and that the command finishes (the CLI runs under a 30 s guard).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/sweep/sweep.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace slampost::test;  // cli, contains, slurp, spit

namespace {

/// A TUM trajectory of `n` poses along x, one per 0.1 s.
std::string tum_line(int i) {
  std::ostringstream s;
  s << 100 + 0.1 * i << ' ' << 0.1 * i << ' ' << 0.01 * i * i << " 0.5 0 0 0 1\n";
  return s.str();
}

/// The JSON object a command printed (its stdout among the notes on stderr).
nlohmann::json json_of(const std::string& text) {
  const std::size_t a = text.find('{'), b = text.rfind('}');
  if (a == std::string::npos || b == std::string::npos) return {};
  return nlohmann::json::parse(text.substr(a, b - a + 1), nullptr, false);
}

}  // namespace

// 100,000 threads crashed oneTBB's arena (a segfault, exit 139): refused with the range.
TEST(Hostile2, ThreadsBeyondTheCapAreRefused) {
  const fs::path dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 500 -q").code, 0);
  for (const std::string& args :
       {"info " + a + " --threads 100000", "--threads 100000 info " + a,
        "filter statistical " + a + " " + (dir / "o.ply").string() + " --threads 100000"}) {
    const CliResult r = cli(args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.text;
    EXPECT_TRUE(contains(r.text, "--threads")) << r.text;
    EXPECT_TRUE(contains(r.text, "1024")) << r.text;
  }
  EXPECT_FALSE(fs::exists(dir / "o.ply"));
  EXPECT_EQ(cli("info " + a + " --threads 1024 -q").code, 0);
}

// Integer options took "-1" and 2^64 as 2^64 - 1 (one map for three seeds) and "010" as 8.
TEST(Hostile2, IntegerOptionsAreDecimalAndFit) {
  const fs::path dir = slampost::test::temp_dir();
  for (const char* seed : {"-1", "18446744073709551616", "0x10", "1.5"}) {
    const CliResult r =
        cli("simulate --seed " + std::string(seed) + " --out " + (dir / "s").string());
    EXPECT_EQ(r.code, 2) << seed << "\n" << r.text;
    EXPECT_TRUE(contains(r.text, "--seed")) << r.text;
  }
  EXPECT_FALSE(fs::exists(dir / "s"));
  const std::string g = "generate --points 200 -q --seed ";
  ASSERT_EQ(cli(g + "010 " + (dir / "a.ply").string()).code, 0);
  ASSERT_EQ(cli(g + "10 " + (dir / "b.ply").string()).code, 0);
  EXPECT_EQ(slurp(dir / "a.ply"), slurp(dir / "b.ply"));  // 010 is ten, not octal eight
}

// ORB-SLAM3's EuRoC ground truth writes integer nanoseconds with a fraction of zeros: read
// exactly, it aligns to the numbers of its integer-stamped twin; a real fraction is refused.
TEST(Hostile2, EurocStampsWithZeroFractionsAlignAsTheirIntegerTwin) {
  SLAMPOST_REQUIRE_DATA("euroc_v101_orbslam2_stereo/V101_leftcam_gt_tum.txt");
  const fs::path src = slampost::test::data_file("euroc_v101_orbslam2_stereo");
  const fs::path dir = slampost::test::temp_dir();
  std::ifstream in(src / "V101_leftcam_gt_tum.txt");
  std::ofstream whole(dir / "gt_int.csv"), frac(dir / "gt_frac.csv"), half(dir / "gt_half.csv");
  whole << "#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z\n";
  frac << "#timestamp [ns],p_x,p_y,p_z,q_w,q_x,q_y,q_z\n";
  std::string line;
  std::size_t rows = 0;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    std::string t, x, y, z, qx, qy, qz, qw;
    s >> t >> x >> y >> z >> qx >> qy >> qz >> qw;
    // Seconds with 6 decimals to integer nanoseconds, digit by digit (no double on the way).
    const std::size_t dot = t.find('.');
    ASSERT_NE(dot, std::string::npos) << line;
    std::string ns = t.substr(0, dot) + t.substr(dot + 1);
    ns.append(9 - (t.size() - dot - 1), '0');
    const std::string rest =
        "," + x + "," + y + "," + z + "," + qw + "," + qx + "," + qy + "," + qz;
    whole << ns << rest << "\n";
    frac << ns << ".0000000000" << rest << "\n";
    if (rows++ == 0) half << ns << ".5" << rest << "\n";
  }
  whole.close(), frac.close(), half.close();
  const std::string est = (src / "KeyFrameTrajectory_TUM_Format.txt").string();
  std::vector<nlohmann::json> runs;
  for (const char* gt : {"gt_int.csv", "gt_frac.csv"})
    for (const char* format : {"", " --gt-format euroc"}) {
      const CliResult r =
          cli("align --est " + est + " --gt " + (dir / gt).string() + format + " --json");
      ASSERT_EQ(r.code, 0) << gt << format << "\n" << r.text;
      runs.push_back(json_of(r.text));
      ASSERT_TRUE(runs.back().is_object()) << r.text;
      runs.back().erase("gt");
      runs.back().erase("seconds");
    }
  EXPECT_EQ(runs[0]["pairs"], 73);  // as docs/ALIGNMENT.md gives for the TUM file
  for (const auto& j : runs) EXPECT_EQ(j.dump(), runs[0].dump());
  const CliResult r = cli("info " + (dir / "gt_half.csv").string() + " --as trajectory");
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "gt_half.csv:1: EuRoC stamps are integer nanoseconds")) << r.text;
  EXPECT_TRUE(contains(r.text, "a fraction of a nanosecond")) << r.text;
}

// One NaN quaternion in a TUM file made `info` call it a text cloud (x = time).
TEST(Hostile2, OneBadRowLeavesATrajectoryATrajectory) {
  const fs::path dir = slampost::test::temp_dir();
  std::string t;
  for (int i = 0; i < 30; ++i) t += i == 7 ? "100.7 0.7 0.49 0.5 nan 0 0 1\n" : tum_line(i);
  spit(dir / "t.txt", t);
  const CliResult r = cli("info " + (dir / "t.txt").string());
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "tum trajectory, 29 poses (30 in file, 1 non-finite dropped)"))
      << r.text;
}

// `process --out FILE` ran the whole pipeline, then failed with a raw filesystem error.
TEST(Hostile2, ProcessChecksItsOutputFolderBeforeAnyWork) {
  const fs::path dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 3000 -q").code, 0);
  spit(dir / "file", "not a folder\n");
  for (const fs::path& out : {dir / "file", dir / "file" / "below"}) {
    const CliResult r = cli("process --map " + a + " --no-octomap --out " + out.string());
    EXPECT_EQ(r.code, 2) << r.text;
    EXPECT_TRUE(contains(r.text, "is a file, expected a folder for the outputs")) << r.text;
    EXPECT_FALSE(contains(r.text, "[load]")) << r.text;  // nothing was read
  }
  EXPECT_EQ(slurp(dir / "file"), "not a folder\n");
}

// A resume log with a row of another plan recomputed every missing row, then failed without a
// file or line, and every later resume the same way: now refused first, the log untouched.
TEST(Hostile2, ResumeChecksTheLogAgainstThePlanFirst) {
  const fs::path dir = slampost::test::temp_dir();
  ASSERT_EQ(cli("generate " + (dir / "m.ply").string() + " --points 800 -q").code, 0);
  spit(dir / "s.yaml",
       "datasets: [{map: m.ply}]\nchain: [{statistical: {k: 8, std: [1.0, 2.0, "
       "3.0]}}]\n");
  const fs::path out = dir / "out", log = out / "rows.jsonl";
  ASSERT_EQ(cli("sweep " + (dir / "s.yaml").string() + " --out " + out.string() + " -q").code, 0);
  std::istringstream lines(slurp(log));
  std::string header, row0, row1;
  std::getline(lines, header), std::getline(lines, row0), std::getline(lines, row1);
  std::string forged = row1;
  forged.replace(forged.find("\"combination\":1"), 15, "\"combination\":999999");
  const std::string text = header + "\n" + row0 + "\n" + forged + "\n";
  spit(log, text);
  for (int attempt = 0; attempt < 2; ++attempt) {
    const CliResult r =
        cli("sweep " + (dir / "s.yaml").string() + " --out " + out.string() + " --resume -q");
    EXPECT_EQ(r.code, 1) << r.text;
    EXPECT_TRUE(contains(r.text, log.string() + ":3: row of combination 999999, which is not in "
                                                "this plan (combinations 0 .. 2)"))
        << r.text;
    EXPECT_EQ(slurp(log), text);  // no row computed, none appended
  }
  // A row whose id is another combination's.
  std::string moved = row1;
  moved.replace(moved.find("\"combination\":1"), 15, "\"combination\":2");
  spit(log, header + "\n" + row0 + "\n" + moved + "\n");
  const CliResult r =
      cli("sweep " + (dir / "s.yaml").string() + " --out " + out.string() + " --resume -q");
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "rows.jsonl:3: combination 2 is ")) << r.text;
}

// 1,000 dilation passes ran 41 s and 1.2 GB before "iteration 184 would exceed the limit".
TEST(Hostile2, DilationPassesBeyondTheLimitAreRefusedFirst) {
  const fs::path dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string(), u = (dir / "u.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 2000 -q").code, 0);
  const std::string vgd = "upsample " + a + " " + u +
                          " --method voxel-grid-dilation --search-radius 4x --voxel-size 1x "
                          "--iterations 1000";
  CliResult r = cli(vgd);
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "1000 iterations grow the input's")) << r.text;
  EXPECT_LT(r.seconds, 5.0);
  EXPECT_FALSE(fs::exists(u));
  // 180 passes: each voxel's cube (361^3) fits the limit, the cloud's dilation does not (it ran
  // past 25 s and 1.2 GB before the bound of the whole set).
  const std::string vgd180 = "upsample " + a + " " + u +
                             " --method voxel-grid-dilation --search-radius 4x --voxel-size 1x "
                             "--iterations 180";
  r = cli(vgd180);
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "180 iterations grow the input's")) << r.text;
  EXPECT_LT(r.seconds, 5.0);
  EXPECT_FALSE(fs::exists(u));
  // With --cap the passes stop where the bound would pass the limit.
  r = cli(vgd + " --cap --max-points 100000 --json");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_LT(r.seconds, 25.0);
}

// A 59-byte .bt (8 occupied leaves at depth 1 of a resolution-1 tree) allocated 4.2 GB and ran
// 28 s before an out-of-memory message naming flags `grid` does not have.
TEST(Hostile2, TheGridSizeIsComputedAndBoundedFirst) {
  const fs::path dir = slampost::test::temp_dir();
  const fs::path bt = dir / "coarse.bt";
  spit(bt,
       std::string("# Octomap OcTree binary file\nid OcTree\nsize 9\nres 1\ndata\n") + "\xaa\xaa");
  const std::string grid =
      "grid " + bt.string() + " --band-min -100 --band-max 100 -o " + (dir / "map.yaml").string();
  CliResult r = cli(grid);
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "would be 65536 x 65536 cells")) << r.text;
  EXPECT_TRUE(contains(r.text, "--max-cells")) << r.text;
  EXPECT_LT(r.seconds, 5.0);
  EXPECT_FALSE(fs::exists(dir / "map.pgm"));
}

// `0 0 0\r1 1 1\r2 2 2\r` (old Mac line ends) read as 1 point of 6 columns.
TEST(Hostile2, CarriageReturnsEndLines) {
  const fs::path dir = slampost::test::temp_dir();
  spit(dir / "cr.xyz", "0 0 0\r1 1 1\r2 2 2\r");
  spit(dir / "crlf.xyz", "# x y z\r\n0 0 0\r\n1 1 1\r\n2 2 2\r\n");
  for (const char* f : {"cr.xyz", "crlf.xyz"}) {
    const CliResult r = cli("info " + (dir / f).string() + " --json");
    EXPECT_EQ(r.code, 0) << r.text;
    EXPECT_EQ(json_of(r.text)["points"], 3) << f << "\n" << r.text;
  }
}

// Messages that name the file, the line and what was expected.
TEST(Hostile2, MessagesNameTheFileAndTheProblem) {
  const fs::path dir = slampost::test::temp_dir();
  // An incomplete COLMAP folder, a .bin/.txt mix, an empty folder.
  const fs::path model = fs::path(SLAMPOST_SOURCE_DIR) / "tests" / "data" / "colmap_cyprus";
  fs::create_directories(dir / "part"), fs::create_directories(dir / "mix");
  fs::create_directories(dir / "empty");
  fs::copy_file(model / "cameras.bin", dir / "part" / "cameras.bin");
  fs::copy_file(model / "images.bin", dir / "part" / "images.bin");
  fs::copy_file(model / "cameras.bin", dir / "mix" / "cameras.bin");
  fs::copy_file(model / "images.bin", dir / "mix" / "images.bin");
  spit(dir / "mix" / "points3D.txt", "");
  CliResult r = cli("info " + (dir / "part").string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "incomplete COLMAP model: points3D.bin missing")) << r.text;
  r = cli("filter statistical " + (dir / "mix").string() + " " + (dir / "o.ply").string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "all .bin or all .txt")) << r.text;
  r = cli("info " + (dir / "empty").string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "empty folder, expected a COLMAP model")) << r.text;

  // align on 2 poses: too few poses, not the time offset; a file of non-finite poses.
  spit(dir / "two.txt", tum_line(0) + tum_line(1));
  r = cli("align --est " + (dir / "two.txt").string() + " --gt " + (dir / "two.txt").string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "needs at least 3 pose pairs: the estimate has 2 poses")) << r.text;
  EXPECT_FALSE(contains(r.text, "--t-offset")) << r.text;
  spit(dir / "nan.txt", "1 nan 0 0 0 0 0 1\n2 nan 0 0 0 0 0 1\n");
  r = cli("align --est " + (dir / "nan.txt").string() + " --gt " + (dir / "two.txt").string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(
      contains(r.text, "nan.txt:2: every one of the 2 poses has a value that is not finite"))
      << r.text;

  // A flag's bad value is named as the flag, not as the defaults.
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 500 -q").code, 0);
  r = cli("process --map " + a + " --resolution 0x --out " + (dir / "p").string());
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "--resolution 0x: octomap.resolution must be > 0")) << r.text;
  // A density target of 0 or below: refused before any work, no output folder.
  for (const char* bad : {"0", "-0.5", "0x"}) {
    r = cli("process --map " + a + " --target-spacing " + bad + " --out " + (dir / "q").string());
    EXPECT_EQ(r.code, 2) << r.text;
    EXPECT_TRUE(contains(r.text, std::string("--target-spacing ") + bad + ":")) << r.text;
    EXPECT_TRUE(contains(r.text, "target_spacing")) << r.text;
    EXPECT_FALSE(std::filesystem::exists(dir / "q")) << bad;
  }

  // A bad camera file is bad input (exit 1), not a usage error.
  spit(dir / "cam.yaml", "width: 640\nheight: 480\nfx: -5\nfy: 500\ncx: 320\ncy: 240\n");
  r = cli("eval " + a + " --reference " + a + " --keyframes " + (dir / "two.txt").string() +
          " --camera " + (dir / "cam.yaml").string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "cam.yaml:3:")) << r.text;
}

// A summary.json with a bad "up" or a forged "\u0001blob" key: the report names the file, or
// writes the page (the key was taken for a data placeholder: an unsigned underflow).
TEST(Hostile2, ForgedSummariesAreReadOrNamed) {
  const fs::path dir = slampost::test::temp_dir();
  const fs::path run = dir / "run";
  fs::create_directories(run);
  ASSERT_EQ(cli("generate " + (run / "map.ply").string() + " --points 300 -q").code, 0);
  fs::copy_file(run / "map.ply", run / "removed.ply");
  spit(run / "summary.json", "{\"up\": \"sideways\"}\n");
  CliResult r = cli("report " + run.string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, (run / "summary.json").string() + ": ")) << r.text;
  EXPECT_TRUE(contains(r.text, "sideways")) << r.text;
  spit(run / "summary.json", "{\"notes\": {\"\\u0001blob\": 0}, \"x\": [{\"\\u0001blob\": 7}]}\n");
  r = cli("report " + run.string());
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_FALSE(contains(r.text, "placeholder")) << r.text;
  EXPECT_TRUE(fs::exists(run / "report.html"));
}

// Three slots of 100 (the old default limit, 1,000,000) reached 1.05 GB after 100,000 rows: the
// default limit is what stays near 1 GB, and the key raises it.
TEST(Hostile2, TheDefaultSweepLimitFitsInMemory) {
  const std::string chain =
      "datasets: [{preset: fr2-desk}]\nchain:\n"
      "  - statistical: {k: 10, std: {from: 0.1, to: 10.0, step: 0.1}}\n"
      "  - radius: {radius: {from: 1.05, to: 6.0, step: 0.05}, min_neighbors: 2}\n"
      "  - statistical: {k: 20, std: {from: 0.1, to: 10.0, step: 0.1}}\n";
  try {
    slampost::pipeline::parse_sweep_config(chain, "big.yaml");
    ADD_FAILURE() << "accepted";
  } catch (const slampost::ParameterError& e) {
    EXPECT_TRUE(contains(e.what(), "1000000 combinations, more than max_combinations (100000"))
        << e.what();
    EXPECT_TRUE(contains(e.what(), "10 KB")) << e.what();
  }
  EXPECT_EQ(
      slampost::pipeline::parse_sweep_config("max_combinations: 1000000\n" + chain, "big.yaml")
          .max_combinations,
      1000000u);
}
