// stella_vslam / OpenVSLAM map databases (msgpack, as stella_vslam's map_database_io_msgpack
// writes them with nlohmann::json::to_msgpack): read with msgpack-c (Debian's
// libmsgpack-cxx-dev), written with its packer.
//
// The file is one map: "cameras" {name: {model_type, cols, rows, fx, fy, cx, cy, k1, ...}},
// "keyframes" {"<id>": {ts, cam, rot_cw [x y z w], trans_cw [x y z], lm_ids [landmark id per
// keypoint, -1 none], ...}}, "landmarks" {"<id>": {pos_w [x y z], 1st_keyfrm, ref_keyfrm, n_vis,
// n_fnd}}, and more keys that are not read (orb_params, *_next_id, keypoints, descriptors).
#include <msgpack.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <unordered_map>

#include "model_builder.hpp"
#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/sparse_model.hpp"

namespace slampost::io {

namespace {

using Obj = msgpack::object;

/// First pass: msgpack's own parser with a visitor that allocates nothing, to find where the
/// bytes stop being msgpack (a byte offset) and containers that declare more items than the
/// file has bytes.
struct Checker : msgpack::null_visitor {
  std::size_t len = 0;
  std::string problem;
  std::size_t error_at = SIZE_MAX;
  bool size_ok(std::uint32_t n, const char* what) {
    if (n <= len) return true;
    problem = std::string("a ") + what + " declares " + std::to_string(n) +
              " items, more than the file's " + std::to_string(len) + " bytes";
    return false;
  }
  bool start_array(std::uint32_t n) { return size_ok(n, "array"); }
  bool start_map(std::uint32_t n) { return size_ok(n, "map"); }
  void parse_error(std::size_t, std::size_t at) {
    problem = "not msgpack (a reserved type byte)";
    error_at = at;
  }
  void insufficient_bytes(std::size_t, std::size_t at) {
    problem = "the data ends inside a value (truncated)";
    error_at = at;
  }
};

bool reference_all(msgpack::type::object_type, std::size_t, void*) {
  return true;
}

/// Where a value is, as a key path ("keyframes[\"12\"].rot_cw"), for messages.
class Reader {
 public:
  explicit Reader(std::string_view source) : source_(source) {}
  [[noreturn]] void fail(const std::string& path, const std::string& what) const {
    throw InputError(std::string(source_) + ": " + path + ": " + what);
  }
  /// The value of `key` in `map` (at `path`); a key given twice is an error, as in the YAML
  /// readers (a map whose "landmarks" came twice, the first empty, read as 0 points).
  const Obj* find(const Obj& map, std::string_view key, const std::string& path) const {
    const Obj* found = nullptr;
    for (std::uint32_t i = 0; i < map.via.map.size; ++i) {
      const auto& kv = map.via.map.ptr[i];
      if (kv.key.type == msgpack::type::STR &&
          std::string_view(kv.key.via.str.ptr, kv.key.via.str.size) == key) {
        if (found) fail(path, "the key \"" + std::string(key) + "\" is given twice");
        found = &kv.val;
      }
    }
    return found;
  }
  const Obj& need(const Obj& map, std::string_view key, const std::string& path) const {
    const Obj* o = find(map, key, path);
    if (!o) fail(path, "expected the key \"" + std::string(key) + "\"");
    return *o;
  }
  const Obj& map(const Obj& o, const std::string& path) const {
    if (o.type != msgpack::type::MAP) fail(path, "expected a map, found " + type_name(o));
    return o;
  }
  double number(const Obj& o, const std::string& path) const {
    switch (o.type) {
      case msgpack::type::POSITIVE_INTEGER:
        return static_cast<double>(o.via.u64);
      case msgpack::type::NEGATIVE_INTEGER:
        return static_cast<double>(o.via.i64);
      case msgpack::type::FLOAT32:
      case msgpack::type::FLOAT64:
        return o.via.f64;
      default:
        fail(path, "expected a number, found " + type_name(o));
    }
  }
  std::uint64_t id(const Obj& o, const std::string& path) const {
    if (o.type != msgpack::type::POSITIVE_INTEGER)
      fail(path, "expected an id (an unsigned integer), found " + type_name(o));
    return o.via.u64;
  }
  std::string text(const Obj& o, const std::string& path) const {
    if (o.type != msgpack::type::STR) fail(path, "expected a string, found " + type_name(o));
    return {o.via.str.ptr, o.via.str.size};
  }
  /// A fixed-length array of numbers.
  void numbers(const Obj& o, std::size_t n, double* out, const std::string& path) const {
    if (o.type != msgpack::type::ARRAY || o.via.array.size != n)
      fail(path, "expected an array of " + std::to_string(n) + " numbers, found " + type_name(o));
    for (std::size_t i = 0; i < n; ++i)
      out[i] = number(o.via.array.ptr[i], path + "[" + std::to_string(i) + "]");
  }
  /// A map key that is an id as text ("12").
  std::uint64_t key_id(const Obj& k, const std::string& path) const {
    std::uint64_t v = 0;
    if (k.type != msgpack::type::STR ||
        !detail::parse_uint64(std::string_view(k.via.str.ptr, k.via.str.size), v))
      fail(path, "expected ids as keys (\"0\", \"1\", ...), found " +
                     (k.type == msgpack::type::STR
                          ? detail::quote(std::string_view(k.via.str.ptr, k.via.str.size))
                          : type_name(k)));
    return v;
  }
  static std::string type_name(const Obj& o) {
    switch (o.type) {
      case msgpack::type::NIL:
        return "nil";
      case msgpack::type::BOOLEAN:
        return "a boolean";
      case msgpack::type::POSITIVE_INTEGER:
      case msgpack::type::NEGATIVE_INTEGER:
        return "an integer";
      case msgpack::type::FLOAT32:
      case msgpack::type::FLOAT64:
        return "a float";
      case msgpack::type::STR:
        return "a string";
      case msgpack::type::BIN:
        return "binary data";
      case msgpack::type::ARRAY:
        return "an array of " + std::to_string(o.via.array.size);
      case msgpack::type::MAP:
        return "a map of " + std::to_string(o.via.map.size);
      case msgpack::type::EXT:
        return "an extension value";
    }
    return "?";
  }

 private:
  std::string_view source_;
};

// The intrinsics of each stella_vslam camera model, in the order ModelCamera::params holds them.
const std::vector<std::string_view>& camera_keys(std::string_view model) {
  static const std::vector<std::string_view> perspective{"fx", "fy", "cx", "cy", "k1",
                                                         "k2", "p1", "p2", "k3"},
      fisheye{"fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"},
      division{"fx", "fy", "cx", "cy", "distortion"}, none{};
  if (model == "Perspective") return perspective;
  if (model == "Fisheye") return fisheye;
  if (model == "RadialDivision") return division;
  return none;
}

void read_cameras(const Reader& r, const Obj& cams, detail::RawModel& raw,
                  std::unordered_map<std::string, std::uint32_t>& index) {
  for (std::uint32_t i = 0; i < cams.via.map.size; ++i) {
    const auto& kv = cams.via.map.ptr[i];
    ModelCamera c;
    c.name = r.text(kv.key, "cameras (a key)");
    const std::string path = "cameras[\"" + c.name + "\"]";
    const Obj& v = r.map(kv.val, path);
    c.id = raw.cameras.size();
    c.model = r.text(r.need(v, "model_type", path), path + ".model_type");
    if (const Obj* o = r.find(v, "cols", path)) c.width = r.id(*o, path + ".cols");
    if (const Obj* o = r.find(v, "rows", path)) c.height = r.id(*o, path + ".rows");
    if (camera_keys(c.model).empty() && c.model != "Equirectangular")
      r.fail(path + ".model_type", "unknown camera model " + detail::quote(c.model) +
                                       ", expected Perspective, Fisheye, RadialDivision or "
                                       "Equirectangular");
    for (const std::string_view k : camera_keys(c.model)) {
      const std::string at = path + "." + std::string(k);
      const double x = r.number(r.need(v, k, path), at);
      // Focal lengths positive, every intrinsic finite: a NaN or 0 went on into COLMAP models.
      if (!std::isfinite(x) || ((k == "fx" || k == "fy") && !(x > 0)))
        r.fail(at, "expected a finite" + std::string(k == "fx" || k == "fy" ? ", positive" : "") +
                       " number, found " + std::to_string(x));
      c.params.push_back(x);
    }
    index.emplace(c.name, static_cast<std::uint32_t>(raw.cameras.size()));
    raw.cameras.push_back(std::move(c));
  }
}

}  // namespace

SparseModel parse_stella_msgpack(std::string_view bytes, std::string_view source) {
  Checker check;
  check.len = bytes.size();
  std::size_t off = 0;
  const bool parsed = msgpack::parse(bytes.data(), bytes.size(), off, check);
  if (!parsed || !check.problem.empty()) {
    const std::size_t at = check.error_at != SIZE_MAX ? check.error_at : off;
    throw_input_error({source, 0, at},
                      "stella_vslam map database: " +
                          (check.problem.empty() ? std::string("not msgpack") : check.problem));
  }
  msgpack::object_handle h;
  try {
    const std::size_t n = bytes.size();
    std::size_t o2 = 0;
    h = msgpack::unpack(bytes.data(), n, o2, reference_all, nullptr,
                        msgpack::unpack_limit(n, n, n, n, n, 64));
  } catch (const std::exception& e) {
    throw_input_error({source, 0, 0}, std::string("stella_vslam map database: ") + e.what());
  }
  const Reader r(source);
  const Obj& top = r.map(h.get(), "the file");
  detail::RawModel raw;
  raw.format = ModelFormat::StellaVslam;
  raw.report.format = "stella_vslam";
  raw.report.encoding = "msgpack";
  if (off < bytes.size())
    raw.report.notes.push_back(std::to_string(bytes.size() - off) +
                               " bytes after the map database ignored");
  std::unordered_map<std::string, std::uint32_t> cam_index;
  read_cameras(r, r.map(r.need(top, "cameras", "the file"), "cameras"), raw, cam_index);
  // Landmarks first: their ids give the points' slots.
  const Obj& lms = r.map(r.need(top, "landmarks", "the file"), "landmarks");
  std::unordered_map<std::uint64_t, std::uint32_t> slot;
  for (std::uint32_t i = 0; i < lms.via.map.size; ++i) {
    const auto& kv = lms.via.map.ptr[i];
    const std::uint64_t id = r.key_id(kv.key, "landmarks");
    const std::string path = "landmarks[\"" + std::to_string(id) + "\"]";
    if (!slot.emplace(id, static_cast<std::uint32_t>(raw.point_ids.size())).second)
      r.fail(path, "the id appears twice");
    const Obj& v = r.map(kv.val, path);
    double p[3];
    r.numbers(r.need(v, "pos_w", path), 3, p, path + ".pos_w");
    raw.point_ids.push_back(id);
    raw.positions.push_back({p[0], p[1], p[2]});
    raw.first_ids.push_back(r.id(r.need(v, "1st_keyfrm", path), path + ".1st_keyfrm"));
    const Obj* ref = r.find(v, "ref_keyfrm", path);
    raw.ref_ids.push_back(ref ? r.id(*ref, path + ".ref_keyfrm") : UINT64_MAX);
    const auto count = [&](const char* key) {
      const Obj* o = r.find(v, key, path);
      const std::uint64_t n = o ? r.id(*o, path + "." + key) : 0;
      return static_cast<std::uint32_t>(std::min<std::uint64_t>(n, UINT32_MAX));
    };
    raw.visible.push_back(count("n_vis"));
    raw.found.push_back(count("n_fnd"));
  }
  // Keyframes, and the observations from their lm_ids.
  const Obj& kfs = r.map(r.need(top, "keyframes", "the file"), "keyframes");
  std::vector<std::pair<std::uint32_t, std::uint64_t>> seen;  // (point slot, keyframe id)
  std::unordered_map<std::uint64_t, char> kf_ids;
  std::size_t unknown = 0;
  for (std::uint32_t i = 0; i < kfs.via.map.size; ++i) {
    const auto& kv = kfs.via.map.ptr[i];
    detail::RawKeyframe k;
    k.id = r.key_id(kv.key, "keyframes");
    const std::string path = "keyframes[\"" + std::to_string(k.id) + "\"]";
    if (!kf_ids.emplace(k.id, 0).second) r.fail(path, "the id appears twice");
    const Obj& v = r.map(kv.val, path);
    k.name = std::to_string(k.id);
    k.stamp = r.number(r.need(v, "ts", path), path + ".ts");
    const std::string cam = r.text(r.need(v, "cam", path), path + ".cam");
    const auto c = cam_index.find(cam);
    if (c == cam_index.end())
      r.fail(path + ".cam", "names camera \"" + cam + "\", which \"cameras\" lacks");
    k.camera = c->second;
    double q[4], t[3];
    r.numbers(r.need(v, "rot_cw", path), 4, q, path + ".rot_cw");
    r.numbers(r.need(v, "trans_cw", path), 3, t, path + ".trans_cw");
    k.q_cw = Eigen::Quaterniond(q[3], q[0], q[1], q[2]);  // stored x y z w
    k.t_cw = {t[0], t[1], t[2]};
    if (!(k.q_cw.coeffs().allFinite() && k.t_cw.allFinite() && k.q_cw.norm() > 1e-12) ||
        !std::isfinite(k.stamp))
      r.fail(path, "expected a finite stamp, a finite non-zero rot_cw and a finite trans_cw");
    const Obj& ids = r.need(v, "lm_ids", path);
    if (ids.type != msgpack::type::ARRAY)
      r.fail(path + ".lm_ids", "expected an array, found " + Reader::type_name(ids));
    for (std::uint32_t j = 0; j < ids.via.array.size; ++j) {
      const Obj& e = ids.via.array.ptr[j];
      if (e.type == msgpack::type::NEGATIVE_INTEGER) continue;  // -1: no landmark
      const auto s = slot.find(r.id(e, path + ".lm_ids[" + std::to_string(j) + "]"));
      if (s == slot.end()) {
        ++unknown;
        continue;
      }
      seen.emplace_back(s->second, k.id);
    }
    raw.keyframes.push_back(std::move(k));
  }
  if (unknown)
    raw.report.notes.push_back(std::to_string(unknown) +
                               " keyframe observations name a landmark the file lacks (ignored)");
  // Observations as CSR over the points, keyframes by id.
  std::sort(seen.begin(), seen.end());
  const std::size_t n = raw.point_ids.size();
  raw.obs_offsets.assign(n + 1, 0);
  for (const auto& s : seen) ++raw.obs_offsets[s.first + 1];
  for (std::size_t i = 0; i < n; ++i) raw.obs_offsets[i + 1] += raw.obs_offsets[i];
  for (const auto& s : seen) raw.obs_ids.push_back(s.second);
  return detail::assemble(std::move(raw));
}

namespace {

using Packer = msgpack::packer<msgpack::sbuffer>;

/// A COLMAP camera as the stella_vslam model with the same projection (the pinhole and radial
/// ones and OPENCV: Perspective; OPENCV_FISHEYE: Fisheye), named by its id; a stella_vslam
/// camera as it is.
ModelCamera as_stella_camera(const ModelCamera& c) {
  const std::vector<double>& p = c.params;
  ModelCamera o = c;
  const auto perspective = [&](double fx, double fy, double cx, double cy, double k1, double k2,
                               double p1, double p2, double k3) {
    o.model = "Perspective";
    o.params = {fx, fy, cx, cy, k1, k2, p1, p2, k3};
  };
  if (c.model == "SIMPLE_PINHOLE" && p.size() == 3) {
    perspective(p[0], p[0], p[1], p[2], 0, 0, 0, 0, 0);
  } else if (c.model == "PINHOLE" && p.size() == 4) {
    perspective(p[0], p[1], p[2], p[3], 0, 0, 0, 0, 0);
  } else if (c.model == "SIMPLE_RADIAL" && p.size() == 4) {
    perspective(p[0], p[0], p[1], p[2], p[3], 0, 0, 0, 0);
  } else if (c.model == "RADIAL" && p.size() == 5) {
    perspective(p[0], p[0], p[1], p[2], p[3], p[4], 0, 0, 0);
  } else if (c.model == "OPENCV" && p.size() == 8) {
    perspective(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], 0);
  } else if (c.model == "FULL_OPENCV" && p.size() == 12 && p[9] == 0 && p[10] == 0 && p[11] == 0) {
    perspective(p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8]);
  } else if (c.model == "OPENCV_FISHEYE" && p.size() == 8) {
    o.model = "Fisheye";
  } else if (camera_keys(c.model).size() != p.size() && c.model != "Equirectangular") {
    throw ParameterError("stella_vslam writer: camera \"" + c.name + "\" (" + c.model + ", " +
                         std::to_string(p.size()) +
                         " parameters) has no stella_vslam camera model");
  }
  return o;
}

void pack_str(Packer& p, std::string_view s) {
  p.pack_str(static_cast<std::uint32_t>(s.size()));
  p.pack_str_body(s.data(), static_cast<std::uint32_t>(s.size()));
}

}  // namespace

std::string serialize_stella_msgpack(const SparseModel& m) {
  const PointCloud& c = m.points;
  c.validate();
  const std::size_t K = m.keyframes.size(), n = c.size();
  std::vector<ModelCamera> cameras;
  for (const auto& cam : m.cameras) cameras.push_back(as_stella_camera(cam));
  if (cameras.empty())
    cameras.push_back({0, "camera", "Perspective", 640, 480, {640, 640, 320, 240, 0, 0, 0, 0, 0}});
  const IndexList* list = c.find_list("keyframes");
  const Attribute* pid = c.find_attribute("point_id");
  const Attribute* first = c.find_attribute("first_keyframe");
  const Attribute* vis = c.find_attribute("visible");
  const Attribute* fnd = c.find_attribute("found");
  auto kf_id = [&](std::size_t k) {
    return m.keyframe_ids.size() == K ? m.keyframe_ids[k] : static_cast<std::uint64_t>(k);
  };
  auto point_id = [&](std::size_t i) {
    return pid ? static_cast<std::uint64_t>(pid->values[i]) : static_cast<std::uint64_t>(i);
  };
  std::vector<std::vector<std::uint64_t>> lm_ids(K);
  if (list)
    for (std::size_t i = 0; i < n; ++i)
      for (const std::uint32_t k : list->of(i)) {
        if (k >= K)
          throw ParameterError("stella_vslam writer: point " + std::to_string(i) +
                               " lists keyframe " + std::to_string(k) + " of " + std::to_string(K));
        lm_ids[k].push_back(point_id(i));
      }
  msgpack::sbuffer buf;
  Packer p(buf);
  // The top-level keys and those of keyframes and landmarks in the order nlohmann::json writes
  // them (sorted).
  p.pack_map(6);
  pack_str(p, "cameras");
  p.pack_map(static_cast<std::uint32_t>(cameras.size()));
  std::map<std::string, const ModelCamera*> by_name;
  for (const auto& cam : cameras) by_name[cam.name] = &cam;
  if (by_name.size() != cameras.size())
    throw ParameterError("stella_vslam writer: two cameras share a name");
  for (const auto& [name, cam] : by_name) {
    const auto& keys = camera_keys(cam->model);
    if (keys.size() != cam->params.size())
      throw ParameterError("stella_vslam writer: camera \"" + name + "\" (" + cam->model +
                           ") has " + std::to_string(cam->params.size()) +
                           " parameters, expected " + std::to_string(keys.size()));
    std::map<std::string, double> num;
    for (std::size_t j = 0; j < keys.size(); ++j) num[std::string(keys[j])] = cam->params[j];
    pack_str(p, name);
    p.pack_map(static_cast<std::uint32_t>(num.size() + 3));
    pack_str(p, "cols"), p.pack_uint64(cam->width);
    for (const auto& [k, v] : num) pack_str(p, k), p.pack_double(v);
    pack_str(p, "model_type"), pack_str(p, cam->model);
    pack_str(p, "rows"), p.pack_uint64(cam->height);
  }
  // Keyframes and landmarks keyed by their ids as text, in text order (as std::map does).
  std::map<std::string, std::size_t> kf_order, lm_order;
  for (std::size_t k = 0; k < K; ++k) kf_order[std::to_string(kf_id(k))] = k;
  for (std::size_t i = 0; i < n; ++i) lm_order[std::to_string(point_id(i))] = i;
  if (kf_order.size() != K || lm_order.size() != n)
    throw ParameterError("stella_vslam writer: ids are not unique");
  // The next free id: one above the largest.
  const auto next_id = [](std::size_t count, const auto& id) {
    std::uint64_t next = 0;
    for (std::size_t i = 0; i < count; ++i) next = std::max<std::uint64_t>(next, id(i) + 1);
    return next;
  };
  pack_str(p, "keyframe_next_id");
  p.pack_uint64(next_id(K, kf_id));
  pack_str(p, "keyframes");
  p.pack_map(static_cast<std::uint32_t>(K));
  for (const auto& [key, k] : kf_order) {
    const Eigen::Quaterniond q = m.keyframes.orientations[k].conjugate();
    const Eigen::Vector3d t = -(q * m.keyframes.positions[k]);
    const std::size_t ci = m.keyframe_camera.size() == K ? m.keyframe_camera[k] : 0;
    if (ci >= cameras.size())
      throw ParameterError("stella_vslam writer: keyframe " + std::to_string(k) +
                           " names camera slot " + std::to_string(ci));
    pack_str(p, key);
    p.pack_map(6);
    pack_str(p, "cam"), pack_str(p, cameras[ci].name);
    pack_str(p, "lm_ids");
    p.pack_array(static_cast<std::uint32_t>(lm_ids[k].size()));
    for (const auto id : lm_ids[k]) p.pack_uint64(id);
    pack_str(p, "n_keypts"), p.pack_uint64(lm_ids[k].size());
    pack_str(p, "rot_cw");
    p.pack_array(4);
    for (const double v : {q.x(), q.y(), q.z(), q.w()}) p.pack_double(v);
    pack_str(p, "trans_cw");
    p.pack_array(3);
    for (const double v : {t.x(), t.y(), t.z()}) p.pack_double(v);
    pack_str(p, "ts"),
        p.pack_double(m.keyframes.has_stamps() ? m.keyframes.stamps[k] : static_cast<double>(k));
  }
  pack_str(p, "landmark_next_id");
  p.pack_uint64(next_id(n, point_id));
  pack_str(p, "landmarks");
  p.pack_map(static_cast<std::uint32_t>(n));
  for (const auto& [key, i] : lm_order) {
    std::uint64_t f = 0;
    if (first && first->values[i] >= 0 && first->values[i] < static_cast<double>(K))
      f = kf_id(static_cast<std::size_t>(first->values[i]));
    else if (list && !list->of(i).empty())
      f = kf_id(list->of(i).front());
    pack_str(p, key);
    p.pack_map(5);
    pack_str(p, "1st_keyfrm"), p.pack_uint64(f);
    pack_str(p, "n_fnd"), p.pack_uint64(fnd ? static_cast<std::uint64_t>(fnd->values[i]) : 0);
    pack_str(p, "n_vis"), p.pack_uint64(vis ? static_cast<std::uint64_t>(vis->values[i]) : 0);
    pack_str(p, "pos_w");
    p.pack_array(3);
    for (int d = 0; d < 3; ++d) p.pack_double(static_cast<double>(c.positions[i][d]));
    pack_str(p, "ref_keyfrm"), p.pack_uint64(f);
  }
  pack_str(p, "orb_params");
  p.pack_map(0);
  return std::string(buf.data(), buf.size());
}

}  // namespace slampost::io
