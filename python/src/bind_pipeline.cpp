// simulate, process and sweep from Python: the same configuration schema and messages as the
// YAML files of `slampost process --config` and `slampost sweep`.
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <optional>

#include "bindings.hpp"
#include "convert.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/file.hpp"
#include "slampost/pipeline/pipeline.hpp"
#include "slampost/report/process_folder.hpp"
#include "slampost/sim/simulator.hpp"
#include "slampost/sweep/distributed.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::py {

namespace {

using namespace pybind11::literals;

/// A configuration argument: None (the defaults), a dict (the YAML file's schema) or YAML text.
/// Its text and the name messages use for it.
std::pair<std::string, std::string> config_text(const pyb::handle& cfg, const char* what) {
  if (pyb::isinstance<pyb::str>(cfg))
    return {cfg.cast<std::string>(), std::string("<") + what + " text>"};
  if (pyb::isinstance<pyb::dict>(cfg))
    return {to_json_text(cfg), std::string("<") + what + " dict>"};
  throw ParameterError(std::string(what) + ": expected a dict (the YAML schema) or YAML text");
}

PointCloud map_arg(const pyb::handle& obj) {
  if (is_path(obj)) {
    const auto p = path_arg(obj);
    pyb::gil_scoped_release nogil;
    return io::read_cloud(p).cloud;
  }
  PointCloud holder;
  const PointCloud& c = cloud_arg(obj, holder, "map");
  return &c == &holder ? std::move(holder) : c;
}

/// A read-only property that returns the member `M` of `C` as a view tied to its owner.
template <typename C, typename M>
auto member(M C::*field) {
  return [field](pyb::object self) {
    return pyb::cast(&(self.cast<C&>().*field), pyb::return_value_policy::reference_internal, self);
  };
}

/// A camera argument: a dict with the camera file's keys (an argument: its problems are
/// ParameterErrors, as a configuration dict's), or a camera file's path (input: InputError).
PinholeCamera camera_arg(const pyb::object& obj) {
  if (!pyb::isinstance<pyb::dict>(obj)) return pipeline::read_camera(path_arg(obj));
  try {
    return pipeline::parse_camera(to_json_text(obj), "camera");
  } catch (const InputError& e) {
    throw ParameterError(e.what());
  }
}

/// A process run's result and the configuration it ran with (summary_json needs both).
struct ProcessRun {
  pipeline::Result r;
  pipeline::Config cfg;
};

void bind_simulate(pyb::module_& m) {
  pyb::class_<sim::SimResult>(m, "SimResult", R"doc(
A simulated sparse vSLAM map with exact ground truth (slampost simulate): map (map frame,
attributes is_outlier, observations, first_keyframe), keyframes (map frame), groundtruth (every
frame, world, metres), estimated, keyframes_gt, reference / reference_full (dense surface samples,
world), scenario (dict, as scenario.json). write(folder) writes the files `simulate` writes.)doc")
      .def_property_readonly("map", member(&sim::SimResult::map))
      .def_property_readonly("keyframes", member(&sim::SimResult::keyframes))
      .def_property_readonly("keyframes_gt", member(&sim::SimResult::keyframes_gt))
      .def_property_readonly("groundtruth", member(&sim::SimResult::groundtruth))
      .def_property_readonly("estimated", member(&sim::SimResult::estimated))
      .def_property_readonly("reference", member(&sim::SimResult::reference))
      .def_property_readonly("reference_full", member(&sim::SimResult::reference_full))
      .def_property_readonly(
          "scenario", [](const sim::SimResult& r) { return json_loads(sim::scenario_json(r)); })
      .def(
          "write",
          [](const sim::SimResult& r, const pyb::object& folder) {
            const auto p = path_arg(folder);
            pyb::gil_scoped_release nogil;
            return sim::write_sim_outputs(p, r);
          },
          "folder"_a,
          "Writes map.ply, keyframes.txt, ..., scenario.json into folder (created); returns the "
          "paths")
      .def("__repr__", [](const sim::SimResult& r) {
        return "<slampost.SimResult " + r.params.preset + " seed " + std::to_string(r.params.seed) +
               ": " + std::to_string(r.map.size()) + " points, " +
               std::to_string(r.keyframes.size()) + " keyframes>";
      });
  m.def("presets", &sim::preset_names, "The simulator's preset names");
  m.def(
      "simulate",
      [](const std::string& preset, std::uint64_t seed, std::uint64_t segment, bool obstacles,
         int threads) {
        sim::SimParams p = sim::preset(preset);
        p.seed = seed;
        p.segment = segment;
        p.obstacles = p.obstacles || obstacles;
        const Parallel par = parallel_of(threads);
        pyb::gil_scoped_release nogil;
        return sim::simulate(p, par);
      },
      "preset"_a = "fr2-desk", "seed"_a = 1, "segment"_a = 0, "obstacles"_a = false,
      "threads"_a = 0,
      "Simulates a preset (presets()); the same seed gives the same map on any thread count.");
}

/// ProcessResult: what `process` returns.
void bind_process_result(pyb::module_& m) {
  pyb::class_<ProcessRun>(m, "ProcessResult", R"doc(
What `process` made: map (the final cloud, in the ground truth's frame when one was given),
raw_map (the input, aligned), removed (the filters' removals, attribute removed_by_stage),
keyframes (aligned with the map), mesh_vertices / mesh_faces (the mesh upsampler's surface, else
None), octomap (OctoMap or None), summary (dict, as summary.json), paths (the planner's plans, as
paths.json), warnings.)doc")
      .def_property_readonly("map",
                             [](pyb::object s) {
                               return pyb::cast(&s.cast<ProcessRun&>().r.map,
                                                pyb::return_value_policy::reference_internal, s);
                             })
      .def_property_readonly("raw_map",
                             [](pyb::object s) {
                               return pyb::cast(&s.cast<ProcessRun&>().r.raw_map,
                                                pyb::return_value_policy::reference_internal, s);
                             })
      .def_property_readonly("removed",
                             [](pyb::object s) {
                               return pyb::cast(&s.cast<ProcessRun&>().r.removed,
                                                pyb::return_value_policy::reference_internal, s);
                             })
      .def_property_readonly("keyframes",
                             [](pyb::object s) {
                               return pyb::cast(&s.cast<ProcessRun&>().r.keyframes,
                                                pyb::return_value_policy::reference_internal, s);
                             })
      .def_property_readonly(
          "mesh_vertices",
          [](pyb::object s) { return mesh_vertices(s.cast<ProcessRun&>().r.mesh.get(), s); },
          "The mesh upsampler's surface (mesh.ply): its vertices, (N, 3) float32; else None")
      .def_property_readonly(
          "mesh_faces",
          [](pyb::object s) { return mesh_faces(s.cast<ProcessRun&>().r.mesh.get(), s); },
          "The mesh upsampler's surface: its triangles, (M, 3) uint32; else None")
      .def_property_readonly(
          "stage_clouds",
          [](pyb::object s) {
            pyb::list l;
            for (auto& c : s.cast<ProcessRun&>().r.stage_clouds)
              l.append(pyb::cast(&c, pyb::return_value_policy::reference_internal, s));
            return l;
          },
          "Every stage's output cloud (with write_stages: true in the configuration)")
      .def_property_readonly("octomap",
                             [](pyb::object s) -> pyb::object {
                               auto& r = s.cast<ProcessRun&>().r;
                               if (!r.octomap) return pyb::none();
                               return pyb::cast(r.octomap.get(),
                                                pyb::return_value_policy::reference_internal, s);
                             })
      .def_property_readonly(
          "summary",
          [](const ProcessRun& p) { return to_python(pipeline::summary_json(p.r, p.cfg)); })
      .def_property_readonly(
          "paths", [](const ProcessRun& p) { return to_python(pipeline::paths_json(p.r)); })
      .def_property_readonly("warnings", [](const ProcessRun& p) { return p.r.warnings; })
      .def(
          "to_dict",
          [](const ProcessRun& p) { return to_python(pipeline::summary_json(p.r, p.cfg)); },
          "The summary, as summary.json holds it")
      .def("__repr__", [](const ProcessRun& p) {
        return "<slampost.ProcessResult " + std::to_string(p.r.raw_map.size()) + " -> " +
               std::to_string(p.r.map.size()) + " points>";
      });
}

/// evaluate_projective: the study's deviation of a map.
void bind_evaluate_projective(pyb::module_& m) {
  m.def(
      "evaluate_projective",
      [](const pyb::object& cloud, const pyb::object& reference, const pyb::object& keyframes,
         const pyb::object& camera, double depth_tolerance, const std::string& match,
         const std::vector<double>& taus, int threads) {
        const PointCloud c = map_arg(cloud);
        const TriangleMesh ref = reference_arg(reference);
        Trajectory h;
        const Trajectory kf = trajectory_arg(keyframes, h, "keyframes");
        pipeline::EvaluateStage es;
        es.taus = taus;
        es.depth_tolerance = depth_tolerance;
        es.pixel_match = metrics::pixel_match_from_string(match);
        if (es.taus.empty()) throw ParameterError("taus: give at least one");
        const PinholeCamera cam = camera_arg(camera);
        const Parallel par = parallel_of(threads);
        metrics::ProjectiveResult r;
        {
          pyb::gil_scoped_release nogil;
          const auto pref = pipeline::projective_reference(ref, kf, cam, es, par);
          r = metrics::evaluate_projective(c, pref);
        }
        return to_python(nlohmann::ordered_json(r));
      },
      "cloud"_a, "reference"_a, "keyframes"_a, "camera"_a, "depth_tolerance"_a = 0.05,
      "match"_a = "nearest", "taus"_a = std::vector<double>{0.05}, "threads"_a = 0,
      R"doc(The study's deviation (its Algorithm 1; docs/METRICS.md): projective correspondences of
a map (in the reference's frame) with the reference seen by the keyframes (camera -> world poses)
through a pinhole camera (a dict {width, height, fx, fy, cx, cy} or a camera file's path);
match: "nearest" (per pixel the visible map point nearest in depth) or "every". A
mesh reference is sampled every min(taus) / 2. Returns a dict as `slampost eval --json`'s
"study_deviation": correspondences, matched_share, mean_abs / median_abs / rmse /
deviation_pct as [x, y, z, norm]. The deviation % is over the reference's bounding-box
diagonal.)doc");
}

void bind_process(pyb::module_& m) {
  bind_process_result(m);
  m.def(
      "default_chain",
      []() {
        pyb::list out;
        for (const pipeline::Stage& s : pipeline::default_config().chain) {
          pyb::dict params;
          const auto& spec = s.spec();
          for (std::size_t i = 0; i < spec.params.size(); ++i)
            params[pyb::str(spec.params[i].name)] = param_value(spec.params[i], s.values[i]);
          pyb::dict d;
          d["type"] = s.type;
          d["params"] = params;
          out.append(d);
        }
        return out;
      },
      "The default chain of `process`: a list of {type, params} (params with their values, "
      "lengths as map units or \"Nx\" text)");
  m.def(
      "process",
      [](const pyb::object& map, const pyb::object& keyframes, const pyb::object& groundtruth,
         const pyb::object& reference, const pyb::object& config, const pyb::object& camera,
         int threads, const pyb::object& out, bool report) {
        const auto t0 = std::chrono::steady_clock::now();
        ProcessRun run;
        if (config.is_none()) {
          run.cfg = pipeline::default_config();
        } else {
          const auto [text, source] = config_text(config, "config");
          run.cfg = pipeline::parse_config(text, source);
        }
        pipeline::validate(run.cfg);
        // With out: the folder `slampost process --out` writes, checked before any work.
        report::ProcessFolderParams fp;
        fp.started = t0;
        fp.report = report;
        const std::pair<const char*, const pyb::object*> files[] = {{"map", &map},
                                                                    {"keyframes_file", &keyframes},
                                                                    {"groundtruth", &groundtruth},
                                                                    {"reference", &reference},
                                                                    {"camera", &camera}};
        for (const auto& [key, obj] : files)
          if (!obj->is_none() && is_path(*obj)) {
            const std::filesystem::path p = path_arg(*obj);
            fp.inputs.push_back(p);
            fp.input[key] = std::filesystem::absolute(p).lexically_normal().string();
          }
        if (!out.is_none())
          io::check_output_folder(path_arg(out), report::process_folder_files(run.cfg), fp.inputs);
        pipeline::Inputs in;
        in.map = map_arg(map);
        Trajectory h;
        if (!keyframes.is_none()) in.keyframes = trajectory_arg(keyframes, h, "keyframes");
        if (!groundtruth.is_none()) in.groundtruth = trajectory_arg(groundtruth, h, "groundtruth");
        if (!reference.is_none()) in.reference = reference_arg(reference);
        if (!camera.is_none()) in.camera = camera_arg(camera);
        const Parallel par = parallel_of(threads);
        const std::optional<std::filesystem::path> dir =
            out.is_none() ? std::nullopt : std::optional(path_arg(out));
        pyb::gil_scoped_release nogil;
        run.r = pipeline::run(in, run.cfg, par);
        if (dir) {
          fp.input["points"] = in.map.size();
          fp.input["keyframes"] = in.keyframes.size();
          fp.parallel = par;
          report::write_process_folder(*dir, in, run.r, run.cfg, fp);
        }
        return run;
      },
      "map"_a, "keyframes"_a = pyb::none(), "groundtruth"_a = pyb::none(),
      "reference"_a = pyb::none(), "config"_a = pyb::none(), "camera"_a = pyb::none(),
      "threads"_a = 0, "out"_a = pyb::none(), "report"_a = true,
      R"doc(The main job, as `slampost process`: align the map to the ground truth (when given), run the
chain of stages, evaluate against the reference, build the OctoMap and check plans. config is
None (the defaults), a dict with the YAML file's schema or YAML text; it is validated with the
same messages (a dict's line numbers count in its JSON text, one key per line). map, reference:
a Cloud, an (N, 3) array or a path; keyframes, groundtruth: a Trajectory, an (N, 8) TUM array or
a path; camera (the keyframes' pinhole camera, for the study's projective deviation): a dict
{width, height, fx, fy, cx, cy} or a camera file's path. out: a folder to write what
`slampost process --out` writes there (map.ply, removed.ply, the OctoMaps, the grid, paths.json,
summary.json and, with report=True, report.html), by the same library writer; it is checked
before any work.)doc");
  bind_evaluate_projective(m);
}

void bind_sweep(pyb::module_& m) {
  m.def(
      "sweep",
      [](const pyb::object& config, const pyb::object& log, bool resume, int threads) {
        const auto [text, source] = config_text(config, "sweep config");
        const pipeline::SweepConfig cfg = pipeline::parse_sweep_config(text, source);
        const pipeline::SweepPlan plan = pipeline::make_plan(cfg);
        pipeline::DistributedParams dp;
        dp.log = path_arg(log);
        io::check_outputs(std::vector<std::filesystem::path>{dp.log},
                          pipeline::sweep_input_files(cfg));
        dp.resume = resume;
        dp.parallel = parallel_of(threads);
        pipeline::DistributedResult run;
        pipeline::SweepSummary summary;
        {
          pyb::gil_scoped_release nogil;
          const std::unique_ptr<pipeline::Transport> transport = pipeline::local_transport();
          run = pipeline::run_distributed(plan, *transport, dp);
          summary = pipeline::summarize(run.table, plan, run.counts);
        }
        pyb::dict out;
        pyb::list rows;
        for (const auto& r : run.table) rows.append(json_loads(pipeline::row_to_json(r)));
        out["rows"] = rows;
        out["summary"] = json_loads(pipeline::summary_json(summary));
        out["csv"] = pipeline::rows_csv(run.table, cfg);
        out["markdown"] = pipeline::summary_markdown(summary);
        out["resumed"] = run.resumed;
        return out;
      },
      "config"_a, "log"_a, "resume"_a = false, "threads"_a = 0,
      R"doc(A parameter sweep (the `slampost sweep` YAML schema, as a dict or YAML text): every combination
of the chain's slot choices on every dataset, scored and timed. log: the resumable row log
(rows.jsonl; resume=True continues it). Returns a dict: rows (one dict per combination, as
results.json), summary (as summary.json), csv (results.csv's text), markdown, resumed.)doc");
}

}  // namespace

void bind_pipeline(pyb::module_& m) {
  bind_simulate(m);
  bind_process(m);
  bind_sweep(m);
}

}  // namespace slampost::py
