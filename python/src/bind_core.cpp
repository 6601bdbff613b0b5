// slampost.Cloud, slampost.Trajectory and the file readers/writers (docs/PYTHON.md).
#include <pybind11/stl.h>
#include <pybind11/stl/filesystem.h>

#include "bindings.hpp"
#include "convert.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/sparse_model.hpp"
#include "slampost/io/trajectory_io.hpp"

namespace slampost::py {

namespace {

using namespace pybind11::literals;

pyb::dict report_dict(const io::ReadReport& r) {
  pyb::dict d;
  d["format"] = r.format;
  d["encoding"] = r.encoding;
  d["points_in_file"] = r.points_in_file;
  d["dropped_non_finite"] = r.dropped_non_finite;
  d["faces"] = r.faces;
  d["width"] = r.width;
  d["height"] = r.height;
  d["notes"] = r.notes;
  return d;
}

io::Encoding encoding_of(const std::string& s) {
  if (s == "default") return io::Encoding::Default;
  if (s == "ascii") return io::Encoding::Ascii;
  if (s == "binary") return io::Encoding::Binary;
  if (s == "binary_big_endian") return io::Encoding::BinaryBigEndian;
  if (s == "binary_compressed") return io::Encoding::BinaryCompressed;
  throw ParameterError(
      "encoding must be default, ascii, binary, binary_big_endian or "
      "binary_compressed (got '" +
      s + "')");
}

io::CloudFormat format_of(const std::string& s) {
  if (s == "auto") return io::CloudFormat::Auto;
  if (s == "ply") return io::CloudFormat::Ply;
  if (s == "pcd") return io::CloudFormat::Pcd;
  if (s == "text" || s == "xyz" || s == "txt") return io::CloudFormat::Text;
  if (s == "off") return io::CloudFormat::Off;
  throw ParameterError("format must be auto, ply, pcd, text or off (got '" + s + "')");
}

/// Cloud.select: the points at `indices` (integers, in that order) or where a boolean mask is
/// true.
PointCloud select_points(const PointCloud& c, const pyb::object& indices) {
  pyb::array raw = pyb::array::ensure(indices);
  if (!raw || raw.ndim() != 1)
    throw ParameterError("select: expected a 1-D array of indices or a boolean mask");
  const char kind = raw.dtype().kind();
  if (kind == 'b') {
    if (static_cast<std::size_t>(raw.shape(0)) != c.size())
      throw ParameterError("select: a boolean mask needs one value per point (" +
                           std::to_string(c.size()) + "), got " + std::to_string(raw.shape(0)));
    raw = pyb::module_::import("numpy").attr("flatnonzero")(raw);
  } else if (kind != 'i' && kind != 'u' && raw.shape(0) > 0) {
    throw ParameterError("select: indices must be integers (or a boolean mask)");
  }
  const auto idx = pyb::array_t<std::int64_t, pyb::array::forcecast>::ensure(raw);
  auto v = idx.unchecked<1>();
  std::vector<std::uint32_t> ii(static_cast<std::size_t>(idx.shape(0)));
  for (std::size_t i = 0; i < ii.size(); ++i) {
    const std::int64_t k = v(static_cast<pyb::ssize_t>(i));
    if (k < 0 || static_cast<std::size_t>(k) >= c.size())
      throw ParameterError("select: index " + std::to_string(k) + " is out of 0.." +
                           std::to_string(c.size()) + " (exclusive)");
    ii[i] = static_cast<std::uint32_t>(k);
  }
  return c.select(ii);
}

/// read_model: a sparse model with its observations, as a dict.
pyb::dict read_model_dict(const pyb::object& path) {
  const auto p = path_arg(path);
  io::SparseModel model;
  {
    pyb::gil_scoped_release nogil;
    model = io::read_sparse_model(p);
  }
  pyb::list cams;
  for (const auto& c : model.cameras)
    cams.append(pyb::dict("id"_a = c.id, "name"_a = c.name, "model"_a = c.model,
                          "width"_a = c.width, "height"_a = c.height, "params"_a = c.params));
  pyb::dict d("format"_a = std::string(io::to_string(model.format)),
              "keyframe_names"_a = model.keyframe_names, "keyframe_ids"_a = model.keyframe_ids,
              "keyframe_camera"_a = model.keyframe_camera, "cameras"_a = cams,
              "read_report"_a = report_dict(model.report));
  d["points"] = pyb::cast(std::move(model.points));
  d["keyframes"] = pyb::cast(std::move(model.keyframes));
  return d;
}

void bind_cloud(pyb::module_& m) {
  pyb::class_<PointCloud>(m, "Cloud", pyb::dynamic_attr(), R"doc(
A point cloud in the library's storage: one contiguous array per attribute (positions float32,
colours uint8, normals float32, named scalar attributes float64), as small_gicp stores points.

Cloud(points, colors=None, normals=None, attributes=None) copies the arrays: points (N, 3) of
any float dtype (stored as float32), colors (N, 3) integers in 0..255, normals (N, 3), attributes
a dict name -> (N,) array (its dtype is kept for writing: int32 stays int32 in a PLY).

The properties `points`, `colors`, `normals` and the arrays of `attributes` are numpy *views*
of the cloud's memory (no copy; they keep the cloud alive): writing into them changes the cloud.
Units are those of the data (metres once aligned to a metric ground truth).)doc")
      .def(pyb::init([](const pyb::object& points, const pyb::object& colors,
                        const pyb::object& normals, const pyb::object& attributes) {
             return cloud_from_arrays(points, colors, normals, attributes);
           }),
           "points"_a, "colors"_a = pyb::none(), "normals"_a = pyb::none(),
           "attributes"_a = pyb::none())
      .def("__len__", &PointCloud::size)
      .def("__repr__",
           [](const PointCloud& c) {
             std::string s = "<slampost.Cloud " + std::to_string(c.size()) + " points";
             if (c.has_colors()) s += ", colors";
             if (c.has_normals()) s += ", normals";
             for (const auto& a : c.attributes) s += ", " + a.name;
             return s + ">";
           })
      .def_property_readonly(
          "points",
          [](pyb::object self) {
            const auto& c = self.cast<const PointCloud&>();
            return view(c.positions.empty() ? nullptr : c.positions[0].data(), c.size(), 3,
                        sizeof(Eigen::Vector3f), self);
          },
          "(N, 3) float32 view of the positions")
      .def_property_readonly(
          "colors",
          [](pyb::object self) -> pyb::object {
            const auto& c = self.cast<const PointCloud&>();
            if (!c.has_colors()) return pyb::none();
            return view(c.colors[0].data(), c.size(), 3, sizeof(Color), self);
          },
          "(N, 3) uint8 view of the colours, or None")
      .def_property_readonly(
          "normals",
          [](pyb::object self) -> pyb::object {
            const auto& c = self.cast<const PointCloud&>();
            if (!c.has_normals()) return pyb::none();
            return view(c.normals[0].data(), c.size(), 3, sizeof(Eigen::Vector3f), self);
          },
          "(N, 3) float32 view of the normals, or None")
      .def_property_readonly(
          "attributes",
          [](pyb::object self) {
            const auto& c = self.cast<const PointCloud&>();
            pyb::dict d;
            for (const auto& a : c.attributes)
              d[pyb::str(a.name)] =
                  pyb::array_t<double>({static_cast<pyb::ssize_t>(a.values.size())},
                                       {sizeof(double)}, a.values.data(), self);
            return d;
          },
          "dict name -> (N,) float64 view of each scalar attribute (e.g. is_outlier, "
          "observations, first_keyframe)")
      .def_property_readonly(
          "lists",
          [](pyb::object self) {
            const auto& c = self.cast<const PointCloud&>();
            pyb::dict d;
            for (const auto& l : c.lists) {
              const auto u32 = [&](const std::vector<std::uint32_t>& v) {
                return pyb::array_t<std::uint32_t>({static_cast<pyb::ssize_t>(v.size())},
                                                   {sizeof(std::uint32_t)}, v.data(), self);
              };
              d[pyb::str(l.name)] = pyb::make_tuple(u32(l.offsets), u32(l.values));
            }
            return d;
          },
          "dict name -> (offsets, values) uint32 views of each per-point index list (CSR: point "
          "i's entries are values[offsets[i]:offsets[i + 1]]); 'keyframes': the keyframes that "
          "observed each point (docs/EXPORT.md)")
      .def(
          "attribute_type",
          [](const PointCloud& c, const std::string& name) {
            const Attribute* a = c.find_attribute(name);
            if (!a) throw ParameterError("the cloud has no attribute '" + name + "'");
            return std::string(to_string(a->type));
          },
          "name"_a, "The attribute's stored type (written to files as this type)")
      .def("select", &select_points, "indices"_a,
           "A new cloud of the points at `indices` (integers, in that order) or where a boolean "
           "mask is true, every attribute with them");
}

void bind_trajectory(pyb::module_& m) {
  pyb::class_<Trajectory>(m, "Trajectory", pyb::dynamic_attr(), R"doc(
A sequence of poses: stamps (s), positions (N, 3) and orientations as unit quaternions (N, 4),
stored x, y, z, w (Eigen's order and TUM's). The properties are numpy views (no copy).

Trajectory(positions, orientations=None, stamps=None) copies; orientations default to identity.
Trajectory.from_tum(array) takes an (N, 8) array t x y z qx qy qz qw; to_tum() gives one back.)doc")
      .def(pyb::init(&trajectory_from_arrays), "positions"_a, "orientations"_a = pyb::none(),
           "stamps"_a = pyb::none())
      .def_static(
          "from_tum", [](const pyb::object& a) { return trajectory_from_tum(a, "from_tum"); },
          "array"_a, "A trajectory from an (N, 8) array t x y z qx qy qz qw (copied)")
      .def("__len__", &Trajectory::size)
      .def("__repr__",
           [](const Trajectory& t) {
             return "<slampost.Trajectory " + std::to_string(t.size()) + " poses" +
                    (t.has_stamps() ? "" : ", no stamps") + ">";
           })
      .def_property_readonly(
          "stamps",
          [](pyb::object self) -> pyb::object {
            const auto& t = self.cast<const Trajectory&>();
            if (!t.has_stamps()) return pyb::none();
            return pyb::array_t<double>({static_cast<pyb::ssize_t>(t.size())}, {sizeof(double)},
                                        t.stamps.data(), self);
          },
          "(N,) float64 view of the stamps in seconds, or None")
      .def_property_readonly(
          "positions",
          [](pyb::object self) {
            const auto& t = self.cast<const Trajectory&>();
            return view(t.positions.empty() ? nullptr : t.positions[0].data(), t.size(), 3,
                        sizeof(Eigen::Vector3d), self);
          },
          "(N, 3) float64 view of the positions")
      .def_property_readonly(
          "orientations",
          [](pyb::object self) {
            const auto& t = self.cast<const Trajectory&>();
            return view(t.orientations.empty() ? nullptr : t.orientations[0].coeffs().data(),
                        t.size(), 4, sizeof(Eigen::Quaterniond), self);
          },
          "(N, 4) float64 view of the orientations, x y z w")
      .def_property_readonly("path_length", &Trajectory::path_length,
                             "Sum of the distances between consecutive positions")
      .def(
          "to_tum",
          [](const Trajectory& t) {
            pyb::array_t<double> a({static_cast<pyb::ssize_t>(t.size()), pyb::ssize_t{8}});
            auto v = a.mutable_unchecked<2>();
            for (std::size_t i = 0; i < t.size(); ++i) {
              const auto k = static_cast<pyb::ssize_t>(i);
              v(k, 0) = t.has_stamps() ? t.stamps[i] : static_cast<double>(i);
              for (int d = 0; d < 3; ++d) v(k, 1 + d) = t.positions[i][d];
              const auto& q = t.orientations[i];
              v(k, 4) = q.x(), v(k, 5) = q.y(), v(k, 6) = q.z(), v(k, 7) = q.w();
            }
            return a;
          },
          "An (N, 8) array t x y z qx qy qz qw (a copy; the row index as t without stamps)");
}

void bind_io(pyb::module_& m) {
  m.def(
      "read_cloud",
      [](const pyb::object& path, const std::string& format, int threads) {
        const auto p = path_arg(path);
        io::ReadOptions o;
        o.format = format_of(format);
        o.parallel = parallel_of(threads);
        io::CloudData d;
        {
          pyb::gil_scoped_release nogil;
          d = io::read_cloud(p, o);
        }
        pyb::object c = pyb::cast(std::move(d.cloud));
        c.attr("__dict__")["read_report"] = report_dict(d.report);
        return c;
      },
      "path"_a, "format"_a = "auto", "threads"_a = 0,
      R"doc(Reads a PLY, PCD, text (x y z [...] / ORB-SLAM MapPoints) or OFF file. Non-finite points
are dropped and counted in the cloud's `read_report` dict (format, encoding, points_in_file,
dropped_non_finite, notes). A malformed file raises InputError naming the file and the line or
byte offset. `threads` decode a binary PLY/PCD body (0: all cores; the same cloud for any).)doc");
  m.def(
      "read_model", &read_model_dict, "path"_a,
      R"doc(Reads a sparse model with its observations: a COLMAP folder (cameras, images, points3D as
.bin or .txt, or sparse/0 under it) or a stella_vslam map database (msgpack). Returns a dict:
points (a Cloud with observations, first_keyframe, point_id, ... and the 'keyframes' list),
keyframes (a Trajectory of camera centres, camera -> world), keyframe_names, keyframe_ids,
keyframe_camera (index into cameras), cameras (dicts: id, name, model, width, height, params),
format and read_report. docs/EXPORT.md.)doc");
  m.def(
      "write_cloud",
      [](const pyb::object& path, const pyb::object& cloud, const std::string& format,
         const std::string& encoding, int threads) {
        PointCloud holder;
        const PointCloud& c = cloud_arg(cloud, holder, "cloud");
        io::WriteOptions o;
        o.format = format_of(format);
        o.encoding = encoding_of(encoding);
        o.parallel = parallel_of(threads);
        const auto p = path_arg(path);
        pyb::gil_scoped_release nogil;
        io::write_cloud(p, c, o);
      },
      "path"_a, "cloud"_a, "format"_a = "auto", "encoding"_a = "default", "threads"_a = 0,
      "Writes a cloud (format from the extension unless given) atomically: a temporary file "
      "renamed over the target. `threads` encode blocks of points (0: all cores; the same bytes "
      "for any).");
  m.def(
      "read_trajectory",
      [](const pyb::object& path, const std::string& format, const pyb::object& kitti_times) {
        io::TrajectoryReadOptions o;
        o.format = format == "auto" ? io::TrajectoryFormat::Auto
                                    : io::trajectory_format_from_string(format);
        if (!kitti_times.is_none()) o.kitti_times = path_arg(kitti_times);
        const auto p = path_arg(path);
        io::TrajectoryData d;
        {
          pyb::gil_scoped_release nogil;
          d = io::read_trajectory(p, o);
        }
        pyb::object t = pyb::cast(std::move(d.trajectory));
        pyb::dict r;
        r["format"] = d.report.format;
        r["poses_in_file"] = d.report.poses_in_file;
        r["dropped_non_finite"] = d.report.dropped_non_finite;
        r["notes"] = d.report.notes;
        t.attr("__dict__")["read_report"] = r;
        return t;
      },
      "path"_a, "format"_a = "auto", "kitti_times"_a = pyb::none(),
      "Reads a TUM, KITTI (with an optional times file) or EuRoC trajectory; the format is "
      "detected unless given. `read_report` holds the format and notes (e.g. nanosecond stamps).");
  m.def(
      "write_trajectory",
      [](const pyb::object& path, const Trajectory& t, const std::string& format) {
        const auto p = path_arg(path);
        const io::TrajectoryFormat f = io::trajectory_format_from_string(format);
        pyb::gil_scoped_release nogil;
        io::write_trajectory(p, t, f);
      },
      "path"_a, "trajectory"_a, "format"_a = "tum",
      "Writes a trajectory (tum, kitti or euroc), atomically.");
}

}  // namespace

void bind_core(pyb::module_& m) {
  bind_cloud(m);
  bind_trajectory(m);
  bind_io(m);
}

}  // namespace slampost::py
