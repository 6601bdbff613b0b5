// The report's data from a `process` output folder (`slampost report DIR`).
#include <Eigen/Geometry>

#include "slampost/align/align.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/report/report.hpp"

namespace slampost::report {

namespace {

using json = nlohmann::ordered_json;

/// The summary's alignment (estimate -> ground truth), identity when there is none.
struct Transform {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1.0;
  Eigen::Vector3d axis_scale = Eigen::Vector3d::Ones();
  Eigen::Vector3d apply(const Eigen::Vector3d& p) const {
    return axis_scale.cwiseProduct(scale * (rotation * p)) + translation;
  }
};

Transform transform_of(const json& s) {
  Transform t;
  if (!s.contains("alignment")) return t;
  const json& a = s["alignment"];
  if (!a.contains("rotation") || !a.contains("translation"))
    throw InputError(
        "summary.json: the alignment has no rotation and translation (written by "
        "an older slampost: run process again)");
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) t.rotation(i, k) = a["rotation"].at(i).at(k).get<double>();
    t.translation[i] = a["translation"].at(i).get<double>();
  }
  t.scale = a.at("scale").get<double>();
  if (a.contains("axis_scale"))
    for (int i = 0; i < 3; ++i) t.axis_scale[i] = a["axis_scale"].at(i).get<double>();
  return t;
}

/// f() on the summary's values: a value of the wrong type or out of its range (a bad "up") is
/// an InputError naming summary.json.
template <class F>
auto from_summary(const std::filesystem::path& summary, F f) {
  try {
    return f();
  } catch (const json::exception& e) {
    throw InputError(summary.string() + ": " + e.what());
  } catch (const ParameterError& e) {
    throw InputError(summary.string() + ": " + e.what());
  }
}

std::string input_of(const json& s, const char* key) {
  return s.contains("input") && s["input"].contains(key) ? s["input"][key].get<std::string>()
                                                         : std::string();
}

/// The APE over time again from the keyframes (brought into the ground truth's frame by the
/// summary's alignment) and the ground truth in d.trajectory, associated as `process` does by
/// default; left out with a note when that association gives other pairs than the summary's
/// (an alignment section of the configuration with its own t_max_diff or t_offset).
template <class Read>
void ape_again(ProcessReportData& d, Read read_as, const std::string& keyframes, const Transform& t,
               const json& s) {
  if (keyframes.empty() || !s.contains("alignment") || !s["alignment"].contains("pairs")) return;
  Trajectory est = read_as("keyframes_file", keyframes);
  for (auto& q : est.positions) q = t.apply(q);
  const align::Association a = align::associate(d.trajectory, est);
  if (a.size() != s["alignment"]["pairs"].get<std::size_t>()) {
    d.notes.push_back("the APE over time is not shown: the keyframes pair with the ground truth " +
                      std::to_string(a.size()) + " times by default, the run's alignment " +
                      std::to_string(s["alignment"]["pairs"].get<std::size_t>()) + " times");
    return;
  }
  fill_ape_series(d.trajectory, est, a, d);
}

}  // namespace

ProcessReportData report_data_from_dir(const std::filesystem::path& dir, const Parallel& parallel) {
  const auto summary_path = dir / "summary.json";
  if (!std::filesystem::exists(summary_path))
    throw InputError(dir.string() + ": no summary.json (not a `slampost process` output folder)");
  ProcessReportData d;
  try {
    d.summary = json::parse(io::read_file(summary_path));
  } catch (const json::exception& e) {
    throw InputError(summary_path.string() + ": not valid JSON (" + e.what() + ")");
  }
  const json& s = d.summary;
  const Transform t = from_summary(summary_path, [&] { return transform_of(s); });
  const io::ReadOptions ro{io::CloudFormat::Auto, parallel};
  if (s.contains("up"))
    d.up =
        from_summary(summary_path, [&] { return up_axis_from_string(s["up"].get<std::string>()); });
  for (const char* f : {"map.ply", "removed.ply"})
    if (!std::filesystem::exists(dir / f)) throw InputError((dir / f).string() + ": missing");
  d.final = io::read_cloud(dir / "map.ply", ro).cloud;
  d.removed = io::read_cloud(dir / "removed.ply", ro).cloud;
  if (std::filesystem::exists(dir / "mesh.ply")) d.mesh = io::read_mesh(dir / "mesh.ply", ro).mesh;
  auto optional_input = [&](const char* key, const char* what) -> std::string {
    const std::string p = input_of(s, key);
    if (p.empty()) return p;
    if (!std::filesystem::exists(p)) {
      d.notes.push_back(std::string(what) + " " + p + " is gone: not shown");
      return {};
    }
    return p;
  };
  if (const std::string m = optional_input("map", "the input map"); !m.empty()) {
    PointCloud raw = io::read_cloud(m, ro).cloud;
    for (auto& q : raw.positions) q = t.apply(q.cast<double>()).cast<float>();
    d.raw = std::move(raw);
  }
  // The trajectory as `process` read it: its format and times file, as the summary records.
  auto read_as = [&](const char* key, const std::string& file) {
    io::TrajectoryReadOptions o;
    const std::string fk = std::string(key) + "_format", tk = std::string(key) + "_times";
    if (s["input"].contains(fk) && s["input"][fk] == "model")  // a sparse model's keyframes
      return io::read_sparse_model(file).keyframes;
    if (s["input"].contains(fk))
      o.format = io::trajectory_format_from_string(s["input"][fk].get<std::string>());
    if (s["input"].contains(tk)) o.kitti_times = s["input"][tk].get<std::string>();
    return io::read_trajectory(file, o).trajectory;
  };
  try {
    if (const std::string g = optional_input("groundtruth", "the ground truth"); !g.empty()) {
      d.trajectory = read_as("groundtruth", g);
      ape_again(d, read_as, optional_input("keyframes_file", "the keyframes"), t, s);
    } else if (const std::string k = optional_input("keyframes_file", "the keyframes");
               !k.empty()) {
      d.trajectory = read_as("keyframes_file", k);
      for (auto& q : d.trajectory.positions) q = t.apply(q);
    }
  } catch (const Error& e) {
    d.notes.push_back(std::string("the trajectory could not be read again (") + e.what() +
                      "): not drawn");
    d.trajectory = {};
  }
  if (const std::string r = optional_input("reference", "the reference"); !r.empty()) {
    const TriangleMesh ref = io::read_mesh(r, ro).mesh;
    metrics::EvalParams ep;
    ep.parallel = parallel;
    if (!d.final.empty()) d.final_accuracy = metrics::evaluate(d.final, ref, ep).accuracy;
  }
  if (std::filesystem::exists(dir / "esdf.bin")) {
    double radius = 0;
    if (s.contains("final") && s["final"].contains("planning") &&
        s["final"]["planning"].contains("robot"))
      radius = s["final"]["planning"]["robot"].value("radius", 0.0);
    esdf_slice(octo::read_esdf(dir / "esdf.bin"), d.trajectory, d.up, radius, d);
  }
  if (std::filesystem::exists(dir / "map.bt")) {
    const octo::OccupancyMap map = octo::OccupancyMap::read(dir / "map.bt");
    d.slice = report_slice(map, d.trajectory, d.up, &d.slice_height);
    if (s.contains("final") && s["final"].contains("grid")) {
      const octo::GridParams gp = from_summary(summary_path, [&] {
        const json& g = s["final"]["grid"];
        octo::GridParams p;
        p.up = up_axis_from_string(g.at("up").get<std::string>());
        p.band_min = g.at("band").at(0).get<double>();
        p.band_max = g.at("band").at(1).get<double>();
        p.inflation = g.at("inflation").get<double>();
        return p;
      });
      d.grid = octo::project_grid(map, gp);
      if (s["final"].contains("costmap")) {
        const octo::CostmapParams cp = from_summary(summary_path, [&] {
          const json& c = s["final"]["costmap"];
          return octo::CostmapParams{c.at("inscribed_radius").get<double>(),
                                     c.at("inflation_radius").get<double>(),
                                     c.at("cost_scaling_factor").get<double>()};
        });
        octo::GridParams plain = gp;
        plain.inflation = 0;
        d.costmap =
            octo::inflate_costmap(gp.inflation > 0 ? octo::project_grid(map, plain) : *d.grid, cp);
      }
    }
  }
  return d;
}

std::vector<std::filesystem::path> report_inputs(const std::filesystem::path& dir) {
  if (is_sweep_dir(dir)) return {dir / "results.json", dir / "summary.json"};
  std::vector<std::filesystem::path> v{dir / "summary.json", dir / "map.ply", dir / "removed.ply",
                                       dir / "mesh.ply", dir / "map.bt"};
  try {
    const json s = json::parse(io::read_file(dir / "summary.json"));
    if (s.contains("input") && s["input"].is_object())
      for (const auto& [key, value] : s["input"].items())
        if (value.is_string() && !key.ends_with("_format"))
          v.emplace_back(value.get<std::string>());
  } catch (const std::exception&) {
    // Read again (and refused with the file's name) by report_data_from_dir.
  }
  return v;
}

}  // namespace slampost::report
