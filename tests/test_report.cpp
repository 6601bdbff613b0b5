// The HTML report (issue 18), opened in a real browser: Debian's chromium, headless, with the
// network disabled. The page's self-test (#selftest) reports what the browser saw.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/report/report.hpp"
#include "slampost/sim/simulator.hpp"
#include "test_util.hpp"

using namespace slampost;

namespace {

std::string bytes(const std::filesystem::path& p) {
  std::ifstream f(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

/// Debian's chromium, or "" when it is not installed.
std::string chromium() {
  for (const char* c : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (std::filesystem::exists(c)) return c;
  return "";
}

std::string browser_flags() {
  // No sandbox (CI runs as root); WebGL through SwiftShader; every host name unresolvable.
  return " --headless=new --no-sandbox --use-gl=swiftshader --enable-unsafe-swiftshader"
         " --host-resolver-rules=\"MAP * ~NOTFOUND\" --virtual-time-budget=30000"
         " --window-size=1400,1000";
}

/// Opens `page` with #selftest and returns the JSON the page wrote (null when none).
nlohmann::json selftest(const std::filesystem::path& page) {
  const auto dom = page.parent_path() / (page.stem().string() + ".dom.html");
  const std::string cmd = "timeout 180 " + chromium() + browser_flags() + " --dump-dom \"file://" +
                          page.string() + "#selftest\" > \"" + dom.string() + "\" 2>/dev/null";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const std::string d = bytes(dom);
  const std::string tag = "<pre id=\"selftest\">";
  const auto a = d.find(tag);
  if (a == std::string::npos) return nullptr;
  const auto b = d.find("</pre>", a);
  std::string text = d.substr(a + tag.size(), b - a - tag.size());
  // The DOM dump escapes the text's HTML specials.
  for (const auto& [from, to] : {std::pair<std::string, std::string>{"&quot;", "\""},
                                 {"&lt;", "<"},
                                 {"&gt;", ">"},
                                 {"&amp;", "&"}}) {
    for (std::size_t p = 0; (p = text.find(from, p)) != std::string::npos; p += to.size())
      text.replace(p, from.size(), to);
  }
  return nlohmann::json::parse(text);
}

/// A screenshot kept in the build folder (tests/artifacts), for a person to look at.
void screenshot(const std::filesystem::path& page, const std::string& name) {
  const auto dir = std::filesystem::path(SLAMPOST_ARTIFACTS_DIR);
  std::filesystem::create_directories(dir);
  const std::string cmd = "timeout 180 " + chromium() + browser_flags() +
                          " --window-size=1400,3000 --screenshot=\"" + (dir / name).string() +
                          "\" \"file://" + page.string() + "\" >/dev/null 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_GT(std::filesystem::file_size(dir / name), 10'000u);
}

void expect_clean(const nlohmann::json& s, const std::string& what, std::size_t images) {
  ASSERT_FALSE(s.is_null()) << what << ": the page wrote no self-test (its script did not run)";
  EXPECT_TRUE(s["errors"].empty()) << what << ": " << s["errors"];
  EXPECT_TRUE(s["blocked"].empty()) << what << ": " << s["blocked"];
  EXPECT_GT(s["viewer_share"].get<double>(), 0.01) << what << ": the 3D viewer is empty";
  // F-score against tau, points after each stage, the APE over time, plans, false obstacles
  EXPECT_EQ(s["charts"].get<int>(), 5) << what;
  EXPECT_EQ(s["images"].get<std::size_t>(), images) << what;
  EXPECT_EQ(s["images_decoded"].get<std::size_t>(), images) << what;
  EXPECT_GT(s["metrics_rows"].get<int>(), 10) << what;
  EXPECT_GT(s["stage_rows"].get<int>(), 5) << what;
}

}  // namespace

TEST(Report, ProcessReportOpensInChromiumWithoutErrorsOrRequests) {
  if (chromium().empty())
    GTEST_SKIP() << "chromium not installed (scripts/install-deps installs it)";
  const auto dir = test::temp_dir();
  sim::SimParams p = sim::preset("lab-flight");
  p.seed = 3;
  sim::write_sim_outputs(dir / "sim", sim::simulate(p));
  const std::string cmd = "process --map " + (dir / "sim" / "map.ply").string() + " --keyframes " +
                          (dir / "sim" / "keyframes.txt").string() + " --gt " +
                          (dir / "sim" / "groundtruth_trajectory.txt").string() + " --reference " +
                          (dir / "sim" / "reference.ply").string() + " -q --out " +
                          (dir / "out").string();
  std::string out;
  ASSERT_EQ(test::run_cli_merged(cmd, &out), 0) << out;
  const auto page = dir / "out" / "report.html";
  ASSERT_TRUE(std::filesystem::exists(page));
  const auto size = std::filesystem::file_size(page);
  EXPECT_LT(size, 20'000'000u);
  // Offline by construction: no URL to fetch anything from, a policy that forbids it.
  const std::string html = bytes(page);
  EXPECT_NE(html.find("default-src 'none'"), std::string::npos);
  // Four renders (raw, final top, final perspective, accuracy), the OctoMap slice and the ESDF's.
  expect_clean(selftest(page), "process report", 6);
  screenshot(page, "process_report.png");

  // `slampost report DIR` makes it again from the folder.
  ASSERT_EQ(
      test::run_cli_merged(
          "report " + (dir / "out").string() + " -q -o " + (dir / "again.html").string(), &out),
      0)
      << out;
  expect_clean(selftest(dir / "again.html"), "report DIR", 6);

  // The self-test can fail: a request and a script error, added to the page, are seen.
  std::string bad = html;
  const auto end = bad.rfind("</body>");
  bad.insert(end, "<img src=\"http://example.invalid/x.png\"><script>no_such_function();</script>");
  io::write_file_atomic(dir / "bad.html", bad);
  const auto s = selftest(dir / "bad.html");
  ASSERT_FALSE(s.is_null());
  EXPECT_FALSE(s["blocked"].empty());
  EXPECT_FALSE(s["errors"].empty());
}

TEST(Report, FromDirNotesWhatIsGoneAndRefusesAFolderWithoutSummary) {
  const auto dir = test::temp_dir();
  EXPECT_THROW(report::report_data_from_dir(dir), InputError);
  // A run whose input map is gone: the report leaves the raw map out with a note.
  sim::SimParams p = sim::preset("lab-flight");
  p.seed = 3;
  sim::write_sim_outputs(dir / "sim", sim::simulate(p));
  std::string out;
  ASSERT_EQ(test::run_cli_merged("process --map " + (dir / "sim" / "map.ply").string() +
                                     " --keyframes " + (dir / "sim" / "keyframes.txt").string() +
                                     " --no-report --plans 0 -q --out " + (dir / "out").string(),
                                 &out),
            0)
      << out;
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "report.html"));
  std::filesystem::remove(dir / "sim" / "map.ply");
  const report::ProcessReportData d = report::report_data_from_dir(dir / "out");
  EXPECT_FALSE(d.raw);
  ASSERT_EQ(d.notes.size(), 1u);
  EXPECT_NE(d.notes[0].find("is gone"), std::string::npos) << d.notes[0];
  EXPECT_FALSE(d.final.empty());
  EXPECT_FALSE(d.trajectory.empty());  // the keyframes the summary names
  const std::string html = report::process_report_html(d);
  EXPECT_NE(html.find("is gone"), std::string::npos);
  // The viewer's cap thins every cloud by one stride.
  report::ReportParams rp;
  rp.max_viewer_points = 1000;
  const std::string small = report::process_report_html(d, rp);
  EXPECT_LT(small.size(), html.size());
  rp.max_viewer_points = 0;
  EXPECT_THROW(report::process_report_html(d, rp), ParameterError);
}

TEST(Report, SweepReportOpensInChromiumWithTheTableParetoFrontAndPlots) {
  if (chromium().empty())
    GTEST_SKIP() << "chromium not installed (scripts/install-deps installs it)";
  const auto dir = test::temp_dir();
  std::string out;
  for (const std::string g :
       {"map.ply --shape planes --points 1500 --noise 0.01 --outliers 0.06 --seed 3",
        "map2.ply --shape sphere --points 1000 --noise 0.01 --outliers 0.05 --seed 5",
        "ref.ply --shape planes --points 12000 --noise 0 --outliers 0 --seed 4",
        "ref2.ply --shape sphere --points 8000 --noise 0 --outliers 0 --seed 6"})
    ASSERT_EQ(test::run_cli_merged("generate " + (dir / "").string() + g + " -q", &out), 0) << out;
  io::write_file_atomic(dir / "sweep.yaml",
                        "datasets:\n  - {map: map.ply, reference: ref.ply}\n"
                        "  - {map: map2.ply, reference: ref2.ply}\n"
                        "chain:\n  - one-of:\n      - none\n"
                        "      - statistical: {k: [8, 20], std: {from: 0.5, to: 3.0, step: 0.5}}\n"
                        "  - one-of:\n      - none\n"
                        "      - voxel-grid-dilation: {search_radius: 6x, voxel_size: 1x, "
                        "iterations: 1}\n"
                        "evaluate: {tau: [0.02, 0.05]}\n");
  ASSERT_EQ(
      test::run_cli_merged(
          "sweep " + (dir / "sweep.yaml").string() + " -q --out " + (dir / "sw").string(), &out),
      0)
      << out;
  const auto page = dir / "sw" / "report.html";
  ASSERT_TRUE(std::filesystem::exists(page));
  const auto s = selftest(page);
  ASSERT_FALSE(s.is_null()) << "the sweep page wrote no self-test";
  EXPECT_TRUE(s["errors"].empty()) << s["errors"];
  EXPECT_TRUE(s["blocked"].empty()) << s["blocked"];
  EXPECT_EQ(s["charts"].get<int>(), 3);
  EXPECT_GE(s["best_rows"].get<int>(), 4);     // header, raw map, a filter, best ...
  EXPECT_EQ(s["dataset_rows"].get<int>(), 3);  // header and two datasets
  // The page names the combinations for the hover (11 filter choices x 2 upsamplers).
  const std::string html = bytes(page);
  EXPECT_NE(html.find("statistical ("), std::string::npos);
  screenshot(page, "sweep_report.png");
  // `slampost report` tells a sweep folder from a process folder and makes the same page.
  ASSERT_EQ(
      test::run_cli_merged(
          "report " + (dir / "sw").string() + " -q -o " + (dir / "again.html").string(), &out),
      0)
      << out;
  EXPECT_EQ(bytes(dir / "again.html"), html);
  EXPECT_THROW(report::sweep_report_html({}, nlohmann::ordered_json::object()), InputError);
}

TEST(Report, NoTextOfTheDataCanEndItsScriptOrForgeABlob) {
  // Notes and summary strings that would close the data's script element, open a comment in
  // it, or look like the page's own placeholders: the data block holds no "<" and reads back
  // exactly.
  report::ProcessReportData d;
  d.final.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 1}};
  d.notes = {"</script><script>alert(1)</script>",
             "<!--<script>",
             "\"\\u0001blob-0\\u0001\"",
             std::string("\x01") + "blob-7\x01",
             "@@slampost-blob-0@@",
             std::string("{\"\x01") + "blob\":0}"};
  d.summary = {
      {"config", "</SCRIPT>"}, {"stages", nlohmann::ordered_json::array()}, {"warnings", {"<!--"}}};
  const std::string html = report::process_report_html(d);
  const std::string open = "<script type=\"application/json\" id=\"data\">";
  const auto a = html.find(open) + open.size();
  const auto b = html.find("</script>", a);
  const std::string block = html.substr(a, b - a);
  EXPECT_EQ(block.find('<'), std::string::npos);
  const auto j = nlohmann::json::parse(block);
  EXPECT_EQ(j["notes"].get<std::vector<std::string>>(), d.notes);
  EXPECT_EQ(j["summary"]["config"], "</SCRIPT>");
  // The clouds' data survived the placeholders around them.
  EXPECT_EQ(j["clouds"][0]["name"], "final");
  EXPECT_EQ(j["clouds"][0]["shown"].get<int>(), 3);
  EXPECT_EQ(j["clouds"][0]["q"].get<std::string>().size(), 24u);  // 18 bytes in base64
}

TEST(Report, FromDirReadsRelativeInputsWithTheirFormatsAgainFromAnywhere) {
  // process runs in the data's folder with relative paths and a KITTI ground truth with a times
  // file; report_data_from_dir, called from elsewhere, finds every input and aligns the raw map
  // as the run did.
  const auto dir = test::temp_dir();
  sim::SimParams p = sim::preset("lab-flight");
  p.seed = 3;
  const sim::SimResult sr = sim::simulate(p);
  sim::write_sim_outputs(dir / "sim", sr);
  const Trajectory& gt = sr.groundtruth;
  std::string times;
  for (const double t : gt.stamps) times += std::to_string(t) + "\n";
  io::write_file_atomic(dir / "times.txt", times);
  io::write_trajectory(dir / "gt.txt", gt, io::TrajectoryFormat::Kitti);
  const std::string cmd = "cd " + dir.string() + " && " + SLAMPOST_CLI +
                          " process --map sim/map.ply --keyframes sim/keyframes.txt --gt gt.txt"
                          " --gt-format kitti --gt-times times.txt --plans 0 --no-report -q"
                          " --out out";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const report::ProcessReportData d = report::report_data_from_dir(dir / "out");
  EXPECT_TRUE(d.notes.empty()) << d.notes.front();
  ASSERT_TRUE(d.raw);
  EXPECT_EQ(d.trajectory.size(), gt.size());
  EXPECT_TRUE(d.trajectory.has_stamps());  // read with its times file
  // The raw map as the pipeline aligns it.
  pipeline::Inputs in;
  in.map = io::read_cloud(dir / "sim" / "map.ply").cloud;
  in.keyframes = io::read_trajectory(dir / "sim" / "keyframes.txt").trajectory;
  io::TrajectoryReadOptions o;
  o.format = io::TrajectoryFormat::Kitti;
  o.kitti_times = dir / "times.txt";
  in.groundtruth = io::read_trajectory(dir / "gt.txt", o).trajectory;
  pipeline::Config cfg = pipeline::default_config();
  cfg.planner.pairs = 0;
  const pipeline::Result r = pipeline::run(in, cfg);
  ASSERT_EQ(d.raw->size(), r.raw_map.size());
  double worst = 0;
  for (std::size_t i = 0; i < r.raw_map.size(); ++i)
    worst =
        std::max(worst, static_cast<double>((d.raw->positions[i] - r.raw_map.positions[i]).norm()));
  EXPECT_LT(worst, 1e-5);
}

// The first panel shows what its caption says: the raw map in grey and the removed points in red
// over it. A floor under a ceiling seen from the top: the ceiling hides the floor, and the
// removed points (a sparse grid on the floor, raw points as well) still show, each as its own
// 3 x 3 splat of red; the final-map panel shows them too.
TEST(Report, FirstPanelShowsTheRemovedPointsInRed) {
  report::ProcessReportData d;
  PointCloud raw;
  for (int i = 0; i <= 200; ++i)
    for (int j = 0; j <= 150; ++j)
      for (float z : {0.0f, 2.5f}) raw.positions.emplace_back(0.05f * i, 0.05f * j, z);
  for (int i = 2; i <= 18; ++i)
    for (int j = 2; j <= 13; ++j) d.removed.positions.emplace_back(0.5f * i, 0.5f * j, 0.0f);
  d.final = raw;
  d.raw = raw;
  const std::vector<report::Panel> panels = report::process_report_renders(d);
  ASSERT_GE(panels.size(), 2u);
  auto red = [](const render::Image& im) {
    std::size_t n = 0;
    for (std::size_t i = 0; i + 2 < im.rgb.size(); i += 3)
      n += im.rgb[i] == 220 && im.rgb[i + 1] == 30 && im.rgb[i + 2] == 30;
    return n;
  };
  EXPECT_NE(panels[0].title.find("removed (red)"), std::string::npos) << panels[0].title;
  EXPECT_EQ(red(panels[0].image), 9 * d.removed.size());
  EXPECT_NE(panels[1].title.find("removed points red"), std::string::npos) << panels[1].title;
  EXPECT_EQ(red(panels[1].image), 9 * d.removed.size());
}

// A mesh stage's surface is in the viewer (every triangle of mesh.ply), from the run and from
// the folder again; without it the viewer has none.
TEST(Report, TheViewerShowsTheMeshStagesSurface) {
  if (chromium().empty())
    GTEST_SKIP() << "chromium not installed (scripts/install-deps installs it)";
  const auto dir = test::temp_dir();
  sim::SimParams p = sim::preset("fr2-desk");
  p.seed = 2;
  sim::write_sim_outputs(dir / "sim", sim::simulate(p));
  std::string out;
  ASSERT_EQ(
      test::run_cli_merged("process --map " + (dir / "sim" / "map.ply").string() + " --keyframes " +
                               (dir / "sim" / "keyframes.txt").string() +
                               " --upsample mesh --plans 0 -q --out " + (dir / "out").string(),
                           &out),
      0)
      << out;
  const std::size_t faces = io::read_mesh(dir / "out" / "mesh.ply").mesh.triangles.size();
  EXPECT_GT(faces, 1000u);
  const auto s = selftest(dir / "out" / "report.html");
  ASSERT_FALSE(s.is_null());
  EXPECT_TRUE(s["errors"].empty()) << s["errors"];
  EXPECT_EQ(s["mesh_triangles"].get<std::size_t>(), faces);
  EXPECT_GT(s["viewer_share"].get<double>(), 0.01);
  ASSERT_EQ(
      test::run_cli_merged(
          "report " + (dir / "out").string() + " -q -o " + (dir / "again.html").string(), &out),
      0)
      << out;
  EXPECT_EQ(selftest(dir / "again.html")["mesh_triangles"].get<std::size_t>(), faces);
  ASSERT_EQ(
      test::run_cli_merged("process --map " + (dir / "sim" / "map.ply").string() +
                               " --no-upsample --plans 0 -q --out " + (dir / "plain").string(),
                           &out),
      0)
      << out;
  EXPECT_EQ(selftest(dir / "plain" / "report.html")["mesh_triangles"].get<std::size_t>(), 0u);
}
