// One definition per stage (issue 49): the registry's defaults are the library's and
// docs/PIPELINE.md's, and the command-line front ends are made from it (every parameter an
// option, the same defaults, the same messages).
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>

#include "slampost/filters/outlier.hpp"
#include "slampost/filters/vslam.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/pipeline/stage.hpp"
#include "slampost/upsample/mls.hpp"
#include "test_util.hpp"

using namespace slampost;
using namespace slampost::pipeline;

namespace {

const ParamSpec& param(const StageType& t, const std::string& name) {
  for (const auto& p : t.params)
    if (p.name == name) return p;
  throw std::runtime_error(t.name + " has no " + name);
}

double number_of(const std::string& name, const std::string& type) {
  return std::get<double>(param(stage_type(type), name).fallback);
}

/// A default as PIPELINE.md writes it ("3x", "20,000,000", "\"\"", "false: ...") against the
/// registry's: the same word, or the same number (a relative 0 is written 0).
bool same_default(std::string doc, const ParamSpec& p) {
  // The first word: "2, 0..3" is 2, "simple | none | orthogonal" simple.
  for (const char* cut : {", ", " |"})
    if (const auto at = doc.find(cut); at != std::string::npos) doc.resize(at);
  while (!doc.empty() && std::isspace(static_cast<unsigned char>(doc.back()))) doc.pop_back();
  std::string reg = value_yaml(p, p.fallback);
  doc.erase(std::remove(doc.begin(), doc.end(), ','), doc.end());
  if (doc == reg) return true;
  const bool rel = !reg.empty() && reg.back() == 'x';
  if (rel) reg.pop_back();
  if (!doc.empty() && doc.back() == 'x') doc.pop_back();
  char* e1 = nullptr;
  char* e2 = nullptr;
  const double a = std::strtod(doc.c_str(), &e1), b = std::strtod(reg.c_str(), &e2);
  return !doc.empty() && *e1 == 0 && *e2 == 0 && a == b;
}

}  // namespace

TEST(StageDefaults, AreTheLibrarysWhereBothHaveOne) {
  // The drifted pair of issue 49: the radius filter's b and the upsamplers' max_points.
  EXPECT_EQ(number_of("min_neighbors", "radius"), filters::RadiusParams{}.min_neighbors);
  EXPECT_EQ(filters::RadiusParams{}.min_neighbors, 4);
  EXPECT_EQ(number_of("k", "statistical"), filters::StatisticalParams{}.k);
  EXPECT_EQ(number_of("std", "statistical"), filters::StatisticalParams{}.std_mul);
  EXPECT_EQ(number_of("min", "observations"), filters::ObservationParams{}.min_observations);
  const upsample::MlsParams mls;
  EXPECT_EQ(mls.max_output_points, 20'000'000u);
  for (const auto& t : stage_types()) {
    if (t.role != StageRole::Upsampler) continue;
    EXPECT_EQ(number_of("max_points", t.name), static_cast<double>(mls.max_output_points))
        << t.name;
    if (!t.mls) continue;  // surface and mesh have no MLS fit
    EXPECT_EQ(number_of("order", t.name), mls.order) << t.name;
    EXPECT_EQ(number_of("min_neighbors", t.name), static_cast<double>(mls.min_neighbors));
  }
}

TEST(StageDefaults, PipelineMdTableIsTheRegistry) {
  std::ifstream f(std::filesystem::path(SLAMPOST_SOURCE_DIR) / "docs" / "PIPELINE.md");
  ASSERT_TRUE(f) << "docs/PIPELINE.md";
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string doc = ss.str();
  const std::size_t table = doc.find("| stage | kind | parameters (default) |");
  ASSERT_NE(table, std::string::npos);
  const std::size_t common = doc.find("Every upsampler has", table);
  ASSERT_NE(common, std::string::npos);
  const std::string paragraph = doc.substr(common, doc.find("\n\n", common) - common);
  // `name` (default ...) or **`name`** (default ...)
  const std::regex entry("`([a-z_]+)`\\**\\s+\\(([^;:=)]*)");
  std::set<std::string> rows;
  std::istringstream lines(doc.substr(table, common - table));
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (!std::regex_search(line, m, std::regex("^\\| `([a-z-]+)` \\|"))) continue;
    const std::string name = m[1];
    SCOPED_TRACE(name);
    ASSERT_NO_THROW(stage_type(name));
    const StageType& t = stage_type(name);
    rows.insert(name);
    const std::string cells = m.suffix();
    for (auto it = std::sregex_iterator(cells.begin(), cells.end(), entry);
         it != std::sregex_iterator(); ++it) {
      const std::string p = (*it)[1], d = (*it)[2];
      ASSERT_NO_THROW(param(t, p)) << p;
      EXPECT_TRUE(same_default(d, param(t, p)))
          << p << ": PIPELINE.md says " << d << ", the registry "
          << value_yaml(param(t, p), param(t, p).fallback);
    }
    // Every parameter is documented: in the row, or (an upsampler's common ones) the paragraph.
    for (const auto& p : t.params)
      EXPECT_TRUE(cells.find("`" + p.name + "`") != std::string::npos ||
                  (t.role == StageRole::Upsampler &&
                   paragraph.find("`" + p.name + "`") != std::string::npos))
          << p.name << " is not in PIPELINE.md's table";
  }
  for (const auto& t : stage_types()) EXPECT_TRUE(rows.count(t.name)) << t.name << " has no row";
  for (auto it = std::sregex_iterator(paragraph.begin(), paragraph.end(), entry);
       it != std::sregex_iterator(); ++it) {
    const std::string p = (*it)[1], d = (*it)[2];
    EXPECT_TRUE(same_default(d, param(stage_type("voxel-grid-dilation"), p)))
        << p << ": PIPELINE.md says " << d;
  }
}

TEST(StageFrontEnds, EveryParameterIsAnOptionOfItsCommand) {
  for (const auto& t : stage_types()) {
    SCOPED_TRACE(t.name);
    std::string help;
    const std::string cmd =
        t.role == StageRole::Filter ? "filter " + t.name + " --help" : "upsample --help";
    ASSERT_EQ(test::run_cli_merged(cmd, &help), 0) << help;
    for (const auto& p : t.params) {
      std::string flag = "--" + p.name;
      std::replace(flag.begin(), flag.end(), '_', '-');
      EXPECT_EQ(help.find(flag) != std::string::npos, !p.pipeline_only) << flag;
    }
    if (t.role == StageRole::Upsampler) {
      EXPECT_NE(help.find(t.name), std::string::npos);
    }
  }
}

TEST(StageFrontEnds, TheCommandsTakeTheRegistrysDefaults) {
  const auto dir = test::temp_dir();
  const std::string in = (dir / "s.ply").string();
  std::string out;
  ASSERT_EQ(test::run_cli_merged(
                "generate " + in + " --shape sphere --points 3000 --noise 0.002 --seed 3 -q", &out),
            0)
      << out;
  // radius: min_neighbors 4 and radius 3x, as in process and the sweep (no option needed).
  ASSERT_EQ(
      test::run_cli_merged(
          "filter radius " + in + " " + (dir / "r.ply").string() + " --json 2>/dev/null", &out),
      0)
      << out;
  auto j = nlohmann::json::parse(out);
  EXPECT_EQ(j["parameters"]["min_neighbors"], 4);
  EXPECT_EQ(j["parameters"]["radius_arg"], "3x");
  // upsample: voxel-grid-dilation's 3 iterations and the 20 M max_points.
  ASSERT_EQ(test::run_cli_merged("upsample " + in + " " + (dir / "u.ply").string() +
                                     " --method voxel-grid-dilation --voxel-size 2x --json "
                                     "2>/dev/null",
                                 &out),
            0)
      << out;
  j = nlohmann::json::parse(out);
  EXPECT_EQ(j["parameters"]["iterations"], 3);
  EXPECT_EQ(j["parameters"]["search_radius_arg"], "8x");
  EXPECT_EQ(j["guard_rails"]["max_points"], 20'000'000);
  // An option of another method is refused, named.
  EXPECT_EQ(test::run_cli_merged("upsample " + in + " " + (dir / "u2.ply").string() +
                                     " --method none --voxel-size 2x",
                                 &out),
            2);
  EXPECT_NE(out.find("--voxel-size does not apply to --method none"), std::string::npos) << out;
  // process --upsample takes every upsampler of the registry.
  ASSERT_EQ(test::run_cli_merged("process --help", &out), 0);
  for (const auto& t : stage_types())
    if (t.role == StageRole::Upsampler) {
      EXPECT_NE(out.find(t.name), std::string::npos) << t.name;
    }
}
