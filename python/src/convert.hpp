#pragma once
/// @file convert.hpp
/// numpy <-> library conversions shared by the binding files, and the JSON bridge (library
/// results that have a to_json are handed to Python as dicts through json.loads, so a result's
/// to_dict() is exactly what `slampost ... --json` prints).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/pipeline/stage.hpp"

namespace slampost::py {

namespace pyb = pybind11;

/// A PointCloud from an (N, 3) array of positions (float32 or float64, any strides: copied into
/// the library's float32 storage) and optional (N, 3) uint8 colours, (N, 3) normals and a dict of
/// (N,) attribute arrays (integer dtypes keep their type for writing, bool becomes uint8, floats
/// float32/float64). Non-finite positions are kept as given: the library's functions validate.
PointCloud cloud_from_arrays(const pyb::object& points, const pyb::object& colors,
                             const pyb::object& normals, const pyb::object& attributes);

/// A cloud argument: a slampost.Cloud (used in place, no copy) or an (N, 3) array (copied).
/// `holder` keeps a converted cloud alive; the returned reference points into it or into the
/// Python object.
const PointCloud& cloud_arg(const pyb::handle& obj, PointCloud& holder, const char* what);

/// A trajectory argument: a slampost.Trajectory (no copy), an (N, 8) TUM array (copied:
/// stamp x y z qx qy qz qw) or a path (read with the file readers, format detected).
const Trajectory& trajectory_arg(const pyb::handle& obj, Trajectory& holder, const char* what);

/// A file-system path from str or os.PathLike.
std::filesystem::path path_arg(const pyb::handle& obj);

/// An (N, C) view of `count` rows of `T` starting at `data` with a row stride of `stride`
/// bytes, owned by `base` (the Python object that holds the memory).
template <typename T>
pyb::array_t<T> view(const T* data, std::size_t rows, std::size_t cols, std::size_t stride,
                     const pyb::handle& base) {
  return pyb::array_t<T>({static_cast<pyb::ssize_t>(rows), static_cast<pyb::ssize_t>(cols)},
                         {static_cast<pyb::ssize_t>(stride), static_cast<pyb::ssize_t>(sizeof(T))},
                         data, base);
}

/// A 1-D view of `v`, owned by `base` (the Python object that holds the vector).
template <typename T>
pyb::array_t<T> vec_view(const std::vector<T>& v, const pyb::handle& base) {
  return pyb::array_t<T>({static_cast<pyb::ssize_t>(v.size())}, {sizeof(T)}, v.data(), base);
}

/// A reference argument (evaluate, process): a path (a mesh or a cloud file, read with the
/// file readers), a slampost.Cloud or an (N, 3) array.
TriangleMesh reference_arg(const pyb::handle& obj);

/// A 1-D numpy array that takes ownership of `v` (no copy).
template <typename T>
pyb::array_t<T> to_numpy(std::vector<T>&& v) {
  auto* p = new std::vector<T>(std::move(v));
  pyb::capsule owner(p, [](void* q) { delete static_cast<std::vector<T>*>(q); });
  return pyb::array_t<T>({static_cast<pyb::ssize_t>(p->size())}, {sizeof(T)}, p->data(), owner);
}

/// A stage parameter's value for Python: an int (Integer), a float, a bool, a str, or a length as a
/// float (map units) or "Nx" text.
pyb::object param_value(const pipeline::ParamSpec& spec, const pipeline::ParamValue& v);

/// A JSON value as the Python object json.loads would give.
pyb::object to_python(const nlohmann::ordered_json& j);
/// A Python object (dict, list, str, number, bool, None) as JSON text, for the YAML parsers
/// (JSON is YAML): one key per line, so that a message's line number points at the key.
std::string to_json_text(const pyb::handle& obj);

/// The Parallel of a `threads=` argument (0: every core), checked.
Parallel parallel_of(int threads);

}  // namespace slampost::py
