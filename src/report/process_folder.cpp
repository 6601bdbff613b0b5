// The process folder (process_folder.hpp): what `slampost process --out` and Python's
// process(out=...) write.
#include "slampost/report/process_folder.hpp"

#include <cstdio>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/octomap/esdf.hpp"
#include "slampost/octomap/grid.hpp"
#include "slampost/report/report.hpp"

namespace slampost::report {

namespace fs = std::filesystem;

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// The clouds: map.ply, removed.ply and, with outputs.stages, each stage's output.
void write_clouds(const fs::path& out, const pipeline::Result& r, const ProcessFolderParams& p) {
  io::WriteOptions wo;
  wo.parallel = p.parallel;
  wo.inputs = p.inputs;
  io::write_cloud(out / "map.ply", r.map, wo);
  io::write_cloud(out / "removed.ply", r.removed, wo);
  for (std::size_t i = 0; i < r.stage_clouds.size(); ++i) {
    char name[64];
    std::snprintf(name, sizeof name, "stage_%02zu_%s.ply", i + 1,
                  r.stages[i + (r.alignment ? 1 : 0)].name.c_str());
    std::string n = name;
    for (char& ch : n)
      if (ch == ':') ch = '_';
    io::write_cloud(out / n, r.stage_clouds[i], wo);
  }
}

}  // namespace

std::vector<std::string> process_folder_files(const pipeline::Config& config) {
  std::vector<std::string> v{"map.ply",  "removed.ply", "map.bt",      "map.ot",
                             "map.pgm",  "map.yaml",    "costmap.pgm", "costmap.yaml",
                             "esdf.bin", "paths.json",  "report.html", "summary.json"};
  if (config.write_stages) v.emplace_back("stage_*");
  return v;
}

nlohmann::ordered_json write_process_folder(const fs::path& out, const pipeline::Inputs& in,
                                            const pipeline::Result& r, const pipeline::Config& cfg,
                                            const ProcessFolderParams& p) {
  if (std::error_code ec; !fs::create_directories(out, ec) && ec)
    throw InputError(out.string() + ": cannot create the folder (" + ec.message() + ")");
  write_clouds(out, r, p);
  if (r.octomap) {
    r.octomap->write_bt(out / "map.bt", p.inputs);
    r.octomap->write_ot(out / "map.ot", p.inputs);
  }
  if (r.grid) octo::write_grid(*r.grid, out / "map.yaml", p.inputs);
  if (r.costmap) octo::write_costmap(*r.costmap, out / "costmap.yaml", p.inputs);
  if (r.esdf) octo::write_esdf(*r.esdf, out / "esdf.bin", p.inputs);
  const bool planned = r.raw.plans || r.final.plans;
  if (planned)
    io::write_file_atomic(out / "paths.json", pipeline::paths_json(r).dump(1) + "\n");
  else if (fs::exists(out / "paths.json"))
    fs::remove(out / "paths.json");  // an earlier run's plans are not this run's
  nlohmann::ordered_json j = pipeline::summary_json(r, cfg);
  j["input"] = p.input;
  j["outputs"] = {{"map", (out / "map.ply").string()}, {"removed", (out / "removed.ply").string()}};
  if (r.octomap)
    j["outputs"]["bt"] = (out / "map.bt").string(), j["outputs"]["ot"] = (out / "map.ot").string();
  if (r.grid) j["outputs"]["grid"] = (out / "map.yaml").string();
  if (r.costmap) j["outputs"]["costmap"] = (out / "costmap.yaml").string();
  if (r.esdf) j["outputs"]["esdf"] = (out / "esdf.bin").string();
  if (planned) j["outputs"]["paths"] = (out / "paths.json").string();
  if (p.report) j["outputs"]["report"] = (out / "report.html").string();
  j["seconds_total"] = since(p.started);
  // The summary first: a report that fails leaves it in place.
  io::write_file_atomic(out / "summary.json", j.dump(2) + "\n");
  if (p.report) {
    ReportParams rp;
    rp.parallel = p.parallel;
    const auto tr = std::chrono::steady_clock::now();
    const std::string html = process_report_html(report_data(in, r, j), rp);
    io::write_file_atomic(out / "report.html", html);
    j["seconds_report"] = since(tr);
    j["report_bytes"] = html.size();
    io::write_file_atomic(out / "summary.json", j.dump(2) + "\n");
  }
  return j;
}

}  // namespace slampost::report
