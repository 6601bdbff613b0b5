// The process folder (process_folder.hpp): what `slampost process --out` and Python's
// process(out=...) write.
#include "slampost/report/process_folder.hpp"

#include <algorithm>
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

/// stage_NN_<name>.ply of the i-th stage cloud (':' of a name written '_').
std::string stage_file(const pipeline::Result& r, std::size_t i) {
  char name[64];
  std::snprintf(name, sizeof name, "stage_%02zu_%s.ply", i + 1,
                r.stages[i + (r.alignment ? 1 : 0)].name.c_str());
  std::string n = name;
  for (char& ch : n)
    if (ch == ':') ch = '_';
  return n;
}

/// The clouds: map.ply, removed.ply and, with outputs.stages, each stage's output.
void write_clouds(const fs::path& out, const pipeline::Result& r, const ProcessFolderParams& p) {
  io::WriteOptions wo;
  wo.parallel = p.parallel;
  wo.inputs = p.inputs;
  io::write_cloud(out / "map.ply", r.map, wo);
  io::write_cloud(out / "removed.ply", r.removed, wo);
  if (r.mesh) io::write_mesh(out / "mesh.ply", *r.mesh, wo);
  for (std::size_t i = 0; i < r.stage_clouds.size(); ++i)
    io::write_cloud(out / stage_file(r, i), r.stage_clouds[i], wo);
}

/// The files of process_folder_files that an earlier run left in `out` and this run does not
/// write (`written`), inputs excluded: removed so that the folder holds one run only.
std::vector<std::string> stale_files(const fs::path& out, const std::vector<std::string>& owned,
                                     const std::vector<std::string>& written,
                                     const std::vector<fs::path>& inputs) {
  std::vector<std::string> stale;
  std::error_code ec;
  if (!fs::is_directory(out, ec)) return stale;
  auto is_input = [&](const fs::path& f) {
    for (const auto& i : inputs)
      if (fs::equivalent(f, i, ec)) return true;
    return false;
  };
  for (const auto& e : fs::directory_iterator(out, ec)) {
    const std::string n = e.path().filename().string();
    const bool stage = n.rfind("stage_", 0) == 0 && e.path().extension() == ".ply";
    const bool ours = stage || std::find(owned.begin(), owned.end(), n) != owned.end();
    if (ours && e.is_regular_file(ec) &&
        std::find(written.begin(), written.end(), n) == written.end() && !is_input(e.path()))
      stale.push_back(n);
  }
  std::sort(stale.begin(), stale.end());
  return stale;
}

std::vector<std::string> files_written(const pipeline::Result& r, const ProcessFolderParams& p) {
  std::vector<std::string> w{"map.ply", "removed.ply", "summary.json"};
  if (r.mesh) w.emplace_back("mesh.ply");
  for (std::size_t i = 0; i < r.stage_clouds.size(); ++i) w.push_back(stage_file(r, i));
  if (r.octomap) w.insert(w.end(), {"map.bt", "map.ot"});
  if (r.grid) w.insert(w.end(), {"map.pgm", "map.yaml"});
  if (r.costmap) w.insert(w.end(), {"costmap.pgm", "costmap.yaml"});
  if (r.esdf) w.emplace_back("esdf.bin");
  if (r.raw.plans || r.final.plans) w.emplace_back("paths.json");
  if (p.report) w.emplace_back("report.html");
  return w;
}

}  // namespace

std::vector<std::string> process_folder_files(const pipeline::Config& config) {
  std::vector<std::string> v{"map.ply",    "removed.ply", "mesh.ply",    "map.bt",       "map.ot",
                             "map.pgm",    "map.yaml",    "costmap.pgm", "costmap.yaml", "esdf.bin",
                             "paths.json", "report.html", "summary.json"};
  if (config.write_stages) v.emplace_back("stage_*");
  return v;
}

nlohmann::ordered_json write_process_folder(const fs::path& out, const pipeline::Inputs& in,
                                            const pipeline::Result& r, const pipeline::Config& cfg,
                                            const ProcessFolderParams& p) {
  const bool earlier = fs::exists(out / "summary.json");
  const std::vector<std::string> stale =
      stale_files(out, process_folder_files(cfg), files_written(r, p), p.inputs);
  if (std::error_code ec; !fs::create_directories(out, ec) && ec)
    throw InputError(out.string() + ": cannot create the folder (" + ec.message() + ")");
  for (const auto& n : stale) fs::remove(out / n);  // an earlier run's, not this run's
  write_clouds(out, r, p);
  if (r.octomap) {
    r.octomap->write_bt(out / "map.bt", p.inputs);
    r.octomap->write_ot(out / "map.ot", p.inputs);
  }
  if (r.grid) octo::write_grid(*r.grid, out / "map.yaml", p.inputs);
  if (r.costmap) octo::write_costmap(*r.costmap, out / "costmap.yaml", p.inputs);
  if (r.esdf) octo::write_esdf(*r.esdf, out / "esdf.bin", p.inputs);
  const bool planned = r.raw.plans || r.final.plans;
  if (planned) io::write_file_atomic(out / "paths.json", pipeline::paths_json(r).dump(1) + "\n");
  nlohmann::ordered_json j = pipeline::summary_json(r, cfg);
  j["input"] = p.input;
  j["outputs"] = {{"map", (out / "map.ply").string()}, {"removed", (out / "removed.ply").string()}};
  if (r.mesh) j["outputs"]["mesh"] = (out / "mesh.ply").string();
  if (r.octomap)
    j["outputs"]["bt"] = (out / "map.bt").string(), j["outputs"]["ot"] = (out / "map.ot").string();
  if (r.grid) j["outputs"]["grid"] = (out / "map.yaml").string();
  if (r.costmap) j["outputs"]["costmap"] = (out / "costmap.yaml").string();
  if (r.esdf) j["outputs"]["esdf"] = (out / "esdf.bin").string();
  if (planned) j["outputs"]["paths"] = (out / "paths.json").string();
  if (p.report) j["outputs"]["report"] = (out / "report.html").string();
  if (earlier || !stale.empty()) j["replaced"] = {{"earlier_run", earlier}, {"removed", stale}};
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
