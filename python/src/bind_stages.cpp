// The stage registry from Python: every filter and upsampler of `slampost process`, with the
// same parameters, defaults, ranges and messages (pipeline/stage.hpp).
#include <pybind11/stl.h>

#include <nlohmann/json.hpp>

#include "bindings.hpp"
#include "convert.hpp"
#include "slampost/core/error.hpp"
#include "slampost/pipeline/stage.hpp"

namespace slampost::py {

namespace {

using namespace pybind11::literals;
using pipeline::ParamSpec;
using pipeline::ParamType;
using pipeline::ParamValue;

const char* type_name(ParamType t) {
  switch (t) {
    case ParamType::Integer:
      return "integer";
    case ParamType::Number:
      return "number";
    case ParamType::Length:
      return "length";
    case ParamType::Flag:
      return "flag";
    case ParamType::Choice:
      return "choice";
    case ParamType::Text:
      return "text";
  }
  return "?";
}

/// A Python value as the parameter's type: numbers for integers and numbers, a number (map
/// units) or "Nx" text for lengths, bool for flags, str for choices and text. What does not fit
/// goes on as is, so that Stage::set gives its usual message.
/// A numpy scalar's dtype kind ('b', 'i', 'u', 'f', ...), or 0 for anything else.
char numpy_scalar_kind(const pyb::handle& v) {
  if (!pyb::hasattr(v, "dtype") || !pyb::hasattr(v, "ndim") || v.attr("ndim").cast<int>() != 0)
    return 0;
  return v.attr("dtype").attr("kind").cast<std::string>()[0];
}

ParamValue value_of(const ParamSpec& p, const pyb::handle& h, const std::string& where) {
  const pyb::object v = pyb::reinterpret_borrow<pyb::object>(h);
  const char kind = numpy_scalar_kind(v);
  const bool is_bool = pyb::isinstance<pyb::bool_>(v) || kind == 'b';
  const bool is_number =
      !is_bool && (pyb::isinstance<pyb::int_>(v) || pyb::isinstance<pyb::float_>(v) ||
                   kind == 'i' || kind == 'u' || kind == 'f');
  try {
    switch (p.type) {
      case ParamType::Integer:
      case ParamType::Number:
        if (is_number) return pyb::float_(v).cast<double>();
        break;
      case ParamType::Length:
        if (is_number) return search::Length{pyb::float_(v).cast<double>(), false};
        if (pyb::isinstance<pyb::str>(v)) {
          const std::string what = where + ": " + p.name;
          return search::parse_length(v.cast<std::string>(), what.c_str());
        }
        break;
      case ParamType::Flag:
        if (is_bool) return pyb::bool_(v).cast<bool>();
        break;
      case ParamType::Choice:
        if (pyb::isinstance<pyb::str>(v)) return v.cast<std::string>();
        break;
      case ParamType::Text:  // "auto", "off", a length: a number is its text, as in YAML
        if (pyb::isinstance<pyb::str>(v)) return v.cast<std::string>();
        if (is_number) return pyb::str(pyb::float_(v)).cast<std::string>();
        break;
    }
  } catch (const pyb::error_already_set&) {
  } catch (const pyb::cast_error&) {
  }
  throw ParameterError(where + ": " + p.name + ": expected " +
                       (p.type == ParamType::Length
                            ? "a length (a number in map units or \"Nx\")"
                            : std::string("a value of type ") + type_name(p.type)) +
                       ", got a Python " + std::string(pyb::str(v.get_type().attr("__name__"))));
}

pipeline::Stage stage_of(const std::string& type, const pyb::dict& params) {
  pipeline::Stage s = pipeline::make_stage(type, "python " + type);
  const auto& spec = s.spec();
  for (const auto& kv : params) {
    const std::string name = pyb::str(kv.first);
    const ParamSpec* p = nullptr;
    for (const auto& q : spec.params)
      if (q.name == name) p = &q;
    if (!p) {
      std::string list;
      for (const auto& q : spec.params) list += (list.empty() ? "" : ", ") + q.name;
      throw ParameterError(s.where + ": unknown parameter '" + name + "' (allowed: " + list + ")");
    }
    s.set(name, value_of(*p, kv.second, s.where));
  }
  pipeline::validate(s);
  return s;
}

pyb::dict pairs_dict(const std::vector<std::pair<std::string, double>>& v) {
  pyb::dict d;
  for (const auto& [k, x] : v) d[pyb::str(k)] = x;
  return d;
}

/// What a stage did, for Python: the output cloud and the index lists as numpy arrays.
struct PyStageResult {
  pipeline::StageResult r;
  PointCloud cloud;  ///< filter: the kept points (an upsampler's cloud stays in r.mls.cloud)

  PointCloud& output() { return r.role == pipeline::StageRole::Filter ? cloud : r.mls.cloud; }
  const PointCloud& output() const {
    return r.role == pipeline::StageRole::Filter ? cloud : r.mls.cloud;
  }
};

PyStageResult run(const std::string& type, const pyb::object& cloud, const pyb::object& keyframes,
                  int threads, const pyb::dict& params) {
  PointCloud cholder;
  Trajectory kholder;
  const PointCloud& c = cloud_arg(cloud, cholder, "cloud");
  pipeline::StageContext ctx;
  if (!keyframes.is_none()) ctx.keyframes = &trajectory_arg(keyframes, kholder, "keyframes");
  ctx.parallel = parallel_of(threads);
  const pipeline::Stage s = stage_of(type, params);
  PyStageResult out;
  pyb::gil_scoped_release nogil;
  out.r = pipeline::run_stage(s, c, ctx);
  if (out.r.role == pipeline::StageRole::Filter) out.cloud = c.select(out.r.filter.kept);
  return out;
}

void bind_registry(pyb::module_& m) {
  m.def(
      "stage_types",
      []() {
        pyb::list out;
        for (const auto& t : pipeline::stage_types()) {
          pyb::dict d;
          d["name"] = t.name;
          d["role"] = t.role == pipeline::StageRole::Filter ? "filter" : "upsampler";
          d["summary"] = t.summary;
          d["needs_keyframes"] = t.needs_keyframes;
          pyb::list ps;
          for (const auto& p : t.params) {
            pyb::dict q;
            q["name"] = p.name;
            q["type"] = type_name(p.type);
            q["default"] = param_value(p, p.fallback);
            if (p.type == ParamType::Integer || p.type == ParamType::Number ||
                p.type == ParamType::Length) {
              q["min"] = p.min;
              q["max"] = p.max;
              q["above_min"] = p.above_min;
            }
            if (!p.choices.empty()) q["choices"] = p.choices;
            q["help"] = p.help;
            ps.append(q);
          }
          d["params"] = ps;
          out.append(d);
        }
        return out;
      },
      "Every stage type of the registry (filters, then upsamplers) with its parameters: name, "
      "type (integer, number, length, flag, choice, text), default, range, choices and help. "
      "Lengths are map units or \"Nx\" (N times the median nearest-neighbour spacing of the "
      "stage's input).");
}

void bind_result(pyb::module_& m) {
  pyb::class_<PyStageResult>(m, "StageResult", "What one stage did (run_stage, filter, upsample)")
      .def_property_readonly("name", [](const PyStageResult& s) { return s.r.name; })
      .def_property_readonly("role",
                             [](const PyStageResult& s) {
                               return s.r.role == pipeline::StageRole::Filter ? "filter"
                                                                              : "upsampler";
                             })
      .def_property_readonly("skipped", [](const PyStageResult& s) { return s.r.skipped; })
      .def_property_readonly(
          "cloud",
          [](pyb::object self) {
            return pyb::cast(&self.cast<PyStageResult&>().output(),
                             pyb::return_value_policy::reference_internal, self);
          },
          "The filter's kept points (in input order, every attribute with them) or the "
          "upsampler's output cloud")
      .def_property_readonly(
          "kept",
          [](pyb::object self) {
            return read_only(vec_view(self.cast<const PyStageResult&>().r.filter.kept, self));
          },
          "Filter: indices of the input points kept, ascending (uint32 view)")
      .def_property_readonly(
          "removed",
          [](pyb::object self) {
            return read_only(vec_view(self.cast<const PyStageResult&>().r.filter.removed, self));
          },
          "Filter: indices of the input points removed, ascending (uint32 view)")
      .def_property_readonly(
          "source",
          [](pyb::object self) {
            return read_only(vec_view(self.cast<const PyStageResult&>().r.mls.source, self));
          },
          "MLS upsampler: per output point, the input point whose fit made it (uint32 view)")
      .def_property_readonly(
          "mesh_vertices",
          [](pyb::object self) {
            return mesh_vertices(self.cast<const PyStageResult&>().r.mesh.get(), self);
          },
          "Upsampler that made a surface (mesh): its vertices, (N, 3) float32 view; else None")
      .def_property_readonly(
          "mesh_faces",
          [](pyb::object self) {
            return mesh_faces(self.cast<const PyStageResult&>().r.mesh.get(), self);
          },
          "Upsampler that made a surface (mesh): its triangles, (M, 3) uint32 vertex indices, "
          "oriented out of the solid side; else None")
      .def_property_readonly(
          "median_spacing", [](const PyStageResult& s) { return s.r.median_spacing; },
          "The base of the stage's \"Nx\" lengths (0 when none was relative)")
      .def_property_readonly(
          "parameters", [](const PyStageResult& s) { return pairs_dict(s.r.parameters); },
          "Resolved parameters, lengths in map units")
      .def_property_readonly("statistics",
                             [](const PyStageResult& s) { return pairs_dict(s.r.statistics); })
      .def_property_readonly("warnings", [](const PyStageResult& s) { return s.r.warnings; })
      .def_property_readonly("seconds", [](const PyStageResult& s) { return s.r.seconds; })
      .def(
          "to_dict",
          [](const PyStageResult& s) {
            nlohmann::ordered_json j;
            pipeline::to_json(j, s.r);
            j["warnings"] = s.r.warnings;
            return to_python(j);
          },
          "The stage's report (name, role, kept / removed / merged counts or output_points and the "
          "MLS "
          "figures, median_spacing, parameters, statistics, seconds, warnings): the library's "
          "StageResult JSON, as `process` and the sweep record a stage; no index lists")
      .def("__repr__", [](const PyStageResult& s) {
        return "<slampost.StageResult " + s.r.name + ": " + std::to_string(s.output().size()) +
               " points out>";
      });
}

}  // namespace

void bind_stages(pyb::module_& m) {
  bind_registry(m);
  bind_result(m);
  m.def(
      "run_stage",
      [](const std::string& type, const pyb::object& cloud, const pyb::object& keyframes,
         int threads,
         const pyb::kwargs& params) { return run(type, cloud, keyframes, threads, params); },
      "type"_a, "cloud"_a, "keyframes"_a = pyb::none(), "threads"_a = 0,
      R"doc(Runs one stage of the registry (stage_types()) on a cloud: run_stage("statistical", cloud,
k=50, std=1.0). Parameters are keyword arguments with the YAML keys; lengths take map units or
"Nx" text. keyframes (a Trajectory in the map's frame, an (N, 8) TUM array or a path) for the
stages that need them. The GIL is released while the stage runs; threads=0 uses every core,
and the result is the same for any thread count.)doc");
  m.def(
      "filter",
      [](const std::string& type, const pyb::object& cloud, const pyb::object& keyframes,
         int threads, const pyb::kwargs& params) {
        if (pipeline::stage_type(type).role != pipeline::StageRole::Filter)
          throw ParameterError("filter: '" + type + "' is an upsampler (use upsample)");
        return run(type, cloud, keyframes, threads, params);
      },
      "type"_a, "cloud"_a, "keyframes"_a = pyb::none(), "threads"_a = 0,
      "run_stage for a filter stage (statistical, radius, ..., trajectory-clearance): the result's "
      "kept / removed index arrays and its cloud of kept points.");
  m.def(
      "upsample",
      [](const pyb::object& cloud, const std::string& method, const pyb::object& keyframes,
         int threads, const pyb::kwargs& params) {
        const std::string type = pipeline::upsampler_type(method);
        if (pipeline::stage_type(type).role != pipeline::StageRole::Upsampler)
          throw ParameterError("upsample: '" + method + "' is a filter (use filter)");
        return run(type, cloud, keyframes, threads, params);
      },
      "cloud"_a, "method"_a = "voxel-grid-dilation", "keyframes"_a = pyb::none(), "threads"_a = 0,
      "run_stage for an upsampler: the MLS methods as PCL names them (none, sample-local-plane, "
      "random-uniform-density, voxel-grid-dilation) or the surface stage; search_radius etc. as "
      "keywords.");
}

}  // namespace slampost::py
