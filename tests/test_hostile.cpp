// Hostile and degenerate inputs (issue 21): each case asserts the exit code, what the message
// names, that nothing was written, and that the command finishes (a timeout guards the run).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <functional>
#include <string>

#include "cli_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/sweep/sweep.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

namespace {

using slampost::test::cli;
using slampost::test::CliResult;
using slampost::test::contains;
using slampost::test::files_in;

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const slampost::ParameterError& e) {
    return e.what();
  }
  return "(no ParameterError)";
}

}  // namespace

TEST(Hostile, FifoIsRefusedNotRead) {
  const auto dir = slampost::test::temp_dir();
  const fs::path f = dir / "f.ply";
  ASSERT_EQ(::mkfifo(f.c_str(), 0600), 0);
  const CliResult r = cli("info " + f.string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, f.string() + ": is not a regular file")) << r.text;
}

TEST(Hostile, EveryOutputIsCheckedBeforeAnyWork) {
  const auto dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 2000").code, 0);
  const std::size_t before = files_in(dir);
  // --removed names the input: refused, and OUT is not written either.
  CliResult r =
      cli("filter statistical " + a + " " + (dir / "o1.ply").string() + " --removed " + a);
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "refusing to overwrite the input file")) << r.text;
  // --removed equal to OUT.
  const std::string o2 = (dir / "o2.ply").string();
  r = cli("filter statistical " + a + " " + o2 + " --removed " + o2);
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "two outputs name the same file")) << r.text;
  // An output below a file (no folder can be made there), or that is a folder.
  r = cli("upsample " + a + " " + (fs::path(a) / "u.ply").string() + " --search-radius 4x");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "is not a folder")) << r.text;
  // Folders that do not exist yet are made for the output (issue 51), elsewhere.
  const fs::path fresh_root = dir.string() + "_fresh";
  const fs::path fresh = fresh_root / "new" / "sub" / "u.ply";
  r = cli("upsample " + a + " " + fresh.string() + " --search-radius 4x");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(fs::is_regular_file(fresh));
  fs::remove_all(fresh_root);
  r = cli("convert " + a + " " + dir.string());
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "is a folder")) << r.text;
  EXPECT_EQ(files_in(dir), before);  // nothing written, no temporary file left

  // The sweep's removed --plot says what replaced it, and --out naming a file is refused, both
  // before the sweep runs; so is simulate's --out.
  const fs::path cfg = dir / "s.yaml";
  std::ofstream(cfg)
      << "datasets: [{preset: fr2-desk, seed: 1}]\nchain: [{statistical: {k: 10, std: 1.0}}]\n";
  const fs::path sweep_out = dir / "sw";
  r = cli("sweep " + cfg.string() + " --out " + sweep_out.string() + " --plot p.png -q");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "--plot p.png: the PNG plot was replaced by report.html")) << r.text;
  EXPECT_FALSE(fs::exists(sweep_out));
  EXPECT_LT(r.seconds, 5.0);
  r = cli("sweep " + cfg.string() + " --out " + a + " -q");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "is a file, expected a folder")) << r.text;
  EXPECT_LT(r.seconds, 5.0);
  r = cli("simulate --preset fr2-desk --out " + a);
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "is a file, expected a folder")) << r.text;
  EXPECT_LT(r.seconds, 5.0);
}

TEST(Hostile, LongOutputNamesFitTheTemporaryName) {
  const auto dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 500").code, 0);
  const fs::path long_name = dir / (std::string(240, 'n') + ".ply");  // 244 bytes
  CliResult r = cli("convert " + a + " " + long_name.string());
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(fs::exists(long_name));
  EXPECT_EQ(files_in(dir), 2u);  // no temporary file left
  r = cli("convert " + a + " " + (dir / (std::string(252, 'n') + ".ply")).string());
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "longer than 255 bytes")) << r.text;
}

TEST(Hostile, DuplicateYamlKeysAreErrorsWithBothLines) {
  const std::string pipe =
      "stages:\n  - statistical: {k: 10, std: 1.0}\nupsample:\n  method: none\nupsample:\n  "
      "method: voxel-grid-dilation\n";
  std::string m = message_of([&] { slampost::pipeline::parse_config(pipe, "p.yaml"); });
  EXPECT_TRUE(contains(m, "p.yaml:5:1: duplicate key 'upsample' (first given at line 3)")) << m;
  // Inside a stage's parameters too, and in a sweep file.
  m = message_of([&] {
    slampost::pipeline::parse_config("stages:\n  - statistical: {k: 10, k: 20}\n", "q.yaml");
  });
  EXPECT_TRUE(contains(m, "q.yaml:2:") && contains(m, "duplicate key 'k'")) << m;
  m = message_of([&] {
    slampost::pipeline::parse_sweep_config(
        "datasets: [{preset: fr2-desk}]\nobjective: fscore\nobjective: deviation\n", "s.yaml");
  });
  EXPECT_TRUE(contains(m, "s.yaml:3:1: duplicate key 'objective' (first given at line 2)")) << m;
  // Nested aliases that expand to a huge document are refused, not walked.
  std::string laughs = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 9; ++i) {
    const std::string prev = "*a" + std::to_string(i - 1);
    laughs += "a";
    laughs += std::to_string(i);
    laughs += ": &a";
    laughs += std::to_string(i);
    laughs += " [";
    for (int j = 0; j < 10; ++j) {
      if (j) laughs += ", ";
      laughs += prev;
    }
    laughs += "]\n";
  }
  const double t0 = slampost::test::cpu_seconds();
  m = message_of([&] { slampost::pipeline::parse_config(laughs, "l.yaml"); });
  EXPECT_TRUE(contains(m, "expands to more than")) << m;
  EXPECT_LT(slampost::test::cpu_seconds() - t0, slampost::test::time_bound(5.0));
}

TEST(Hostile, UnboundedParametersAreRefused) {
  const auto dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 5000").code, 0);
  CliResult r = cli("filter statistical " + a + " " + (dir / "o.ply").string() + " --k 49999");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "--k: 49999 is outside [1, 1000]")) << r.text;
  EXPECT_FALSE(fs::exists(dir / "o.ply"));
  r = cli("simulate --preset fr2-desk --scale 1e300 --out " + (dir / "sim").string());
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "scale must be 0 (random for monocular) or within [1e-4, 1e4]"))
      << r.text;
  EXPECT_FALSE(fs::exists(dir / "sim" / "map.ply"));
}

TEST(Hostile, EvaluationAgainstAOnePositionReferenceIsAnError) {
  const auto dir = slampost::test::temp_dir();
  const fs::path ref = dir / "ref.xyz", map = dir / "map.xyz";
  {
    std::ofstream r(ref), m(map);
    for (int i = 0; i < 50; ++i) r << "1 2 3\n";
    for (int i = 0; i < 50; ++i) m << i * 0.1 << " 2 3\n";
  }
  const CliResult r = cli("eval " + map.string() + " --reference " + ref.string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, "bounding-box diagonal is 0")) << r.text;
}

// Clusters of identical points (vSLAM maps have them) used to make the default path quadratic:
// 40,000 copies took over a minute in `filter statistical`, 300,000 in `info` too.
TEST(Hostile, IdenticalPointClustersFinish) {
  const auto dir = slampost::test::temp_dir();
  const fs::path a = dir / "i.xyz", b = dir / "j.xyz";
  {
    std::ofstream f(a), g(b);
    for (int i = 0; i < 40000; ++i) f << "1 2 3\n";
    for (int i = 0; i < 300000; ++i) g << "1 2 3\n";
  }
  CliResult r =
      cli("filter statistical " + a.string() + " " + (dir / "o.ply").string() + " --json");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "\"kept\": 40000")) << r.text;
  EXPECT_LT(r.seconds, 20.0);
  r = cli("info " + b.string());
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "300000 points")) << r.text;
  EXPECT_LT(r.seconds, 20.0);
  // MLS: a plane of 10,000 points and 40,000 copies of one point on it (one fit, copied).
  const fs::path c = dir / "plane_cluster.xyz";
  {
    std::ofstream f(c);
    for (int i = 0; i < 100; ++i)
      for (int j = 0; j < 100; ++j) f << i * 0.01 << ' ' << j * 0.01 << " 0\n";
    for (int i = 0; i < 40000; ++i) f << "0.505 0.505 0\n";
  }
  r = cli("upsample " + c.string() + " " + (dir / "u.ply").string() +
          " --search-radius 0.03 --json");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "\"output_points\": 50000")) << r.text;
  EXPECT_LT(r.seconds, 20.0);
}

// A text row of 5,000,000 columns took > 60 s (unique attribute names searched linearly): now
// refused at once with the line; a PLY with more ASCII rows than it declares says so.
TEST(Hostile, WideRowsAndUndeclaredRowsAreReported) {
  const auto dir = slampost::test::temp_dir();
  const fs::path wide = dir / "wide.xyz", more = dir / "more.ply";
  {
    std::ofstream f(wide);
    for (int i = 0; i < 5000000; ++i) f << (i ? " 1" : "1");
    f << "\n";
    std::ofstream(more)
        << "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
           "property float z\nend_header\n0 0 0\n1 1 1\n2 2 2\n";
  }
  CliResult r = cli("info " + wide.string());
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(
      contains(r.text, wide.string() + ":1: expected at most 4096 columns per row, found 5000000"))
      << r.text;
  EXPECT_LT(r.seconds, 20.0);
  r = cli("info " + more.string());
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "3 values after the last element ignored")) << r.text;
}

// `sweep --resume` on a rows.jsonl that is not a log (overwritten by binary bytes) used to take
// it as empty and truncate it: now refused, the file left as it was.
TEST(Hostile, ResumeRefusesAFileThatIsNotALog) {
  const auto dir = slampost::test::temp_dir();
  const fs::path log = dir / "rows.jsonl";
  const std::string junk(
      "\x7f"
      "ELF\x02\x01\x01\x00 binary bytes without a newline",
      40);
  std::ofstream(log, std::ios::binary) << junk;
  try {
    slampost::pipeline::RowLog l(log, "fingerprint", true);
    ADD_FAILURE() << "accepted";
  } catch (const slampost::InputError& e) {
    EXPECT_TRUE(contains(e.what(), "is not a slampost sweep log")) << e.what();
  }
  std::ifstream in(log, std::ios::binary);
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(in), {}), junk);
  // With newlines too, and through the text parser the fuzzer drives.
  EXPECT_THROW(slampost::pipeline::parse_row_log("garbage\n{\"combination\":0}\n", "r.jsonl", ""),
               slampost::InputError);
}

// Work that explodes is estimated and refused before it starts, with the limit and the way past
// it: 10,000,000 sweep combinations (1.25 GB before the first row), a search radius beyond the
// cloud (44 s for 50,000 points), 110 M generated points, a 1e12 output limit (bad_alloc).
TEST(Hostile, ExplodingWorkIsRefusedFirst) {
  const auto dir = slampost::test::temp_dir();
  const fs::path cfg = dir / "big.yaml";
  std::ofstream(cfg) << "datasets: [{preset: fr2-desk, seed: 1}]\nchain:\n"
                        "  - statistical: {k: [10, 20, 30, 40, 50, 60, 70, 80, 90, 100], std: "
                        "{from: 0.1, to: 100000, step: 0.1}}\n";
  CliResult r = cli("sweep " + cfg.string() + " --out " + (dir / "sw").string() + " -q");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(
      r.text,
      cfg.string() +
          ":3:5: chain[1].statistical: 10000000 settings, more than max_combinations (100000)"))
      << r.text;
  EXPECT_FALSE(fs::exists(dir / "sw"));
  EXPECT_LT(r.seconds, 10.0);
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 20000").code, 0);
  r = cli("upsample " + a + " " + (dir / "u.ply").string() + " --search-radius 1e9");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "search radius 1e+09 is at least the cloud's extent")) << r.text;
  r = cli("upsample " + a + " " + (dir / "u.ply").string() +
          " --search-radius 4x --method voxel-grid-dilation --voxel-size 1x --max-points "
          "1000000000000");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "--max-points: 1e+12 is outside [1, 1e+09]")) << r.text;
  r = cli("generate " + (dir / "g.ply").string() + " --points 10000000 --outliers 10");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_TRUE(contains(r.text, "110000000 points")) << r.text;
  EXPECT_FALSE(fs::exists(dir / "u.ply"));
  EXPECT_FALSE(fs::exists(dir / "g.ply"));
}

// Sweep dataset files resolve against the sweep file's folder, and a missing one is reported
// before anything is written (it used to leave a rows.jsonl that refused the rerun).
TEST(Hostile, SweepFilesResolveAgainstTheSweepFile) {
  const auto dir = slampost::test::temp_dir();
  fs::create_directories(dir / "cfg");
  ASSERT_EQ(cli("generate " + (dir / "cfg" / "map.ply").string() + " --points 800 -q").code, 0);
  std::ofstream(dir / "cfg" / "s.yaml")
      << "datasets: [{map: map.ply}]\nchain: [{statistical: {k: 8, std: [1.0, 2.0]}}]\n";
  CliResult r = cli("sweep " + (dir / "cfg" / "s.yaml").string() + " --out " +
                    (dir / "out").string() + " -q");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(fs::exists(dir / "out" / "results.csv"));
  std::ofstream(dir / "cfg" / "m.yaml")
      << "datasets: [{map: missing.ply}]\nchain: [{statistical: {k: 8, std: 1.0}}]\n";
  r = cli("sweep " + (dir / "cfg" / "m.yaml").string() + " --out " + (dir / "out2").string() +
          " -q");
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(
      contains(r.text, "m.yaml:1: " + (dir / "cfg" / "missing.ply").string() + ": not found"))
      << r.text;
  EXPECT_FALSE(fs::exists(dir / "out2"));
}

// A TUM file (stamps in seconds, space-separated) read as EuRoC had its stamps divided by 1e9;
// a map of identical points in `process` names the cause (exit 1, not a parameter error).
TEST(Hostile, MisreadTrajectoriesAndDegenerateMapsAreNamed) {
  const auto dir = slampost::test::temp_dir();
  const fs::path t = dir / "traj.txt", m = dir / "same.xyz";
  {
    std::ofstream f(t), g(m);
    for (int i = 0; i < 20; ++i) f << 1311868164.0 + i * 0.1 << " " << i * 0.1 << " 0 0 0 0 0 1\n";
    for (int i = 0; i < 100; ++i) g << "1 2 3\n";
  }
  CliResult r = cli("info " + t.string() + " --as trajectory --format euroc");
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(contains(r.text, t.string() + ":1: EuRoC stamps are integer nanoseconds")) << r.text;
  EXPECT_TRUE(contains(r.text, "--format tum")) << r.text;
  r = cli("process --map " + m.string() + " --out " + (dir / "p").string() + " -q");
  EXPECT_EQ(r.code, 1) << r.text;
  EXPECT_TRUE(
      contains(r.text, "the median spacing of the input is 0 (too few or coincident points)"))
      << r.text;
}

// A stage that removes most of the map, or an alignment on few pairs, is said on stderr and in
// the summary's "warnings" (the docs' YAML once left 17 of 9,899 points without a word).
TEST(Hostile, ProcessWarnsAboutDrasticStagesAndPoorAlignment) {
  const auto dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 3000 -q").code, 0);
  const fs::path kf = dir / "kf.txt", cfg = dir / "p.yaml";
  {
    std::ofstream k(kf);
    for (int i = 0; i < 8; ++i)
      k << 100 + i << " " << 0.1 * i << " " << 0.05 * i * i << " 0.5 0 0 0 1\n";
    std::ofstream(cfg) << "chain:\n  - trajectory-distance: {max_distance: 0.2x}\n";
  }
  const CliResult r =
      cli("process --map " + a + " --keyframes " + kf.string() + " --gt " + kf.string() +
          " --config " + cfg.string() + " --no-octomap --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "warning: stage 'trajectory-distance' removed")) << r.text;
  EXPECT_TRUE(contains(r.text, "warning: alignment: only 8 pairs of 8 keyframes")) << r.text;
  EXPECT_TRUE(contains(r.text, "alignment: sim3, 8 pairs")) << r.text;
  std::ifstream s(dir / "out" / "summary.json");
  const std::string summary((std::istreambuf_iterator<char>(s)), {});
  EXPECT_TRUE(contains(summary, "\"warnings\": [")) << summary.substr(0, 400);
  EXPECT_TRUE(contains(summary, "more than half")) << summary.substr(0, 400);
}

// Found by fuzz_log: a count written as a huge float (undefined behaviour in the JSON library's
// conversion) is a located error, like any other row that is not a row.
TEST(Hostile, ResumeLogCountsMustBeIntegers) {
  const std::string head = "{\"slampost_sweep\":1,\"fingerprint\":\"0\"}\n";
  for (const char* bad : {"9.89904e+20", "-3", "1.5"}) {
    const std::string row = std::string("{\"combination\":") + bad + "}\n";
    try {
      slampost::pipeline::parse_row_log(head + row, "rows.jsonl", "");
      ADD_FAILURE() << bad;
    } catch (const slampost::InputError& e) {
      EXPECT_TRUE(contains(e.what(), "rows.jsonl:2: not a sweep row: 'combination' is not a count"))
          << e.what();
    }
  }
}

// An allocation failure used to end in "std::bad_alloc": now the stage, its input size and the
// block it asked for. The address space is limited with ulimit -v (which ASan cannot run under).
TEST(Hostile, OutOfMemorySaysWhatAndHowMuch) {
#if defined(SLAMPOST_TEST_ASAN)
  GTEST_SKIP() << "ulimit -v leaves no room for ASan's shadow memory";
#else
  const auto dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string(), u = (dir / "u.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 20000").code, 0);
  const std::string cmd = "ulimit -v 1000000; " + std::string(SLAMPOST_CLI) + " upsample " + a +
                          " " + u +
                          " --search-radius 4x --method voxel-grid-dilation --voxel-size 0.01x "
                          "--iterations 5 --max-points 1000000000 --target-spacing off 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  ASSERT_TRUE(p);
  std::string text;
  std::array<char, 4096> buf;
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) text.append(buf.data(), n);
  const int st = pclose(p);
  EXPECT_EQ(WIFEXITED(st) ? WEXITSTATUS(st) : -1, 1) << text;
  EXPECT_TRUE(contains(text,
                       "out of memory while running the voxel-grid-dilation stage on 21000 "
                       "points: could not allocate ~"))
      << text;
  EXPECT_TRUE(contains(text, "GB (")) << text;
  EXPECT_FALSE(fs::exists(u));
  EXPECT_EQ(files_in(dir), 1u);  // a.ply only: no temporary file left
#endif
}

// k at least the other points, a filter removing most of the cloud, an upsampler that fits
// almost nothing: each said on stderr and in --json "warnings" (they used to pass silently).
TEST(Hostile, FilterAndUpsampleWarnAboutWhatTheParametersDid) {
  const auto dir = slampost::test::temp_dir();
  const std::string a = (dir / "a.ply").string(), s = (dir / "s.ply").string(),
                    o = (dir / "o.ply").string();
  ASSERT_EQ(cli("generate " + a + " --points 20000").code, 0);
  ASSERT_EQ(cli("generate " + s + " --points 30").code, 0);
  CliResult r = cli("filter statistical " + s + " " + o + " --k 50");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(
      contains(r.text, "warning: stage 'statistical': k 50 is at least the 31 other points"))
      << r.text;
  r = cli("filter radius " + a + " " + o + " --radius 0.2x --min-neighbors 1 --json");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "\"warnings\": [\n    \"stage 'radius' removed ")) << r.text;
  r = cli("upsample " + a + " " + o + " --search-radius 0.5x");
  EXPECT_EQ(r.code, 0) << r.text;
  EXPECT_TRUE(contains(r.text, "warning: stage 'upsample:none' could not fit ")) << r.text;
  r = cli("filter statistical " + a + " " + o + " --json");
  EXPECT_TRUE(contains(r.text, "\"warnings\": []")) << r.text;
}
