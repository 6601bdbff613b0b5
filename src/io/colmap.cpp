// COLMAP sparse models: cameras, images, points3D, as text (.txt) or binary (.bin, little
// endian), in the layout COLMAP's own readers and writers use (src/colmap/base/reconstruction.cc
// in COLMAP 3.8): read, bounds-checked, and written.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <optional>
#include <unordered_map>

#include "model_builder.hpp"
#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/sparse_model.hpp"

namespace slampost::io {

namespace {

struct CameraModel {
  int id;
  const char* name;
  int params;
};
// COLMAP's camera models, by model id.
constexpr CameraModel kModels[] = {{0, "SIMPLE_PINHOLE", 3},
                                   {1, "PINHOLE", 4},
                                   {2, "SIMPLE_RADIAL", 4},
                                   {3, "RADIAL", 5},
                                   {4, "OPENCV", 8},
                                   {5, "OPENCV_FISHEYE", 8},
                                   {6, "FULL_OPENCV", 12},
                                   {7, "FOV", 5},
                                   {8, "SIMPLE_RADIAL_FISHEYE", 4},
                                   {9, "RADIAL_FISHEYE", 5},
                                   {10, "THIN_PRISM_FISHEYE", 12},
                                   {11, "RAD_TAN_THIN_PRISM_FISHEYE", 16}};

const CameraModel* model_by_name(std::string_view n) {
  for (const auto& m : kModels)
    if (n == m.name) return &m;
  return nullptr;
}
const CameraModel* model_by_id(std::int64_t id) {
  for (const auto& m : kModels)
    if (id == m.id) return &m;
  return nullptr;
}

std::string known_models() {
  std::string s;
  for (const auto& m : kModels) s += (s.empty() ? "" : ", ") + std::string(m.name);
  return s;
}

/// An empty COLMAP model of that encoding.
detail::RawModel colmap_raw(ModelFormat f) {
  detail::RawModel raw;
  raw.format = f;
  raw.order_by_name = true;
  raw.report.format = "colmap";
  raw.report.encoding = f == ModelFormat::ColmapText ? "text" : "binary";
  return raw;
}

/// Ids seen so far in one file, and the index of each.
using IdIndex = std::unordered_map<std::uint64_t, std::uint32_t>;

/// What the images file told about each image's 2D points (for the tracks' checks).
struct ImageInfo {
  IdIndex index;                        ///< image id -> keyframe slot
  std::vector<std::uint64_t> points2d;  ///< per slot
};

void add_camera(detail::RawModel& raw, IdIndex& cams, ModelCamera c, const SourceLocation& at) {
  if (!cams.emplace(c.id, static_cast<std::uint32_t>(raw.cameras.size())).second)
    throw_input_error(at, "camera id " + std::to_string(c.id) + " appears twice");
  // Every parameter finite and the focal lengths positive (1 for SIMPLE_* and RADIAL*, else
  // fx fy): a NaN or 0 would go on into projections and written models.
  const std::size_t focal = c.model.starts_with("SIMPLE_") || c.model.starts_with("RADIAL") ? 1 : 2;
  for (std::size_t k = 0; k < c.params.size(); ++k)
    if (!std::isfinite(c.params[k]) || (k < focal && !(c.params[k] > 0)))
      throw_input_error(at, "camera " + std::to_string(c.id) + " (" + c.model + "): parameter " +
                                std::to_string(k + 1) + " is " + std::to_string(c.params[k]) +
                                ", expected a finite" +
                                (k < focal ? ", positive focal length" : " number"));
  c.name = std::to_string(c.id);
  raw.cameras.push_back(std::move(c));
}

void add_image(detail::RawModel& raw, ImageInfo& info, const IdIndex& cams, detail::RawKeyframe k,
               std::uint64_t camera_id, std::uint64_t points2d, const SourceLocation& at) {
  const auto cam = cams.find(camera_id);
  if (cam == cams.end())
    throw_input_error(at, "image " + std::to_string(k.id) + " names camera " +
                              std::to_string(camera_id) + ", which the cameras file lacks");
  if (!(k.q_cw.coeffs().allFinite() && k.t_cw.allFinite() && k.q_cw.norm() > 1e-12))
    throw_input_error(at, "image " + std::to_string(k.id) +
                              ": expected a finite, non-zero quaternion and a finite translation");
  if (!info.index.emplace(k.id, static_cast<std::uint32_t>(raw.keyframes.size())).second)
    throw_input_error(at, "image id " + std::to_string(k.id) + " appears twice");
  k.camera = cam->second;
  raw.keyframes.push_back(std::move(k));
  info.points2d.push_back(points2d);
}

/// One track entry of a point; returns false when it names a 2D point the image lacks.
bool add_observation(detail::RawModel& raw, const ImageInfo& info, std::uint64_t image,
                     std::uint64_t point2d, const SourceLocation& at) {
  const auto it = info.index.find(image);
  if (it == info.index.end())
    throw_input_error(
        at, "track names image " + std::to_string(image) + ", which the images file lacks");
  raw.obs_ids.push_back(image);
  return point2d < info.points2d[it->second];
}

void add_point(detail::RawModel& raw, IdIndex& seen, std::uint64_t id, const SourceLocation& at) {
  if (!seen.emplace(id, 0).second)
    throw_input_error(at, "point id " + std::to_string(id) + " appears twice");
  raw.point_ids.push_back(id);
  if (raw.obs_ids.size() > UINT32_MAX)
    throw_input_error(at, "more than 2^32-1 track entries in all");
  raw.obs_offsets.push_back(static_cast<std::uint32_t>(raw.obs_ids.size()));
}

void note_bad_tracks(detail::RawModel& raw, std::size_t bad) {
  if (bad)
    raw.report.notes.push_back(std::to_string(bad) +
                               " track entries name a 2D point their image does not have");
}

// ---- text -------------------------------------------------------------------------------------

/// The data lines of a COLMAP text file ('#' comments and blank lines skipped, except where a
/// line may be empty: an image's 2D points).
class TextLines {
 public:
  TextLines(std::string_view bytes, std::string source) : r_(bytes), source_(std::move(source)) {}
  bool next(std::string_view& line, bool keep_blank = false) {
    while (r_.next(line)) {
      std::size_t i = 0;
      while (i < line.size() && detail::is_space(line[i])) ++i;
      if (i < line.size() && line[i] == '#') continue;
      if (i == line.size() && !keep_blank) continue;
      detail::split(line, toks, false);
      return true;
    }
    return false;
  }
  SourceLocation here() const { return {source_, r_.line(), UINT64_MAX}; }
  [[noreturn]] void fail(const std::string& what) const { throw_input_error(here(), what); }
  double number(std::size_t i, const char* what) const {
    double v = 0;
    if (i >= toks.size() || !detail::parse_double(toks[i], v))
      fail(std::string("expected ") + what +
           (i < toks.size() ? ", found " + detail::quote(toks[i]) : ""));
    return v;
  }
  std::uint64_t id(std::size_t i, const char* what) const {
    std::uint64_t v = 0;
    if (i >= toks.size() || !detail::parse_uint64(toks[i], v))
      fail(std::string("expected ") + what + " (an unsigned integer)" +
           (i < toks.size() ? ", found " + detail::quote(toks[i]) : ""));
    return v;
  }
  std::vector<std::string_view> toks;

 private:
  detail::LineReader r_;
  std::string source_;
};

}  // namespace

SparseModel parse_colmap_text(std::string_view cameras, std::string_view images,
                              std::string_view points3d, std::string_view source) {
  detail::RawModel raw = colmap_raw(ModelFormat::ColmapText);
  const std::string dir = std::string(source) + (source.empty() ? "" : "/");
  IdIndex cams;
  std::string_view line;
  {
    TextLines t(cameras, dir + "cameras.txt");
    while (t.next(line)) {
      ModelCamera c;
      c.id = t.id(0, "CAMERA_ID");
      if (t.toks.size() < 2) t.fail("expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]");
      const CameraModel* m = model_by_name(t.toks[1]);
      if (!m)
        t.fail("unknown camera model " + detail::quote(t.toks[1]) + ", expected one of " +
               known_models());
      c.model = m->name;
      c.width = t.id(2, "WIDTH");
      c.height = t.id(3, "HEIGHT");
      if (t.toks.size() != 4 + static_cast<std::size_t>(m->params))
        t.fail(c.model + " has " + std::to_string(m->params) + " parameters, found " +
               std::to_string(t.toks.size() < 4 ? 0 : t.toks.size() - 4));
      for (int k = 0; k < m->params; ++k)
        c.params.push_back(t.number(4 + static_cast<std::size_t>(k), "a camera parameter"));
      add_camera(raw, cams, std::move(c), t.here());
    }
  }
  ImageInfo info;
  {
    TextLines t(images, dir + "images.txt");
    while (t.next(line)) {
      detail::RawKeyframe k;
      k.id = t.id(0, "IMAGE_ID");
      const double q[4] = {t.number(1, "QW"), t.number(2, "QX"), t.number(3, "QY"),
                           t.number(4, "QZ")};
      k.q_cw = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
      k.t_cw = {t.number(5, "TX"), t.number(6, "TY"), t.number(7, "TZ")};
      const std::uint64_t cam = t.id(8, "CAMERA_ID");
      if (t.toks.size() < 10) t.fail("expected the image's NAME after CAMERA_ID");
      // The name: the rest of the line (COLMAP writes it last).
      const std::size_t at = static_cast<std::size_t>(t.toks[9].data() - line.data());
      std::string_view name = line.substr(at);
      while (!name.empty() && detail::is_space(name.back())) name.remove_suffix(1);
      k.name = std::string(name);
      const SourceLocation head = t.here();
      if (!t.next(line, true))
        t.fail("image " + std::to_string(k.id) + ": expected its POINTS2D line");
      if (t.toks.size() % 3 != 0)
        t.fail("expected POINTS2D as X Y POINT3D_ID triples, found " +
               std::to_string(t.toks.size()) + " values");
      for (std::size_t j = 0; j < t.toks.size(); j += 3) {
        t.number(j, "X");
        t.number(j + 1, "Y");
        std::int64_t v = 0;
        std::uint64_t u = 0;
        if (!detail::parse_int64(t.toks[j + 2], v) && !detail::parse_uint64(t.toks[j + 2], u))
          t.fail("expected POINT3D_ID (an integer, -1 for none), found " +
                 detail::quote(t.toks[j + 2]));
      }
      add_image(raw, info, cams, std::move(k), cam, t.toks.size() / 3, head);
    }
  }
  {
    TextLines t(points3d, dir + "points3D.txt");
    IdIndex seen;
    std::size_t bad = 0;
    while (t.next(line)) {
      const std::uint64_t id = t.id(0, "POINT3D_ID");
      raw.positions.push_back({t.number(1, "X"), t.number(2, "Y"), t.number(3, "Z")});
      Color c{};
      for (std::size_t d = 0; d < 3; ++d) {
        const std::uint64_t v = t.id(4 + d, "R G B (0..255)");
        if (v > 255) t.fail("colour component " + std::to_string(v) + " is above 255");
        c[d] = static_cast<std::uint8_t>(v);
      }
      raw.colors.push_back(c);
      raw.errors.push_back(t.number(7, "ERROR"));
      if ((t.toks.size() - 8) % 2 != 0)
        t.fail("expected TRACK[] as IMAGE_ID POINT2D_IDX pairs, found an odd number of values");
      for (std::size_t j = 8; j < t.toks.size(); j += 2)
        bad +=
            !add_observation(raw, info, t.id(j, "IMAGE_ID"), t.id(j + 1, "POINT2D_IDX"), t.here());
      add_point(raw, seen, id, t.here());
    }
    note_bad_tracks(raw, bad);
  }
  return detail::assemble(std::move(raw));
}

// ---- binary -----------------------------------------------------------------------------------

namespace {

/// A bounds-checked little-endian cursor over one binary file.
class Bin {
 public:
  Bin(std::string_view b, std::string source) : b_(b), source_(std::move(source)) {}
  template <class T>
  T get(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    if constexpr (std::endian::native == std::endian::big) v = byteswap(v);
    pos_ += sizeof(T);
    return v;
  }
  double real(const char* what) { return std::bit_cast<double>(get<std::uint64_t>(what)); }
  std::string cstring(const char* what) {
    const std::size_t e = b_.find('\0', pos_);
    if (e == std::string_view::npos)
      fail(std::string("expected ") + what + " ended by a zero byte before the end of the file");
    std::string s(b_.substr(pos_, e - pos_));
    pos_ = e + 1;
    return s;
  }
  /// A declared count, checked against the bytes left (each item needs at least `min_bytes`).
  std::uint64_t count(const char* what, std::size_t min_bytes) {
    const std::size_t at = pos_;
    const auto n = get<std::uint64_t>(what);
    if (n > (b_.size() - pos_) / min_bytes)
      throw_input_error({source_, 0, at}, std::string(what) + " declares " + std::to_string(n) +
                                              " items of at least " + std::to_string(min_bytes) +
                                              " bytes, but only " +
                                              std::to_string(b_.size() - pos_) + " bytes follow");
    return n;
  }
  SourceLocation at(std::size_t p) const { return {source_, 0, p}; }
  std::size_t pos() const { return pos_; }
  std::size_t left() const { return b_.size() - pos_; }
  [[noreturn]] void fail(const std::string& what) const { throw_input_error(at(pos_), what); }

 private:
  template <class T>
  static T byteswap(T v) {
    unsigned char c[sizeof(T)];
    std::memcpy(c, &v, sizeof(T));
    std::reverse(c, c + sizeof(T));
    std::memcpy(&v, c, sizeof(T));
    return v;
  }
  void need(std::size_t n, const char* what) {
    if (b_.size() - pos_ < n)
      fail(std::string("unexpected end of the file: expected ") + what + " (" + std::to_string(n) +
           " bytes)");
  }
  std::string_view b_;
  std::string source_;
  std::size_t pos_ = 0;
};

void note_trailing(detail::RawModel& raw, const Bin& b, const std::string& file) {
  if (b.left())
    raw.report.notes.push_back(file + ": " + std::to_string(b.left()) +
                               " bytes after the last record ignored");
}

}  // namespace

SparseModel parse_colmap_binary(std::string_view cameras, std::string_view images,
                                std::string_view points3d, std::string_view source) {
  detail::RawModel raw = colmap_raw(ModelFormat::ColmapBinary);
  const std::string dir = std::string(source) + (source.empty() ? "" : "/");
  IdIndex cams;
  {
    Bin b(cameras, dir + "cameras.bin");
    const std::uint64_t n = b.count("the number of cameras", 24);
    for (std::uint64_t i = 0; i < n; ++i) {
      const std::size_t at = b.pos();
      ModelCamera c;
      c.id = b.get<std::uint32_t>("CAMERA_ID");
      const std::int32_t model = b.get<std::int32_t>("the camera model id");
      const CameraModel* m = model_by_id(model);
      if (!m)
        throw_input_error(b.at(at + 4), "unknown camera model id " + std::to_string(model) +
                                            ", expected 0.." +
                                            std::to_string(std::size(kModels) - 1));
      c.model = m->name;
      c.width = b.get<std::uint64_t>("WIDTH");
      c.height = b.get<std::uint64_t>("HEIGHT");
      for (int k = 0; k < m->params; ++k) c.params.push_back(b.real("a camera parameter"));
      add_camera(raw, cams, std::move(c), b.at(at));
    }
    note_trailing(raw, b, "cameras.bin");
  }
  ImageInfo info;
  {
    Bin b(images, dir + "images.bin");
    const std::uint64_t n = b.count("the number of images", 4 + 56 + 4 + 1 + 8);
    for (std::uint64_t i = 0; i < n; ++i) {
      const std::size_t at = b.pos();
      detail::RawKeyframe k;
      k.id = b.get<std::uint32_t>("IMAGE_ID");
      double q[4];
      for (double& v : q) v = b.real("the quaternion QW QX QY QZ");
      k.q_cw = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
      for (int d = 0; d < 3; ++d) k.t_cw[d] = b.real("the translation TX TY TZ");
      const std::uint64_t cam = b.get<std::uint32_t>("CAMERA_ID");
      k.name = b.cstring("the image's name");
      const std::uint64_t np = b.count("the number of 2D points", 24);
      for (std::uint64_t j = 0; j < np; ++j) {
        b.real("X");
        b.real("Y");
        b.get<std::uint64_t>("POINT3D_ID");
      }
      add_image(raw, info, cams, std::move(k), cam, np, b.at(at));
    }
    note_trailing(raw, b, "images.bin");
  }
  {
    Bin b(points3d, dir + "points3D.bin");
    const std::uint64_t n = b.count("the number of points", 8 + 24 + 3 + 8 + 8);
    IdIndex seen;
    std::size_t bad = 0;
    raw.positions.reserve(n);
    for (std::uint64_t i = 0; i < n; ++i) {
      const std::size_t at = b.pos();
      const auto id = b.get<std::uint64_t>("POINT3D_ID");
      Eigen::Vector3d p;
      for (int d = 0; d < 3; ++d) p[d] = b.real("X Y Z");
      raw.positions.push_back(p);
      Color c;
      for (auto& v : c) v = b.get<std::uint8_t>("R G B");
      raw.colors.push_back(c);
      raw.errors.push_back(b.real("ERROR"));
      const std::uint64_t len = b.count("the track length", 8);
      for (std::uint64_t j = 0; j < len; ++j) {
        const std::size_t eat = b.pos();
        const std::uint64_t image = b.get<std::uint32_t>("IMAGE_ID");
        const std::uint64_t p2 = b.get<std::uint32_t>("POINT2D_IDX");
        bad += !add_observation(raw, info, image, p2, b.at(eat));
      }
      add_point(raw, seen, id, b.at(at));
    }
    note_trailing(raw, b, "points3D.bin");
    note_bad_tracks(raw, bad);
  }
  return detail::assemble(std::move(raw));
}

// ---- writer -----------------------------------------------------------------------------------

namespace {

template <class T>
void put(std::string& out, T v) {
  if constexpr (std::endian::native == std::endian::big) {
    unsigned char c[sizeof(T)];
    std::memcpy(c, &v, sizeof(T));
    std::reverse(c, c + sizeof(T));
    out.append(reinterpret_cast<const char*>(c), sizeof(T));
  } else {
    out.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
}

void num(std::string& out, double v) {
  detail::append_number(out, v == 0 ? 0.0 : v, ScalarType::Float64);  // no "-0"
}

/// A stella_vslam camera as the COLMAP model with the same projection (Perspective: FULL_OPENCV,
/// its k4..k6 zero; Fisheye: OPENCV_FISHEYE); a COLMAP camera as it is.
ModelCamera as_colmap_camera(const ModelCamera& c) {
  if (model_by_name(c.model)) return c;
  ModelCamera o = c;
  if (c.model == "Perspective" && c.params.size() == 9) {
    o.model = "FULL_OPENCV";
    o.params.resize(12, 0.0);
  } else if (c.model == "Fisheye" && c.params.size() == 8) {
    o.model = "OPENCV_FISHEYE";
  } else {
    throw ParameterError("COLMAP writer: camera \"" + c.name + "\" (" + c.model +
                         ") has no COLMAP camera model");
  }
  return o;
}

/// The cameras file's records.
void put_cameras(const std::vector<ModelCamera>& cameras, bool binary, std::string& cs) {
  for (const auto& cam : cameras) {
    if (!binary) {
      cs += std::to_string(cam.id) + " " + cam.model + " " + std::to_string(cam.width) + " " +
            std::to_string(cam.height);
      for (const double v : cam.params) cs += ' ', num(cs, v);
      cs += '\n';
    } else {
      put<std::uint32_t>(cs, static_cast<std::uint32_t>(cam.id));
      put<std::int32_t>(cs, model_by_name(cam.model)->id);
      put<std::uint64_t>(cs, cam.width);
      put<std::uint64_t>(cs, cam.height);
      for (const double v : cam.params) put<double>(cs, v);
    }
  }
}

/// Tracks of one entry from `first_keyframe`, for points without `keyframes` lists; neither is
/// a ParameterError (COLMAP keeps no point without a track: such a model read back as 0 points).
IndexList first_keyframe_tracks(const PointCloud& c, std::size_t keyframes) {
  IndexList t{"keyframes", {0}, {}};
  if (c.empty()) return t;
  const Attribute* first = c.find_attribute("first_keyframe");
  if (!first)
    throw ParameterError(
        "COLMAP writer: the points name no observing keyframe (no `keyframes` lists and no "
        "`first_keyframe` attribute), and COLMAP keeps no point without a track");
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double k = first->values[i];
    if (!(k >= 0 && k < static_cast<double>(keyframes)) || k != std::floor(k))
      throw ParameterError("COLMAP writer: point " + std::to_string(i) + " has first_keyframe " +
                           std::to_string(k) + ", not one of the " + std::to_string(keyframes) +
                           " keyframes");
    const auto e = static_cast<std::uint32_t>(k);
    t.push_back(std::span<const std::uint32_t>(&e, 1));
  }
  return t;
}

}  // namespace

std::array<std::string, 3> serialize_colmap(const SparseModel& m, bool binary) {
  const PointCloud& c = m.points;
  c.validate();
  const std::size_t K = m.keyframes.size(), n = c.size();
  std::vector<ModelCamera> cameras;
  for (const auto& cam : m.cameras) cameras.push_back(as_colmap_camera(cam));
  if (cameras.empty()) cameras.push_back({1, "1", "PINHOLE", 640, 480, {640, 640, 320, 240}});
  for (const auto& cam : cameras) {
    const CameraModel* cm = model_by_name(cam.model);
    if (!cm || cam.params.size() != static_cast<std::size_t>(cm->params))
      throw ParameterError("COLMAP writer: camera " + std::to_string(cam.id) + " is '" + cam.model +
                           "' with " + std::to_string(cam.params.size()) +
                           " parameters, not a COLMAP camera model (" + known_models() + ")");
  }
  std::optional<IndexList> made;
  const IndexList* list = c.find_list("keyframes");
  if (!list) list = &made.emplace(first_keyframe_tracks(c, K));
  const Attribute* pid = c.find_attribute("point_id");
  const Attribute* err = c.find_attribute("error");
  auto point_id = [&](std::size_t i) {
    return pid ? static_cast<std::uint64_t>(pid->values[i]) : static_cast<std::uint64_t>(i + 1);
  };
  auto image_id = [&](std::size_t k) {
    return m.keyframe_ids.size() == K ? m.keyframe_ids[k] : static_cast<std::uint64_t>(k + 1);
  };
  auto camera_of = [&](std::size_t k) -> const ModelCamera& {
    const std::size_t j = m.keyframe_camera.size() == K ? m.keyframe_camera[k] : 0;
    if (j >= cameras.size())
      throw ParameterError("COLMAP writer: keyframe " + std::to_string(k) + " names camera slot " +
                           std::to_string(j));
    return cameras[j];
  };
  // A stella_vslam model's names are its keyframe ids: COLMAP names come from the stamps then,
  // so that they read back as times.
  const bool own_names = m.keyframe_names.size() == K && m.format != ModelFormat::StellaVslam;
  auto name_of = [&](std::size_t k) {
    if (own_names) return m.keyframe_names[k];
    char b[64];
    if (m.keyframes.has_stamps())
      std::snprintf(b, sizeof b, "%.9f.png", m.keyframes.stamps[k]);
    else
      std::snprintf(b, sizeof b, "%06zu.png", k);
    return std::string(b);
  };
  // Per keyframe, its observations (point, 2D position), in point order; per point, its track.
  std::vector<std::vector<std::uint32_t>> seen(K);
  std::vector<std::uint32_t> track_index(list ? list->values.size() : 0);
  if (list)
    for (std::size_t i = 0; i < n; ++i)
      for (std::uint32_t j = list->offsets[i]; j < list->offsets[i + 1]; ++j) {
        const std::uint32_t k = list->values[j];
        if (k >= K)
          throw ParameterError("COLMAP writer: point " + std::to_string(i) + " lists keyframe " +
                               std::to_string(k) + " of " + std::to_string(K));
        track_index[j] = static_cast<std::uint32_t>(seen[k].size());
        seen[k].push_back(static_cast<std::uint32_t>(i));
      }
  std::array<std::string, 3> f;
  std::string& cs = f[0];
  std::string& is = f[1];
  std::string& ps = f[2];
  if (!binary) {
    cs = "# Camera list with one line of data per camera:\n#   CAMERA_ID, MODEL, WIDTH, HEIGHT, "
         "PARAMS[]\n# Number of cameras: " +
         std::to_string(cameras.size()) + "\n";
    is = "# Image list with two lines of data per image:\n#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, "
         "TZ, CAMERA_ID, NAME\n#   POINTS2D[] as (X, Y, POINT3D_ID)\n# Number of images: " +
         std::to_string(K) + "\n";
    ps = "# 3D point list with one line of data per point:\n#   POINT3D_ID, X, Y, Z, R, G, B, "
         "ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n# Number of points: " +
         std::to_string(n) + "\n";
  } else {
    put<std::uint64_t>(cs, cameras.size());
    put<std::uint64_t>(is, K);
    put<std::uint64_t>(ps, n);
  }
  put_cameras(cameras, binary, cs);
  for (std::size_t k = 0; k < K; ++k) {
    const Eigen::Quaterniond q = m.keyframes.orientations[k].conjugate();  // world -> camera
    const Eigen::Vector3d t = -(q * m.keyframes.positions[k]);
    const ModelCamera& cam = camera_of(k);
    const bool pinhole = cam.model == "PINHOLE" || cam.model == "SIMPLE_PINHOLE";
    // PINHOLE: fx fy cx cy; SIMPLE_PINHOLE: f cx cy.
    const std::size_t o = cam.model == "PINHOLE" ? 1 : 0;
    const double fx = cam.params[0], fy = cam.params[o], cx = cam.params[1 + o],
                 cy = cam.params[2 + o];
    auto project = [&](std::uint32_t i, double& x, double& y) {
      x = y = 0;
      if (!pinhole) return;
      const Eigen::Vector3d pc = q * c.positions[i].cast<double>() + t;
      if (pc.z() == 0) return;
      x = fx * pc.x() / pc.z() + cx;
      y = fy * pc.y() / pc.z() + cy;
    };
    const std::string name = name_of(k);
    if (name.find('\0') != std::string::npos || name.find('\n') != std::string::npos)
      throw ParameterError("COLMAP writer: image name of keyframe " + std::to_string(k) +
                           " holds a zero byte or a line break");
    if (!binary) {
      is += std::to_string(image_id(k));
      for (const double v : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()})
        is += ' ', num(is, v);
      is += " " + std::to_string(cam.id) + " " + name + "\n";
      for (std::size_t j = 0; j < seen[k].size(); ++j) {
        double x, y;
        project(seen[k][j], x, y);
        if (j) is += ' ';
        num(is, x), is += ' ', num(is, y);
        is += " " + std::to_string(point_id(seen[k][j]));
      }
      is += '\n';
    } else {
      put<std::uint32_t>(is, static_cast<std::uint32_t>(image_id(k)));
      for (const double v : {q.w(), q.x(), q.y(), q.z(), t.x(), t.y(), t.z()}) put<double>(is, v);
      put<std::uint32_t>(is, static_cast<std::uint32_t>(cam.id));
      is += name;
      is += '\0';
      put<std::uint64_t>(is, seen[k].size());
      for (const std::uint32_t i : seen[k]) {
        double x, y;
        project(i, x, y);
        put<double>(is, x), put<double>(is, y), put<std::uint64_t>(is, point_id(i));
      }
    }
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Color col = c.has_colors() ? c.colors[i] : Color{0, 0, 0};
    const double e = err ? err->values[i] : 0.0;
    const std::uint32_t b = list ? list->offsets[i] : 0, end = list ? list->offsets[i + 1] : 0;
    if (!binary) {
      ps += std::to_string(point_id(i));
      for (int d = 0; d < 3; ++d) ps += ' ', num(ps, static_cast<double>(c.positions[i][d]));
      for (const auto v : col) ps += " " + std::to_string(v);
      ps += ' ', num(ps, e);
      for (std::uint32_t j = b; j < end; ++j)
        ps +=
            " " + std::to_string(image_id(list->values[j])) + " " + std::to_string(track_index[j]);
      ps += '\n';
    } else {
      put<std::uint64_t>(ps, point_id(i));
      for (int d = 0; d < 3; ++d) put<double>(ps, static_cast<double>(c.positions[i][d]));
      for (const auto v : col) put<std::uint8_t>(ps, v);
      put<double>(ps, e);
      put<std::uint64_t>(ps, end - b);
      for (std::uint32_t j = b; j < end; ++j) {
        put<std::uint32_t>(ps, static_cast<std::uint32_t>(image_id(list->values[j])));
        put<std::uint32_t>(ps, track_index[j]);
      }
    }
  }
  return f;
}

}  // namespace slampost::io
