#include "slampost/io/sparse_model.hpp"

#include <algorithm>
#include <numeric>
#include <unordered_map>

#include "model_builder.hpp"
#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"

namespace slampost::io {

namespace fs = std::filesystem;

std::string_view to_string(ModelFormat f) {
  switch (f) {
    case ModelFormat::ColmapText:
      return "colmap text";
    case ModelFormat::ColmapBinary:
      return "colmap binary";
    case ModelFormat::StellaVslam:
      return "stella_vslam msgpack";
  }
  return "?";
}

namespace detail {

bool stamp_from_name(std::string_view name, double& seconds) {
  const std::size_t slash = name.find_last_of("/\\");
  if (slash != std::string_view::npos) name.remove_prefix(slash + 1);
  // The stem: up to the last '.' that is followed by a non-digit (the extension).
  std::string_view stem = name;
  if (const std::size_t dot = name.find_last_of('.'); dot != std::string_view::npos) {
    const std::string_view ext = name.substr(dot + 1);
    if (!ext.empty() &&
        !std::all_of(ext.begin(), ext.end(), [](char c) { return c >= '0' && c <= '9'; }))
      stem = name.substr(0, dot);
  }
  if (stem.empty()) return false;
  std::size_t digits = 0, points = 0;
  for (const char c : stem) {
    if (c >= '0' && c <= '9')
      ++digits;
    else if (c == '.')
      ++points;
    else
      return false;
  }
  if (points > 1 || (points == 0 && digits < 9)) return false;
  double v = 0;
  if (!parse_double(stem, v) || !std::isfinite(v)) return false;
  // An integer: seconds, milliseconds, microseconds or nanoseconds since 1970, whichever puts it
  // before the year 2286 (1e10 s).
  for (int k = 0; points == 0 && k < 3 && v >= 1e10; ++k) v *= 1e-3;
  seconds = v;
  return true;
}

namespace {

/// The keyframes of `raw` in model order (COLMAP: in time order when every name is a time,
/// else in name order; then by id) into m.keyframes and its names, ids and cameras. Returns
/// each keyframe id's index in that order.
std::unordered_map<std::uint64_t, std::uint32_t> assemble_keyframes(RawModel& raw, SparseModel& m) {
  const std::size_t K = raw.keyframes.size();
  bool stamped = K > 0;
  for (RawKeyframe& f : raw.keyframes) {
    if (raw.format != ModelFormat::StellaVslam)
      stamped = stamp_from_name(f.name, f.stamp) && stamped;
    stamped = stamped && std::isfinite(f.stamp);
  }
  std::vector<std::uint32_t> order(K);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    const RawKeyframe &x = raw.keyframes[a], &y = raw.keyframes[b];
    if (raw.order_by_name && stamped && x.stamp != y.stamp) return x.stamp < y.stamp;
    if (raw.order_by_name && !stamped && x.name != y.name) return x.name < y.name;
    return x.id < y.id;
  });
  std::unordered_map<std::uint64_t, std::uint32_t> index_of;
  index_of.reserve(K);
  for (std::uint32_t k = 0; k < K; ++k) index_of.emplace(raw.keyframes[order[k]].id, k);
  Trajectory& t = m.keyframes;
  t.source_format = raw.format == ModelFormat::StellaVslam ? "stella_vslam" : "colmap";
  t.frame = "model";
  for (std::uint32_t k = 0; k < K; ++k) {
    RawKeyframe& f = raw.keyframes[order[k]];
    const Eigen::Quaterniond q = f.q_cw.normalized();
    const Eigen::Vector3d c = -(q.conjugate() * f.t_cw);
    if (stamped)
      t.push_back(f.stamp, c, q.conjugate());
    else
      t.push_back(c, q.conjugate());
    m.keyframe_names.push_back(std::move(f.name));
    m.keyframe_ids.push_back(f.id);
    m.keyframe_camera.push_back(f.camera);
  }
  if (raw.format != ModelFormat::StellaVslam && K > 0 && !stamped)
    m.report.notes.push_back(
        "image names are not times: the keyframes have no stamps (association by order)");
  return index_of;
}

/// The points of `raw` in id order into m.points: positions, colours, the attributes
/// (observations, first_keyframe, point_id, error, visible, found) and the `keyframes` list of
/// keyframe indices (`index_of`). Points with no keyframe are dropped (a note counts them).
void assemble_points(const RawModel& raw,
                     const std::unordered_map<std::uint64_t, std::uint32_t>& index_of,
                     SparseModel& m) {
  const std::size_t n = raw.point_ids.size();
  std::vector<std::uint32_t> po(n);
  std::iota(po.begin(), po.end(), 0u);
  std::sort(po.begin(), po.end(),
            [&](std::uint32_t a, std::uint32_t b) { return raw.point_ids[a] < raw.point_ids[b]; });
  PointCloud& c = m.points;
  IndexList list{"keyframes", {0}, {}};
  std::vector<double> obs, first, ids, err, vis, fnd;
  std::vector<std::uint32_t> entries;
  std::size_t dropped = 0, repeats = 0;
  const auto index = [&](std::uint64_t id) {
    const auto it = index_of.find(id);
    return it == index_of.end() ? -1.0 : static_cast<double>(it->second);
  };
  for (const std::uint32_t i : po) {
    entries.clear();
    for (std::uint32_t j = raw.obs_offsets[i]; j < raw.obs_offsets[i + 1]; ++j)
      entries.push_back(index_of.at(raw.obs_ids[j]));
    std::sort(entries.begin(), entries.end());
    const std::size_t listed = entries.size();
    entries.erase(std::unique(entries.begin(), entries.end()), entries.end());
    repeats += listed - entries.size();
    double f = entries.empty() ? -1.0 : entries.front();
    if (!raw.first_ids.empty()) {
      const double a = index(raw.first_ids[i]), b = index(raw.ref_ids[i]);
      f = a >= 0 ? a : (b >= 0 ? b : f);
    }
    if (f < 0) {
      ++dropped;
      continue;
    }
    c.positions.push_back(raw.positions[i].cast<float>());
    if (!raw.colors.empty()) c.colors.push_back(raw.colors[i]);
    list.push_back(entries);
    obs.push_back(static_cast<double>(entries.size()));
    first.push_back(f);
    ids.push_back(static_cast<double>(raw.point_ids[i]));
    if (!raw.errors.empty()) err.push_back(raw.errors[i]);
    if (!raw.visible.empty()) vis.push_back(raw.visible[i]), fnd.push_back(raw.found[i]);
  }
  m.report.points_in_file = n;
  if (repeats)
    m.report.notes.push_back(std::to_string(repeats) +
                             " observations repeat a keyframe of their point (two keypoints of "
                             "one image): each keyframe is listed once");
  if (dropped)
    m.report.notes.push_back(std::to_string(dropped) +
                             " points observed by no keyframe of the model dropped");
  c.attributes.push_back({"observations", ScalarType::Int32, std::move(obs)});
  c.attributes.push_back({"first_keyframe", ScalarType::Int32, std::move(first)});
  c.attributes.push_back({"point_id", ScalarType::UInt64, std::move(ids)});
  if (!raw.errors.empty()) c.attributes.push_back({"error", ScalarType::Float64, std::move(err)});
  if (!raw.visible.empty()) {
    c.attributes.push_back({"visible", ScalarType::UInt32, std::move(vis)});
    c.attributes.push_back({"found", ScalarType::UInt32, std::move(fnd)});
  }
  c.lists.push_back(std::move(list));
}

}  // namespace

SparseModel assemble(RawModel&& raw) {
  SparseModel m;
  m.format = raw.format;
  m.report = std::move(raw.report);
  m.cameras = std::move(raw.cameras);
  const std::unordered_map<std::uint64_t, std::uint32_t> index_of = assemble_keyframes(raw, m);
  assemble_points(raw, index_of, m);
  // Non-finite positions: dropped as every reader does.
  m.report.dropped_non_finite = m.points.remove_non_finite();
  return m;
}

}  // namespace detail

namespace {

const char* const kColmapFiles[3] = {"cameras", "images", "points3D"};

/// The folder holding a COLMAP model at or under `dir`, with its extension (".bin"/".txt");
/// empty when none.
std::pair<fs::path, std::string> colmap_folder(const fs::path& dir) {
  for (const fs::path& d : {dir, dir / "sparse" / "0", dir / "0", dir / "sparse"}) {
    for (const char* ext : {".bin", ".txt"}) {
      bool all = true;
      for (const char* f : kColmapFiles)
        all = all && fs::is_regular_file(d / (std::string(f) + ext));
      if (all) return {d, ext};
    }
  }
  return {};
}

}  // namespace

std::string why_not_a_model(const fs::path& dir) {
  std::error_code ec;
  for (const fs::path& d : {dir, dir / "sparse" / "0", dir / "0", dir / "sparse"}) {
    std::vector<std::string> found, missing_bin, missing_txt;
    for (const char* f : kColmapFiles)
      for (const char* ext : {".bin", ".txt"}) {
        const std::string name = std::string(f) + ext;
        if (fs::is_regular_file(d / name, ec))
          found.push_back(name);
        else
          (std::string(ext) == ".bin" ? missing_bin : missing_txt).push_back(name);
      }
    if (found.empty()) continue;
    const auto list = [](const std::vector<std::string>& v) {
      std::string t;
      for (std::size_t i = 0; i < v.size(); ++i)
        t += (i == 0 ? "" : i + 1 == v.size() ? " and " : ", ") + v[i];
      return t;
    };
    const std::vector<std::string>& missing =
        missing_bin.size() <= missing_txt.size() ? missing_bin : missing_txt;
    const bool mixed = missing_bin.size() < 3 && missing_txt.size() < 3;
    return d.string() + ": an incomplete COLMAP model: " + list(missing) + " missing (found " +
           list(found) + (mixed ? "; the three files must be all .bin or all .txt)" : ")");
  }
  const bool empty = fs::is_empty(dir, ec);
  return dir.string() + ": " + (empty ? "an empty folder" : "a folder") +
         ", expected a COLMAP model (cameras, images and points3D, all .bin or all .txt, there "
         "or in sparse/0 or 0)";
}

namespace {

bool is_colmap_file(const fs::path& p) {
  const std::string stem = p.stem().string(), ext = p.extension().string();
  return (ext == ".bin" || ext == ".txt") &&
         (stem == "cameras" || stem == "images" || stem == "points3D");
}

bool opens_msgpack_map(const fs::path& p) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) return false;
  std::FILE* f = std::fopen(p.c_str(), "rb");
  if (!f) return false;
  const int c = std::fgetc(f);
  std::fclose(f);
  return (c >= 0x80 && c <= 0x8f) || c == 0xde || c == 0xdf;
}

}  // namespace

bool is_sparse_model(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return !colmap_folder(path).first.empty();
  if (is_colmap_file(path) && !colmap_folder(path.parent_path()).first.empty()) return true;
  // A .msg file is a stella_vslam map whatever it starts with (its reader says what is wrong).
  if (path.extension() == ".msg" && fs::is_regular_file(path, ec)) return true;
  return opens_msgpack_map(path);
}

SparseModel read_sparse_model(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_directory(path, ec) && !is_colmap_file(path)) {
    if (!fs::exists(path, ec)) throw InputError(path.string() + ": no such file or folder");
    if (!opens_msgpack_map(path) && path.extension() != ".msg")
      throw InputError(path.string() +
                       ": not a sparse model (expected a stella_vslam msgpack map database, or a "
                       "COLMAP folder with cameras, images and points3D .bin or .txt)");
    const huge_vector<char> b = read_file_bytes(path);
    return parse_stella_msgpack(std::string_view(b.data(), b.size()), path.string());
  }
  const fs::path dir = fs::is_directory(path, ec) ? path : path.parent_path();
  const auto [folder, ext] = colmap_folder(dir);
  if (folder.empty()) throw InputError(why_not_a_model(dir));
  std::array<huge_vector<char>, 3> bytes;
  std::array<std::string_view, 3> views;
  for (int i = 0; i < 3; ++i) {
    bytes[i] = read_file_bytes(folder / (std::string(kColmapFiles[i]) + ext));
    views[i] = std::string_view(bytes[i].data(), bytes[i].size());
  }
  const std::string source = folder.string();
  SparseModel m = ext == ".bin" ? parse_colmap_binary(views[0], views[1], views[2], source)
                                : parse_colmap_text(views[0], views[1], views[2], source);
  if (ext == ".bin" && fs::is_regular_file(folder / "points3D.txt"))
    m.report.notes.push_back("read the .bin files (the .txt files beside them were not read)");
  return m;
}

MapData read_map(const fs::path& path, const ReadOptions& opt) {
  MapData d;
  if (opt.format == CloudFormat::Auto && is_sparse_model(path)) {
    SparseModel m = read_sparse_model(path);
    d.cloud = std::move(m.points);
    d.report = std::move(m.report);
    d.keyframes = std::move(m.keyframes);
    return d;
  }
  MeshData m = read_mesh(path, opt);
  if (!m.mesh.triangles.empty())
    m.report.notes.push_back(std::to_string(m.mesh.triangles.size()) +
                             " triangles ignored: read as a point cloud");
  d.cloud = std::move(m.mesh.vertices);
  d.report = std::move(m.report);
  return d;
}

void write_colmap_model(const fs::path& dir, const SparseModel& model, bool binary,
                        const std::vector<fs::path>& inputs) {
  // An input model's folder is refused as a whole: writing .txt beside its .bin (or the other
  // way round) would leave a folder that reads as the old model.
  std::error_code ec;
  for (const fs::path& in : inputs) {
    const fs::path from = fs::is_directory(in, ec) ? colmap_folder(in).first
                          : is_colmap_file(in)     ? in.parent_path()
                                                   : fs::path();
    if (!from.empty() && fs::exists(dir, ec) && fs::equivalent(from, dir, ec) && !ec)
      throw ParameterError("refusing to write a COLMAP model into " + dir.string() +
                           ": the input model " + in.string() + " is read from there");
  }
  // A model goes into a new or empty folder, or over a model: never among other files.
  if (fs::exists(dir, ec)) {
    if (!fs::is_directory(dir, ec))
      throw ParameterError(dir.string() + ": exists and is not a folder (a COLMAP model is one)");
    for (const auto& e : fs::directory_iterator(dir, ec))
      if (!e.is_regular_file(ec) || !is_colmap_file(e.path()))
        throw ParameterError(dir.string() + ": is a folder holding other files (" +
                             e.path().filename().string() +
                             "): a COLMAP model is written into a new or empty folder, or over a "
                             "model");
  }
  const std::array<std::string, 3> files = serialize_colmap(model, binary);
  fs::create_directories(dir);
  for (int i = 0; i < 3; ++i) {
    const fs::path p = dir / (std::string(kColmapFiles[i]) + (binary ? ".bin" : ".txt"));
    ensure_not_input(p, inputs);
    write_file_atomic(p, files[i]);
  }
}

ModelStats model_stats(const SparseModel& m) {
  ModelStats s;
  s.points = m.points.size();
  s.keyframes = m.keyframes.size();
  s.cameras = m.cameras.size();
  const IndexList* l = m.points.find_list("keyframes");
  if (!l || s.points == 0) return s;
  std::vector<std::size_t> track(s.points);
  for (std::size_t i = 0; i < s.points; ++i) track[i] = l->of(i).size();
  s.observations = l->values.size();
  s.mean_track = static_cast<double>(s.observations) / static_cast<double>(s.points);
  std::vector<std::size_t> sorted = track;
  std::sort(sorted.begin(), sorted.end());
  const std::size_t h = s.points / 2;
  s.median_track = s.points % 2 ? static_cast<double>(sorted[h])
                                : 0.5 * static_cast<double>(sorted[h - 1] + sorted[h]);
  s.min_track = sorted.front();
  s.max_track = sorted.back();
  for (const auto t : track) s.points_2plus += t >= 2, s.points_3plus += t >= 3;
  if (s.keyframes)
    s.mean_points_per_keyframe =
        static_cast<double>(s.observations) / static_cast<double>(s.keyframes);
  if (const Attribute* e = m.points.find_attribute("error")) {
    double sum = 0;
    for (const double v : e->values) sum += v;
    s.mean_error = sum / static_cast<double>(s.points);
  }
  return s;
}

}  // namespace slampost::io
