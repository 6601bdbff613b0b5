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
/// float32/float64). A non-finite position or normal is an InputError naming the row (results
/// index the array's rows, so none is dropped); attribute names are checked (a property name,
/// not one the readers take for positions, normals or colours, given once). `what` names the
/// argument in messages.
PointCloud cloud_from_arrays(const pyb::object& points, const pyb::object& colors,
                             const pyb::object& normals, const pyb::object& attributes,
                             const char* what = "points");

/// A cloud argument: a slampost.Cloud (used in place, no copy) or an (N, 3) array (copied).
/// `holder` keeps a converted cloud alive; the returned reference points into it or into the
/// Python object.
const PointCloud& cloud_arg(const pyb::handle& obj, PointCloud& holder, const char* what);

/// A trajectory argument: a slampost.Trajectory (no copy), an (N, 8) TUM array (copied:
/// stamp x y z qx qy qz qw) or a path (read with the file readers, format detected).
const Trajectory& trajectory_arg(const pyb::handle& obj, Trajectory& holder, const char* what);

/// Whether obj names a file: str, bytes or os.PathLike.
bool is_path(const pyb::handle& obj);
/// A file-system path from str, bytes or os.PathLike (its os.fsencode bytes); ParameterError
/// for anything else.
std::filesystem::path path_arg(const pyb::handle& obj);

/// A Trajectory from positions (N, 3), orientations (N, 4) x y z w or None (identity), stamps
/// (N,) or None; copied. A non-finite row or a zero quaternion is an InputError naming the row
/// (the file readers refuse them too); quaternions are normalised.
Trajectory trajectory_from_arrays(const pyb::object& positions, const pyb::object& orientations,
                                  const pyb::object& stamps);
/// A Trajectory from an (N, 8) TUM array t x y z qx qy qz qw.
Trajectory trajectory_from_tum(const pyb::handle& obj, const char* what);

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

/// A mesh's vertices ((N, 3) float32) or triangles ((M, 3) uint32), a read-only view owned by
/// `base`; None for no mesh.
pyb::object mesh_vertices(const TriangleMesh* mesh, const pyb::handle& base);
pyb::object mesh_faces(const TriangleMesh* mesh, const pyb::handle& base);

/// A reference argument (evaluate, process): a path (a mesh or a cloud file, read with the
/// file readers), a slampost.Cloud or an (N, 3) array.
TriangleMesh reference_arg(const pyb::handle& obj);

/// A stage parameter's value for Python: an int (Integer), a float, a bool, a str, or a length as a
/// float (map units) or "Nx" text.
pyb::object param_value(const pipeline::ParamSpec& spec, const pipeline::ParamValue& v);

/// json.loads of a JSON text.
pyb::object json_loads(const std::string& text);
/// A JSON value as the Python object json.loads would give.
pyb::object to_python(const nlohmann::ordered_json& j);
/// A Python object (dict, list, str, number, bool, None; numpy scalars and arrays, paths) as
/// JSON text, for the YAML parsers (JSON is YAML): one key per line, so that a message's line
/// number points at the key.
std::string to_json_text(const pyb::handle& obj);

/// The array, marked read-only (result arrays: views of a result that describe it).
pyb::array read_only(pyb::array a);

/// The Parallel of a `threads=` argument (0: every core), checked.
Parallel parallel_of(int threads);

}  // namespace slampost::py
