// align (evo-like APE), evaluate (map against a reference) and the OctoMap from Python.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <nlohmann/json.hpp>

#include "bindings.hpp"
#include "convert.hpp"
#include "slampost/align/align.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/metrics/metrics.hpp"
#include "slampost/octomap/occupancy.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::py {

namespace {

using namespace pybind11::literals;

Eigen::Matrix4d transform_of(const align::Alignment& a) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  T.topLeftCorner<3, 3>() = a.axis_scale.asDiagonal() * (a.scale * a.rotation);
  T.topRightCorner<3, 1>() = a.translation;
  return T;
}

/// A length argument: a number (map units) or "Nx" text, N times `cloud`'s median
/// nearest-neighbour spacing (ParameterError when it has none > 0).
double length_value(const pyb::object& v, const PointCloud& cloud, const char* what) {
  if (pyb::isinstance<pyb::bool_>(v) ||
      !(pyb::isinstance<pyb::float_>(v) || pyb::isinstance<pyb::int_>(v) ||
        pyb::isinstance<pyb::str>(v)))
    throw ParameterError(std::string(what) +
                         ": expected a number (map units) or \"Nx\" text, got " +
                         pyb::str(pyb::type::of(v).attr("__name__")).cast<std::string>());
  if (!pyb::isinstance<pyb::str>(v)) return v.cast<double>();
  const search::Length l = search::parse_length(v.cast<std::string>(), what);
  if (!l.relative) return l.value;
  const double median = search::compute_spacing(cloud).median;
  if (!(median > 0))
    throw ParameterError(std::string(what) + ": \"" + v.cast<std::string>() +
                         "\" needs the cloud's median spacing, which is 0 (fewer than 2 distinct "
                         "points)");
  return l.resolve(median);
}

void bind_align(pyb::module_& m) {
  pyb::class_<align::AlignResult>(m, "AlignResult", R"doc(
The alignment of an estimate onto a reference trajectory and its absolute pose error (the
translation part, as evo_ape): pairs, rmse, mean, median, std, min, max (plain distances in the
reference's units), errors (per pair), scale, rotation (3, 3), translation (3,), axis_scale
(per-axis only) and transform (4, 4: reference = transform @ [estimate; 1]).)doc")
      .def_property_readonly("method",
                             [](const align::AlignResult& r) {
                               return std::string(align::to_string(r.alignment.method));
                             })
      .def_property_readonly("pairs", [](const align::AlignResult& r) { return r.ape.pairs; })
      .def_property_readonly("rmse", [](const align::AlignResult& r) { return r.ape.rmse; })
      .def_property_readonly("mean", [](const align::AlignResult& r) { return r.ape.mean; })
      .def_property_readonly("median", [](const align::AlignResult& r) { return r.ape.median; })
      .def_property_readonly("std", [](const align::AlignResult& r) { return r.ape.std; })
      .def_property_readonly("min", [](const align::AlignResult& r) { return r.ape.min; })
      .def_property_readonly("max", [](const align::AlignResult& r) { return r.ape.max; })
      .def_property_readonly("errors",
                             [](pyb::object self) {
                               return vec_view(self.cast<const align::AlignResult&>().ape.errors,
                                               self);
                             })
      .def_property_readonly(
          "reference_indices",
          [](pyb::object self) {
            return read_only(
                vec_view(self.cast<const align::AlignResult&>().association.ref, self));
          },
          "Row of each pair in the reference")
      .def_property_readonly(
          "estimate_indices",
          [](pyb::object self) {
            return read_only(
                vec_view(self.cast<const align::AlignResult&>().association.est, self));
          },
          "Row of each pair in the estimate")
      .def_property_readonly("scale", [](const align::AlignResult& r) { return r.alignment.scale; })
      .def_property_readonly(
          "rotation",
          [](const align::AlignResult& r) { return Eigen::Matrix3d(r.alignment.rotation); })
      .def_property_readonly(
          "translation",
          [](const align::AlignResult& r) { return Eigen::Vector3d(r.alignment.translation); })
      .def_property_readonly(
          "axis_scale",
          [](const align::AlignResult& r) { return Eigen::Vector3d(r.alignment.axis_scale); })
      .def_property_readonly("transform",
                             [](const align::AlignResult& r) { return transform_of(r.alignment); })
      .def(
          "apply",
          [](const align::AlignResult& r, const pyb::object& x) -> pyb::object {
            if (pyb::isinstance<Trajectory>(x))
              return pyb::cast(align::apply(r.alignment, x.cast<const Trajectory&>()));
            PointCloud holder;
            const PointCloud& c = cloud_arg(x, holder, "apply");
            PointCloud out;
            {
              pyb::gil_scoped_release nogil;
              out = align::apply(r.alignment, c);
            }
            return pyb::cast(std::move(out));
          },
          "x"_a,
          "The cloud (every attribute kept; normals rotated) or trajectory in the reference's "
          "frame")
      .def(
          "to_dict",
          [](const align::AlignResult& r) {
            nlohmann::ordered_json j;
            align::to_json(j, r);
            return to_python(j);
          },
          "As `slampost align --json` prints it")
      .def("__repr__", [](const align::AlignResult& r) {
        return "<slampost.AlignResult " + std::string(align::to_string(r.alignment.method)) + ", " +
               std::to_string(r.ape.pairs) + " pairs, rmse " + std::to_string(r.ape.rmse) + ">";
      });
}

/// slampost.align: keywords only (est=, gt=).
void bind_align_function(pyb::module_& m) {
  m.def(
      "align",
      [](const pyb::object& estimate, const pyb::object& reference, const std::string& method,
         double t_max_diff, double t_offset, std::size_t n_to_align) {
        Trajectory rh, eh;
        const Trajectory& ref = trajectory_arg(reference, rh, "gt");
        const Trajectory& est = trajectory_arg(estimate, eh, "est");
        align::AlignParams p;
        p.method = align::method_from_string(method);
        p.association.t_max_diff = t_max_diff;
        p.association.t_offset = t_offset;
        p.n_to_align = n_to_align;
        pyb::gil_scoped_release nogil;
        return align::align_trajectories(ref, est, p);
      },
      pyb::kw_only(), "est"_a, "gt"_a, "method"_a = "sim3", "t_max_diff"_a = 0.01,
      "t_offset"_a = 0.0, "n_to_align"_a = 0,
      R"doc(align(*, est, gt, ...): the estimate by keyword, as the CLI's --est and --gt (keywords only:
two trajectories swapped give plausible numbers, so no order is guessed). Associates the estimate
with the ground truth by timestamp (|dt| <= t_max_diff s after adding t_offset to the estimate's
stamps, as evo) and aligns it: sim3 (Umeyama with scale, evo -as), se3
(evo -a), per-axis (the study's), origin or none. Trajectories as Trajectory objects, (N, 8) TUM
arrays or file paths. Too few pairs raise InputError saying what was seen and what to try.)doc");
}

void bind_evaluate(pyb::module_& m) {
  pyb::class_<metrics::EvalResult>(m, "EvalResult", R"doc(
A map scored against a reference: accuracy (map -> reference, plain distances), completeness
(reference -> map), deviation_pct (100 * accuracy_mean / reference diagonal), precision, recall
and F-score per tau, chamfer, hausdorff; per-point arrays `accuracy` and `completeness`.)doc")
      .def_property_readonly("map_points",
                             [](const metrics::EvalResult& r) { return r.map_points; })
      .def_property_readonly("reference_points",
                             [](const metrics::EvalResult& r) { return r.reference_points; })
      .def_property_readonly("deviation_pct",
                             [](const metrics::EvalResult& r) { return r.deviation_pct; })
      .def_property_readonly("accuracy_mean",
                             [](const metrics::EvalResult& r) { return r.accuracy_mean; })
      .def_property_readonly("completeness_mean",
                             [](const metrics::EvalResult& r) { return r.completeness_mean; })
      .def_property_readonly("chamfer", [](const metrics::EvalResult& r) { return r.chamfer; })
      .def_property_readonly("hausdorff", [](const metrics::EvalResult& r) { return r.hausdorff; })
      .def_property_readonly(
          "fscore",
          [](const metrics::EvalResult& r) {
            pyb::dict d;
            for (const auto& t : r.per_tau) d[pyb::float_(t.tau)] = t.fscore;
            return d;
          },
          "dict tau -> F-score")
      .def_property_readonly(
          "accuracy",
          [](pyb::object self) {
            return read_only(vec_view(self.cast<const metrics::EvalResult&>().accuracy, self));
          },
          "Per map point: the distance to the reference")
      .def_property_readonly(
          "completeness",
          [](pyb::object self) {
            return read_only(vec_view(self.cast<const metrics::EvalResult&>().completeness, self));
          },
          "Per reference point (after the crop): the distance to the map")
      .def(
          "to_dict",
          [](const metrics::EvalResult& r) {
            nlohmann::ordered_json j;
            metrics::to_json(j, r);
            return to_python(j);
          },
          "As `slampost eval --json` prints it (no per-point arrays)")
      .def("__repr__", [](const metrics::EvalResult& r) {
        return "<slampost.EvalResult " + std::to_string(r.map_points) + " points, deviation " +
               std::to_string(r.deviation_pct) + " %>";
      });
  m.def(
      "evaluate",
      [](const pyb::object& cloud, const pyb::object& reference, const std::vector<double>& taus,
         const std::string& crop, double crop_margin, double crop_distance,
         const pyb::object& trajectory, int threads) {
        PointCloud ch;
        Trajectory th;
        const PointCloud& c = cloud_arg(cloud, ch, "cloud");
        const TriangleMesh ref = reference_arg(reference);
        metrics::EvalParams p;
        p.taus = taus;
        if (crop == "box")
          p.crop = metrics::Crop::MapBox;
        else if (crop == "trajectory")
          p.crop = metrics::Crop::Trajectory;
        else if (crop != "none")
          throw ParameterError("crop must be none, box or trajectory (got '" + crop + "')");
        p.crop_margin = crop_margin;
        p.crop_distance = crop_distance;
        if (!trajectory.is_none()) p.trajectory = &trajectory_arg(trajectory, th, "trajectory");
        if (p.crop == metrics::Crop::Trajectory && (!p.trajectory || !(crop_distance > 0)))
          throw ParameterError("crop='trajectory' needs trajectory= and crop_distance > 0");
        for (double t : p.taus)
          if (!(t > 0) || !std::isfinite(t))
            throw ParameterError("taus must be finite numbers > 0");
        p.parallel = parallel_of(threads);
        pyb::gil_scoped_release nogil;
        return metrics::evaluate(c, ref, p);
      },
      "cloud"_a, "reference"_a, "taus"_a = std::vector<double>{0.05}, "crop"_a = "none",
      "crop_margin"_a = 0.0, "crop_distance"_a = 0.0, "trajectory"_a = pyb::none(), "threads"_a = 0,
      "Scores a map (in the reference's frame) against a reference cloud or mesh (a path, a Cloud "
      "or an (N, 3) array); taus in the reference's units. A mesh is sampled every "
      "mesh_sample_spacing (auto). Labelled outliers (attribute is_outlier) are scored apart.");
}

void bind_octomap(pyb::module_& m) {
  pyb::class_<octo::OccupancyMap>(m, "OctoMap", R"doc(
An occupancy octree built by liboctomap (free space carved by the keyframe rays). state(p)
gives "unknown", "free" or "occupied"; write(path) saves a .bt (binary, occupied/free) or an .ot
(full, with log-odds) that octovis and ROS octomap_server read.)doc")
      .def_property_readonly("resolution", &octo::OccupancyMap::resolution)
      .def("stats",
           [](const octo::OccupancyMap& o) {
             const octo::OccupancyStats s = o.stats();
             pyb::dict d;
             d["leaves"] = s.leaves;
             d["occupied_leaves"] = s.occupied_leaves;
             d["free_leaves"] = s.free_leaves;
             d["occupied_volume"] = s.occupied_volume;
             d["free_volume"] = s.free_volume;
             d["unknown_volume"] = s.unknown_volume;
             d["rays"] = o.build_stats.rays;
             d["rays_cast"] = o.build_stats.rays_cast;
             d["scans"] = o.build_stats.scans;
             d["cells_kept_occupied"] = o.build_stats.cells_kept_occupied;
             d["memory_bytes"] = s.memory_bytes;
             return d;
           })
      .def(
          "state",
          [](const octo::OccupancyMap& o, const Eigen::Vector3d& p) {
            if (!p.allFinite()) throw ParameterError("OctoMap.state: the point is not finite");
            const octo::CellState s = o.state(p);
            return s == octo::CellState::Occupied ? "occupied"
                   : s == octo::CellState::Free   ? "free"
                                                  : "unknown";
          },
          "p"_a)
      .def(
          "write",
          [](const octo::OccupancyMap& o, const pyb::object& path) {
            const auto p = path_arg(path);
            pyb::gil_scoped_release nogil;
            if (p.extension() == ".bt")
              o.write_bt(p);
            else if (p.extension() == ".ot")
              o.write_ot(p);
            else
              throw ParameterError("OctoMap.write: " + p.string() + ": expected a .bt or .ot name");
          },
          "path"_a)
      .def_static(
          "read",
          [](const pyb::object& path) {
            const auto p = path_arg(path);
            pyb::gil_scoped_release nogil;
            return octo::OccupancyMap::read(p);
          },
          "path"_a, "Reads a .bt or .ot file (checked before liboctomap reads it)");
  m.def(
      "octomap",
      [](const pyb::object& cloud, const pyb::object& resolution_arg, const pyb::object& keyframes,
         bool rays, bool points_occupied, double max_range, double prob_hit, double prob_miss,
         bool discretize) {
        PointCloud ch;
        Trajectory kh;
        const PointCloud& c = cloud_arg(cloud, ch, "cloud");
        const double resolution = length_value(resolution_arg, c, "octomap: resolution");
        const Trajectory* kf =
            keyframes.is_none() ? nullptr : &trajectory_arg(keyframes, kh, "keyframes");
        octo::OccupancyParams p;
        p.resolution = resolution;
        p.rays = rays;
        p.points_occupied = points_occupied;
        p.max_range = max_range;
        p.prob_hit = prob_hit;
        p.prob_miss = prob_miss;
        p.discretize = discretize;
        if (!(resolution > 0) || !std::isfinite(resolution))
          throw ParameterError(
              "octomap: resolution must be a finite length > 0 (map units or "
              "\"Nx\"), got " +
              std::to_string(resolution));
        if (rays && !kf)
          throw ParameterError("octomap: free space from rays needs keyframes= (or rays=False)");
        const Trajectory none;
        pyb::gil_scoped_release nogil;
        return octo::build_occupancy_map(c, kf ? *kf : none, p);
      },
      "cloud"_a, "resolution"_a, "keyframes"_a = pyb::none(), "rays"_a = true,
      "points_occupied"_a = true, "max_range"_a = -1.0, "prob_hit"_a = 0.7, "prob_miss"_a = 0.4,
      "discretize"_a = true,
      "An OctoMap of a cloud (resolution: the leaf edge, in the cloud's units or \"Nx\", N times "
      "its median nearest-neighbour spacing). With rays, each "
      "point's rays start at the keyframes of its 'keyframes' list, else its first_keyframe, else "
      "the nearest keyframe, and liboctomap's insertPointCloud carves the free space (with "
      "discretize, one ray per distinct cell of a keyframe's points, to the cell's centre); "
      "points_occupied keeps every cell holding a point occupied.");
}

}  // namespace

void bind_eval(pyb::module_& m) {
  bind_align(m);
  bind_align_function(m);
  bind_evaluate(m);
  bind_octomap(m);
}

}  // namespace slampost::py
