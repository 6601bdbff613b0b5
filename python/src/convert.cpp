// numpy <-> library conversions for the Python module (convert.hpp).
#include "convert.hpp"

#include <pybind11/stl.h>

#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/io/trajectory_io.hpp"

namespace slampost::py {

namespace {

using Rows = pyb::array_t<double, pyb::array::c_style | pyb::array::forcecast>;

Rows rows_of(const pyb::handle& obj, pyb::ssize_t cols, const char* what) {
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
                             const pyb::object& normals, const pyb::object& attributes) {
  PointCloud c;
  const Rows p = rows_of(points, 3, "points");
  const std::size_t n = static_cast<std::size_t>(p.shape(0));
  auto pv = p.unchecked<2>();
  c.positions.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    c.positions[i] = Eigen::Vector3f(static_cast<float>(pv(i, 0)), static_cast<float>(pv(i, 1)),
                                     static_cast<float>(pv(i, 2)));
    if (!c.positions[i].allFinite()) non_finite("points", i);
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
    for (const auto& kv : attributes.cast<pyb::dict>()) {
      const std::string name = pyb::str(kv.first);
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
                               pyb::none());
  } catch (const ParameterError& e) {
    throw ParameterError(std::string(what) + ": expected a slampost.Cloud or an (N, 3) array (" +
                         e.what() + ")");
  }
  return holder;
}

std::filesystem::path path_arg(const pyb::handle& obj) {
  const pyb::object fs = pyb::module_::import("os").attr("fspath")(obj);
  return std::filesystem::path(fs.cast<std::string>());
}

const Trajectory& trajectory_arg(const pyb::handle& obj, Trajectory& holder, const char* what) {
  if (pyb::isinstance<Trajectory>(obj)) return obj.cast<const Trajectory&>();
  if (pyb::isinstance<pyb::str>(obj) || pyb::hasattr(obj, "__fspath__")) {
    holder = io::read_trajectory(path_arg(obj)).trajectory;
    return holder;
  }
  const Rows a =
      rows_of(obj, 8, (std::string(what) + " (a TUM array: t x y z qx qy qz qw)").c_str());
  auto v = a.unchecked<2>();
  holder = Trajectory{};
  for (pyb::ssize_t i = 0; i < a.shape(0); ++i)
    holder.push_back(v(i, 0), Eigen::Vector3d(v(i, 1), v(i, 2), v(i, 3)),
                     Eigen::Quaterniond(v(i, 7), v(i, 4), v(i, 5), v(i, 6)));
  holder.source_format = "tum";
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

pyb::object to_python(const nlohmann::ordered_json& j) {
  return pyb::module_::import("json").attr("loads")(j.dump());
}

std::string to_json_text(const pyb::handle& obj) {
  return pyb::module_::import("json")
      .attr("dumps")(obj, pyb::arg("indent") = 1)
      .cast<std::string>();
}

TriangleMesh reference_arg(const pyb::handle& obj) {
  if (pyb::isinstance<pyb::str>(obj) || pyb::hasattr(obj, "__fspath__")) {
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
  if (threads < 0)
    throw ParameterError("threads must be >= 0 (0: every core), got " + std::to_string(threads));
  return Parallel{threads};
}

}  // namespace slampost::py
