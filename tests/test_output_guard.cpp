// The output guard (issue 48): every output of every command against every input it reads. Each
// case runs a command whose output names one of its inputs, or whose output folder holds an input
// under the name of one of its outputs, and expects a refusal before any work (exit 2, "refusing
// to overwrite the input file"), with the input's bytes unchanged.
#include <gtest/gtest.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace slampost::test;  // cli, contains, slurp, spit

namespace {

/// A command line with placeholders: {in:NAME} an input file, {out:NAME} an output file,
/// {dir:NAME} an output folder whose files are `folder_files`.
struct Spec {
  std::string line;
  std::vector<std::string> folder_files;  ///< the files a {dir:} output writes
};

/// The placeholders of `line`, in order, as (kind, name).
std::vector<std::pair<std::string, std::string>> placeholders(const std::string& line) {
  std::vector<std::pair<std::string, std::string>> v;
  for (std::size_t p = line.find('{'); p != std::string::npos; p = line.find('{', p + 1)) {
    const std::size_t colon = line.find(':', p), end = line.find('}', p);
    v.emplace_back(line.substr(p + 1, colon - p - 1), line.substr(colon + 1, end - colon - 1));
  }
  return v;
}

std::string substitute(std::string line, const std::map<std::string, std::string>& values) {
  for (const auto& [key, value] : values)
    for (std::size_t p; (p = line.find(key)) != std::string::npos;)
      line.replace(p, key.size(), value);
  return line;
}

/// The inputs every spec draws from: name -> (file name, bytes).
struct Inputs {
  fs::path dir;
  std::map<std::string, std::string> bytes;
  std::map<std::string, fs::path> model;  ///< inputs that are folders (COLMAP models)
};

/// One run: `values` fill the placeholders; `victim` must be refused and left as it was.
void expect_refused(const std::string& line, const std::map<std::string, std::string>& values,
                    const fs::path& victim) {
  const std::string before = slurp(victim);
  const std::string args = substitute(line, values);
  const CliResult r = cli(args + " -q");
  EXPECT_EQ(r.code, 2) << args << "\n" << r.text;
  EXPECT_TRUE(contains(r.text, "refusing to overwrite the input file")) << args << "\n" << r.text;
  EXPECT_LT(r.seconds, 10.0) << args;  // before any work
  EXPECT_EQ(slurp(victim), before) << args;
}

/// Every (output, input) pair of `spec`: a file output names the input; a folder output holds
/// the input under one of its output names (each name in turn).
void walk(const Spec& spec, const Inputs& in, std::size_t& cases) {
  static std::size_t serial = 0;
  const auto ph = placeholders(spec.line);
  for (const auto& [okind, oname] : ph) {
    if (okind == "in") continue;
    std::size_t turn = 0;
    for (const auto& [ikind, iname] : ph) {
      // A model folder is no file of an output folder.
      if (ikind != "in" || (okind == "dir" && in.model.count(iname))) continue;
      const fs::path run = in.dir / ("run" + std::to_string(serial++));
      fs::create_directories(run);
      std::map<std::string, std::string> values;
      // Every input a fresh copy (a model folder: its folder), every other output a fresh name.
      for (const auto& [k, n] : ph) {
        const std::string key = "{" + k + ":" + n + "}";
        if (k == "in" && in.model.count(n)) {
          fs::copy(in.model.at(n), run / n, fs::copy_options::recursive);
          values[key] = (run / n).string();
        } else if (k == "in") {
          spit(run / (n + ".in"), in.bytes.at(n));
          values[key] = (run / (n + ".in")).string();
        } else {
          values[key] = (run / (n + (k == "dir" ? "_folder" : "_out.ply"))).string();
        }
      }
      const std::string ikey = "{in:" + iname + "}", okey = "{" + okind + ":" + oname + "}";
      fs::path victim = values[ikey];
      if (okind == "out" && in.model.count(iname)) {
        // A file output inside the input model's folder, over one of its files.
        victim = fs::path(values[ikey]) / "images.bin";
        values[okey] = victim.string();
      } else if (okind == "out") {
        values[okey] = values[ikey];
      } else {
        // A folder output that holds the input under an output's name.
        const fs::path folder = run / "folder";
        fs::create_directories(folder);
        const std::string name = spec.folder_files[turn++ % spec.folder_files.size()];
        fs::rename(values[ikey], folder / name);
        victim = folder / name;
        values[ikey] = victim.string();
        values[okey] = folder.string();
      }
      expect_refused(spec.line, values, victim);
      ++cases;
    }
  }
}

}  // namespace

TEST(OutputGuard, EveryOutputOfEveryCommandAgainstEveryInput) {
  const fs::path dir = slampost::test::temp_dir();
  ASSERT_EQ(cli("generate " + (dir / "a.ply").string() + " --points 300 -q").code, 0);
  Inputs in;
  in.dir = dir;
  const std::string cloud = slurp(dir / "a.ply");
  const std::string tum = "1 0 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n3 2 0 0 0 0 0 1\n4 3 1 0 0 0 0 1\n";
  const std::string camera = "width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n";
  for (const char* n : {"map", "ref", "cloud1", "cloud2", "scene"}) in.bytes[n] = cloud;
  for (const char* n : {"est", "gt", "kf", "traj", "path"}) in.bytes[n] = tum;
  for (const char* n : {"est_times", "gt_times", "kf_times"}) in.bytes[n] = "1\n2\n3\n4\n";
  in.bytes["camera"] = camera;
  in.bytes["config"] = "octomap:\n  enabled: false\n";
  in.model["model"] = fs::path(SLAMPOST_SOURCE_DIR) / "tests" / "data" / "colmap_cyprus";

  const std::vector<std::string> process_files{"map.ply",    "removed.ply", "map.bt",
                                               "map.ot",     "map.pgm",     "map.yaml",
                                               "paths.json", "report.html", "summary.json"};
  const std::vector<std::string> sim_files = slampost::sim::sim_output_names();
  const std::vector<Spec> specs = {
      {"convert {in:map} {out:o}", {}},
      {"convert {in:model} {out:o} --keyframes-out {out:k}", {}},
      {"convert {in:map} {dir:model} --keyframes {in:kf}",
       {"cameras.bin", "images.bin", "points3D.bin"}},
      {"filter statistical {in:map} {out:o} --removed {out:r}", {}},
      {"filter trajectory-distance {in:map} {out:o} --trajectory {in:traj} --max-distance 1 "
       "--removed {out:r}",
       {}},
      {"filter statistical {in:model} {out:o}", {}},
      {"upsample {in:map} {out:o} --search-radius 4x", {}},
      {"align --est {in:est} --gt {in:gt} --map {in:map} -o {out:o} --aligned-trajectory {out:t}",
       {}},
      {"render {in:cloud1} {in:cloud2} -o {out:o} --trajectory {in:traj}", {}},
      {"mesh {in:map} {out:o} --keyframes {in:kf} --samples {out:s}", {}},
      {"process --map {in:map} --keyframes {in:kf} --gt {in:gt} --camera {in:camera} --reference "
       "{in:ref} --config {in:config} --keyframes-format kitti --keyframes-times {in:kf_times} "
       "--out {dir:out}",
       process_files},
      {"process --map {in:model} --gt {in:gt} --gt-format kitti --gt-times {in:gt_times} --out "
       "{dir:out}",
       process_files},
      {"simulate --scene {in:scene} --trajectory {in:path} --out {dir:out}", sim_files},
  };
  std::size_t cases = 0;
  for (const Spec& s : specs) walk(s, in, cases);
  EXPECT_EQ(cases, 37u);  // every pair above, none skipped
}

// `grid`'s -o must end in .yaml and its .pgm goes beside it, so the walk's spec cannot name it:
// an octree read from a file named like either output is refused, and left as it was.
TEST(OutputGuard, GridNeverOverwritesItsOctreeWithTheYamlOrThePgm) {
  const fs::path dir = slampost::test::temp_dir();
  const std::string octree =
      slurp(fs::path(SLAMPOST_SOURCE_DIR) / "fuzz" / "corpus" / "octree" / "small.bt");
  for (const char* name : {"map.yaml", "map.pgm"}) {
    const fs::path in = dir / name;
    spit(in, octree);
    expect_refused("grid " + in.string() + " -o " + (dir / "map.yaml").string() +
                       " --band-min -1 --band-max 1",
                   {}, in);
    fs::remove(in);
  }
  EXPECT_FALSE(fs::exists(dir / "map.yaml"));
  EXPECT_FALSE(fs::exists(dir / "map.pgm"));
}

// `report DIR`: its output against the folder's own files and the inputs its summary names.
TEST(OutputGuard, ReportNeverOverwritesWhatItReads) {
  const fs::path dir = slampost::test::temp_dir();
  const fs::path run = dir / "run", map = dir / "slam_map.ply";
  fs::create_directories(run);
  ASSERT_EQ(cli("generate " + map.string() + " --points 300 -q").code, 0);
  fs::copy_file(map, run / "map.ply");
  fs::copy_file(map, run / "removed.ply");
  spit(run / "summary.json",
       "{\"input\": {\"map\": \"" + fs::absolute(map).string() + "\", \"points\": 300}}\n");
  for (const fs::path& victim : {run / "summary.json", run / "map.ply", run / "removed.ply", map})
    expect_refused("report " + run.string() + " -o " + victim.string(), {}, victim);
  // A sweep folder: results.json and summary.json.
  const fs::path sweep = dir / "sweep";
  fs::create_directories(sweep);
  spit(sweep / "results.json", "[]\n");
  spit(sweep / "summary.json", "{}\n");
  for (const char* f : {"results.json", "summary.json"})
    expect_refused("report " + sweep.string() + " -o " + (sweep / f).string(), {}, sweep / f);
}

// A sweep's folder against its configuration and its datasets' files.
TEST(OutputGuard, SweepNeverOverwritesItsConfigurationOrDatasets) {
  const fs::path dir = slampost::test::temp_dir();
  const fs::path out = dir / "out";
  fs::create_directories(out);
  ASSERT_EQ(cli("generate " + (dir / "m.ply").string() + " --points 300 -q").code, 0);
  const std::string chain = "}]\nchain: [{statistical: {k: 8, std: 1.0}}]\n";
  // The configuration in the folder under an output's name (report.html: main's list lacked it).
  const fs::path cfg = out / "report.html";
  spit(cfg, "datasets: [{map: " + (dir / "m.ply").string() + chain);
  expect_refused("sweep " + cfg.string() + " --out " + out.string(), {}, cfg);
  // A dataset's files there: its map, its camera (main did not count cameras as inputs).
  fs::copy_file(dir / "m.ply", out / "results.json");
  spit(dir / "s.yaml", "datasets: [{map: " + (out / "results.json").string() + chain);
  expect_refused("sweep " + (dir / "s.yaml").string() + " --out " + out.string(), {},
                 out / "results.json");
  spit(out / "summary.json", "width: 640\nheight: 480\nfx: 500\nfy: 500\ncx: 320\ncy: 240\n");
  spit(dir / "c.yaml", "datasets: [{map: " + (dir / "m.ply").string() +
                           ", camera: " + (out / "summary.json").string() + chain);
  expect_refused("sweep " + (dir / "c.yaml").string() + " --out " + out.string(), {},
                 out / "summary.json");
}

// A process folder holds one run: a rerun into it replaces the earlier run's files, removes the
// ones it does not write (report.html after --no-report, stage files of another chain), says so
// on stderr and in summary.json's "replaced", and never removes an input that lies there under
// such a name.
TEST(OutputGuard, ARerunIntoAProcessFolderLeavesNoStaleFile) {
  const fs::path dir = slampost::test::temp_dir(), out = dir / "out";
  ASSERT_EQ(cli("generate " + (dir / "map.ply").string() + " --points 400 -q").code, 0);
  spit(dir / "kf.txt", "1 0 0 0 0 0 0 1\n2 1 0 0 0 0 0 1\n3 2 0 0 0 0 0 1\n4 3 1 0 0 0 0 1\n");
  const std::string base = "process --map " + (dir / "map.ply").string() + " --keyframes " +
                           (dir / "kf.txt").string() + " --no-octomap --out " + out.string();
  const CliResult first = cli(base + " --json");
  ASSERT_EQ(first.code, 0) << first.text;
  ASSERT_TRUE(fs::exists(out / "report.html"));
  EXPECT_FALSE(contains(slurp(out / "summary.json"), "\"replaced\""));
  // An input inside the folder under a stage file's name, and a stale stage file of another run.
  fs::copy_file(dir / "map.ply", out / "stage_07_input.ply");
  spit(out / "stage_09_old.ply", "ply\n");
  spit(out / "notes.txt", "mine\n");  // not a name a run writes: left alone
  const CliResult again =
      cli("process --map " + (out / "stage_07_input.ply").string() + " --keyframes " +
          (dir / "kf.txt").string() + " --no-octomap --no-report --out " + out.string());
  ASSERT_EQ(again.code, 0) << again.text;
  EXPECT_FALSE(fs::exists(out / "report.html"));
  EXPECT_FALSE(fs::exists(out / "stage_09_old.ply"));
  EXPECT_TRUE(fs::exists(out / "stage_07_input.ply"));
  EXPECT_EQ(slurp(out / "notes.txt"), "mine\n");
  EXPECT_TRUE(contains(again.text, "held an earlier run: replaced")) << again.text;
  EXPECT_TRUE(contains(again.text, "report.html stage_09_old.ply")) << again.text;
  const auto j = nlohmann::json::parse(slurp(out / "summary.json"));
  ASSERT_TRUE(j.contains("replaced"));
  EXPECT_TRUE(j["replaced"]["earlier_run"].get<bool>());
  EXPECT_EQ(j["replaced"]["removed"],
            nlohmann::json(std::vector<std::string>{"report.html", "stage_09_old.ply"}));
}
