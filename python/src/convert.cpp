// numpy <-> library conversions for the Python module (convert.hpp).
#include "convert.hpp"

#include <pybind11/stl.h>

#include <cctype>
#include <cmath>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"

namespace slampost::py {

namespace {

using Rows = pyb::array_t<double, pyb::array::c_style | pyb::array::forcecast>;

/// numpy's dtype kinds that hold real numbers: bool, signed and unsigned integers, floats.
/// forcecast would also parse strings and drop the imaginary part of complex numbers.
bool real_kind(char k) {
  return k == 'b' || k == 'i' || k == 'u' || k == 'f';
}

Rows rows_of(const pyb::handle& obj, pyb::ssize_t cols, const char* what) {
  if (const pyb::array raw = pyb::array::ensure(obj); raw && !real_kind(raw.dtype().kind()))
    throw ParameterError(std::string(what) + ": expected a real numeric array of shape (N, " +
                         std::to_string(cols) + "), got dtype kind '" + raw.dtype().kind() + "' (" +
                         std::string(pyb::str(raw.dtype())) + ")");
  Rows a;
  try {
    a = Rows::ensure(obj);
  } catch (const pyb::error_already_set&) {
  }
  if (!a)
    throw ParameterError(std::string(what) + ": expected a numeric array of shape (N, " +
                         std::to_string(cols) + ")");
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw ParameterError(std::string(what) + ": expected shape (N, " + std::to_string(cols) +
                         "), got " + std::to_string(a.ndim()) + " dimension(s)" +
                         (a.ndim() == 2 ? " with " + std::to_string(a.shape(1)) + " columns" : ""));
  return a;
}

ScalarType scalar_type_of(const pyb::dtype& dt) {
  const char k = dt.kind();
  const auto n = dt.itemsize();
  if (k == 'b') return ScalarType::UInt8;
  if (k == 'f') return n == 4 ? ScalarType::Float32 : ScalarType::Float64;
  if (k == 'u')
    return n == 1   ? ScalarType::UInt8
           : n == 2 ? ScalarType::UInt16
           : n == 4 ? ScalarType::UInt32
                    : ScalarType::UInt64;
  if (k == 'i')
    return n == 1   ? ScalarType::Int8
           : n == 2 ? ScalarType::Int16
           : n == 4 ? ScalarType::Int32
                    : ScalarType::Int64;
  throw ParameterError(std::string("attribute arrays must be numeric or bool (got dtype kind '") +
                       k + "')");
}

/// A name a file can carry and that no reader takes for positions, normals or colours.
void check_attribute_name(const std::string& name, const PointCloud& c) {
  static const char* reserved[] = {"x",           "y",     "z",           "nx",
                                   "ny",          "nz",    "normal_x",    "normal_y",
                                   "normal_z",    "red",   "green",       "blue",
                                   "r",           "g",     "b",           "rgb",
                                   "rgba",        "alpha", "diffuse_red", "diffuse_green",
                                   "diffuse_blue"};
  bool ok = !name.empty() && (std::isalpha(static_cast<unsigned char>(name[0])) || name[0] == '_');
  for (char ch : name) ok = ok && (std::isalnum(static_cast<unsigned char>(ch)) || ch == '_');
  if (!ok)
    throw ParameterError("attribute '" + name +
                         "': a name is a letter or _ followed by letters, digits or _ (files "
                         "carry it as a property name)");
  for (const char* r : reserved)
    if (name == r)
      throw ParameterError("attribute '" + name +
                           "': reserved for positions, normals or colours (pass those as "
                           "points=, normals=, colors=)");
  if (c.find_attribute(name)) throw ParameterError("attribute '" + name + "' given twice");
}

/// Arrays are taken as given (indices of results refer to their rows), so a non-finite row is
/// an error here; the file readers drop such points and count them instead.
[[noreturn]] void non_finite(const char* what, std::size_t row) {
  throw InputError(
      std::string(what) + ": row " + std::to_string(row) +
      " is not finite (NaN or Inf, or beyond float32) and results index the array's rows: "
      "remove such rows first, e.g. a[np.isfinite(a).all(axis=1)]");
}

}  // namespace

PointCloud cloud_from_arrays(const pyb::object& points, const pyb::object& colors,
                             const pyb::object& normals, const pyb::object& attributes,
                             const char* what) {
  PointCloud c;
  const Rows p = rows_of(points, 3, what);
  const std::size_t n = static_cast<std::size_t>(p.shape(0));
  auto pv = p.unchecked<2>();
  c.positions.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    c.positions[i] = Eigen::Vector3f(static_cast<float>(pv(i, 0)), static_cast<float>(pv(i, 1)),
                                     static_cast<float>(pv(i, 2)));
    if (!c.positions[i].allFinite()) non_finite(what, i);
  }
  auto same_rows = [n](pyb::ssize_t rows, const std::string& what) {
    if (static_cast<std::size_t>(rows) != n)
      throw ParameterError(what + ": " + std::to_string(rows) + " rows for " + std::to_string(n) +
                           " points");
  };
  if (!colors.is_none()) {
    const Rows a = rows_of(colors, 3, "colors");
    same_rows(a.shape(0), "colors");
    auto v = a.unchecked<2>();
    c.colors.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      for (int k = 0; k < 3; ++k) {
        const double x = v(i, k);
        if (!(x >= 0 && x <= 255 && x == std::floor(x)))
          throw ParameterError("colors: row " + std::to_string(i) +
                               " holds a value that is not an integer in 0..255");
        c.colors[i][static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(x);
      }
  }
  if (!normals.is_none()) {
    const Rows a = rows_of(normals, 3, "normals");
    same_rows(a.shape(0), "normals");
    auto v = a.unchecked<2>();
    c.normals.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      c.normals[i] = Eigen::Vector3f(static_cast<float>(v(i, 0)), static_cast<float>(v(i, 1)),
                                     static_cast<float>(v(i, 2)));
      if (!c.normals[i].allFinite()) non_finite("normals", i);
    }
  }
  if (!attributes.is_none()) {
    if (!pyb::isinstance<pyb::dict>(attributes))
      throw ParameterError("attributes: expected a dict name -> (N,) array");
    for (const auto& kv : attributes.cast<pyb::dict>()) {
      if (!pyb::isinstance<pyb::str>(kv.first))
        throw ParameterError("attributes: names must be str (got a " +
                             std::string(pyb::str(kv.first.get_type().attr("__name__"))) + ")");
      const std::string name = kv.first.cast<std::string>();
      check_attribute_name(name, c);
      const pyb::array raw = pyb::array::ensure(kv.second);
      if (!raw || raw.ndim() != 1)
        throw ParameterError("attribute '" + name +
                             "': expected a 1-D array of one value per point");
      same_rows(raw.shape(0), "attribute '" + name + "'");
      const ScalarType t = scalar_type_of(raw.dtype());
      const auto vals = pyb::array_t<double, pyb::array::forcecast>::ensure(raw);
      Attribute& a = c.add_attribute(name, t);
      auto v = vals.unchecked<1>();
      for (std::size_t i = 0; i < n; ++i) a.values[i] = v(i);
    }
  }
  return c;
}

const PointCloud& cloud_arg(const pyb::handle& obj, PointCloud& holder, const char* what) {
  if (pyb::isinstance<PointCloud>(obj)) return obj.cast<const PointCloud&>();
  try {
    holder = cloud_from_arrays(pyb::reinterpret_borrow<pyb::object>(obj), pyb::none(), pyb::none(),
                               pyb::none(), what);
  } catch (const ParameterError& e) {
    throw ParameterError(std::string(what) + ": expected a slampost.Cloud or an (N, 3) array (" +
                         e.what() + ")");
  }
  return holder;
}

bool is_path(const pyb::handle& obj) {
  return pyb::isinstance<pyb::str>(obj) || pyb::isinstance<pyb::bytes>(obj) ||
         pyb::hasattr(obj, "__fspath__");
}

std::filesystem::path path_arg(const pyb::handle& obj) {
  if (!is_path(obj))
    throw ParameterError("expected a path (str, bytes or os.PathLike), got a " +
                         std::string(pyb::str(obj.get_type().attr("__name__"))));
  // The file system's bytes (os.fsencode), so that any name the OS gives works.
  const pyb::bytes b = pyb::module_::import("os").attr("fsencode")(obj);
  return std::filesystem::path(std::string(b));
}

Trajectory trajectory_from_arrays(const pyb::object& positions, const pyb::object& orientations,
                                  const pyb::object& stamps) {
  const Rows p = rows_of(positions, 3, "positions");
  const std::size_t n = static_cast<std::size_t>(p.shape(0));
  const bool has_q = !orientations.is_none(), has_t = !stamps.is_none();
  Rows q, t;
  if (has_q) {
    q = rows_of(orientations, 4, "orientations (x y z w)");
    if (static_cast<std::size_t>(q.shape(0)) != n)
      throw ParameterError("orientations: " + std::to_string(q.shape(0)) + " rows for " +
                           std::to_string(n) + " positions");
  }
  if (has_t) {
    t = Rows::ensure(stamps);
    if (!t || t.ndim() != 1 || static_cast<std::size_t>(t.shape(0)) != n)
      throw ParameterError("stamps: expected an array of shape (" + std::to_string(n) + ",)");
  }
  Trajectory tr;
  for (std::size_t i = 0; i < n; ++i) {
    const auto k = static_cast<pyb::ssize_t>(i);
    const Eigen::Vector3d pos(p.at(k, 0), p.at(k, 1), p.at(k, 2));
    // Eigen's constructor takes w first; the arrays hold x y z w.
    const Eigen::Quaterniond rot =
        has_q ? Eigen::Quaterniond(q.at(k, 3), q.at(k, 0), q.at(k, 1), q.at(k, 2))
              : Eigen::Quaterniond::Identity();
    const double stamp = has_t ? t.at(k) : 0.0;
    if (!pos.allFinite() || !rot.coeffs().allFinite() || !std::isfinite(stamp))
      throw InputError("trajectory: row " + std::to_string(i) + " is not finite (NaN or Inf)");
    if (!(rot.norm() > 1e-9))
      throw InputError("trajectory: row " + std::to_string(i) + " has a zero quaternion");
    if (has_t)
      tr.push_back(stamp, pos, rot.normalized());
    else
      tr.push_back(pos, rot.normalized());
  }
  tr.validate();
  return tr;
}

Trajectory trajectory_from_tum(const pyb::handle& obj, const char* what) {
  const Rows a =
      rows_of(obj, 8, (std::string(what) + " (a TUM array: t x y z qx qy qz qw)").c_str());
  pyb::object pos =
      a[pyb::make_tuple(pyb::slice(pyb::none(), pyb::none(), pyb::none()), pyb::slice(1, 4, 1))];
  pyb::object rot =
      a[pyb::make_tuple(pyb::slice(pyb::none(), pyb::none(), pyb::none()), pyb::slice(4, 8, 1))];
  pyb::object st = a[pyb::make_tuple(pyb::slice(pyb::none(), pyb::none(), pyb::none()), 0)];
  Trajectory t = trajectory_from_arrays(pos, rot, st);
  t.source_format = "tum";
  return t;
}

const Trajectory& trajectory_arg(const pyb::handle& obj, Trajectory& holder, const char* what) {
  if (pyb::isinstance<Trajectory>(obj)) return obj.cast<const Trajectory&>();
  if (is_path(obj)) {
    const auto p = path_arg(obj);
    pyb::gil_scoped_release nogil;
    holder = io::read_trajectory(p).trajectory;
    return holder;
  }
  holder = trajectory_from_tum(obj, what);
  return holder;
}

pyb::object param_value(const pipeline::ParamSpec& spec, const pipeline::ParamValue& v) {
  if (const double* d = std::get_if<double>(&v))
    return spec.type == pipeline::ParamType::Integer
               ? pyb::object(pyb::int_(static_cast<long long>(*d)))
               : pyb::object(pyb::float_(*d));
  if (const search::Length* l = std::get_if<search::Length>(&v)) {
    if (l->relative) return pyb::str(pyb::str(pyb::float_(l->value)).cast<std::string>() + "x");
    return pyb::float_(l->value);
  }
  if (const bool* b = std::get_if<bool>(&v)) return pyb::bool_(*b);
  return pyb::str(std::get<std::string>(v));
}

pyb::object json_loads(const std::string& text) {
  return pyb::module_::import("json").attr("loads")(text);
}

pyb::object to_python(const nlohmann::ordered_json& j) {
  return json_loads(j.dump());
}

std::string to_json_text(const pyb::handle& obj) {
  // numpy scalars and arrays as numbers and lists, paths as text; anything else is refused.
  const pyb::cpp_function plain([](const pyb::object& o) -> pyb::object {
    if (pyb::hasattr(o, "tolist")) return o.attr("tolist")();
    if (pyb::hasattr(o, "__fspath__")) return pyb::module_::import("os").attr("fspath")(o);
    throw ParameterError("configuration: a value of type " +
                         std::string(pyb::str(o.get_type().attr("__name__"))) +
                         " has no YAML form (use numbers, text, lists and dicts)");
  });
  return pyb::module_::import("json")
      .attr("dumps")(obj, pyb::arg("indent") = 1, pyb::arg("default") = plain)
      .cast<std::string>();
}

pyb::array read_only(pyb::array a) {
  a.attr("setflags")(pyb::arg("write") = false);
  return a;
}

pyb::object mesh_vertices(const TriangleMesh* mesh, const pyb::handle& base) {
  if (!mesh) return pyb::none();
  const auto& v = mesh->vertices.positions;
  return read_only(
      view(v.empty() ? nullptr : v.front().data(), v.size(), 3, sizeof(Eigen::Vector3f), base));
}

pyb::object mesh_faces(const TriangleMesh* mesh, const pyb::handle& base) {
  if (!mesh) return pyb::none();
  const auto& f = mesh->triangles;
  return read_only(
      view(f.empty() ? nullptr : f.front().data(), f.size(), 3, sizeof(f.front()), base));
}

TriangleMesh reference_arg(const pyb::handle& obj) {
  if (is_path(obj)) {
    const auto p = path_arg(obj);
    pyb::gil_scoped_release nogil;
    return io::read_mesh(p).mesh;
  }
  PointCloud holder;
  TriangleMesh m;
  m.vertices = cloud_arg(obj, holder, "reference");
  return m;
}

Parallel parallel_of(int threads) {
  if (threads < 0 || threads > Parallel::kMaxThreads)
    throw ParameterError("threads must be within [0, " + std::to_string(Parallel::kMaxThreads) +
                         "] (0: every core), got " + std::to_string(threads));
  return Parallel{threads};
}

}  // namespace slampost::py
