// PLY reader and writer (ascii, binary_little_endian, binary_big_endian).
#include <algorithm>
#include <bit>
#include <cmath>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "block_writer.hpp"
#include "field_target.hpp"
#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"

namespace slampost::io {
namespace {

using detail::quote;

std::optional<ScalarType> ply_type(std::string_view s) {
  if (s == "char" || s == "int8") return ScalarType::Int8;
  if (s == "uchar" || s == "uint8") return ScalarType::UInt8;
  if (s == "short" || s == "int16") return ScalarType::Int16;
  if (s == "ushort" || s == "uint16") return ScalarType::UInt16;
  if (s == "int" || s == "int32") return ScalarType::Int32;
  if (s == "uint" || s == "uint32") return ScalarType::UInt32;
  if (s == "float" || s == "float32") return ScalarType::Float32;
  if (s == "double" || s == "float64") return ScalarType::Float64;
  return std::nullopt;
}

std::string_view ply_type_name(ScalarType t) {
  switch (t) {
    case ScalarType::Int8:
      return "char";
    case ScalarType::UInt8:
      return "uchar";
    case ScalarType::Int16:
      return "short";
    case ScalarType::UInt16:
      return "ushort";
    case ScalarType::Int32:
      return "int";
    case ScalarType::UInt32:
      return "uint";
    case ScalarType::Float32:
      return "float";
    case ScalarType::Float64:
      return "double";
    case ScalarType::Int64:
      return "double";  // PLY has no 64-bit integers
    case ScalarType::UInt64:
      return "double";
  }
  return "float";
}

ScalarType ply_storage(ScalarType t) {
  return (t == ScalarType::Int64 || t == ScalarType::UInt64) ? ScalarType::Float64 : t;
}

struct Property {
  std::string name;
  ScalarType type = ScalarType::Float32;
  bool is_list = false;
  ScalarType count_type = ScalarType::UInt8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
  std::uint64_t header_line = 0;
};

using Target = detail::FieldTarget;

Target vertex_target(std::string_view name) {
  if (name == "x") return Target::X;
  if (name == "y") return Target::Y;
  if (name == "z") return Target::Z;
  if (name == "nx" || name == "normal_x") return Target::NX;
  if (name == "ny" || name == "normal_y") return Target::NY;
  if (name == "nz" || name == "normal_z") return Target::NZ;
  if (name == "red" || name == "r" || name == "diffuse_red") return Target::R;
  if (name == "green" || name == "g" || name == "diffuse_green") return Target::G;
  if (name == "blue" || name == "b" || name == "diffuse_blue") return Target::B;
  return Target::Attr;
}

}  // namespace

namespace {

enum class Fmt { Ascii, LE, BE };

/// The header up to end_header: the format and the elements with their properties.
Fmt read_header(detail::LineReader& lines, std::string_view source,
                std::vector<Element>& elements) {
  std::string_view line;
  if (!lines.next(line) || line != "ply")
    throw_input_error({source, 1, UINT64_MAX}, "expected the PLY magic line 'ply'");
  Fmt fmt = Fmt::Ascii;
  bool have_format = false, have_end = false;
  std::vector<std::string_view> w;
  while (lines.next(line)) {
    detail::split(line, w, false);
    const SourceLocation here{source, lines.line(), UINT64_MAX};
    if (w.empty()) continue;
    if (w[0] == "comment" || w[0] == "obj_info") continue;
    if (w[0] == "end_header") {
      have_end = true;
      break;
    }
    if (w[0] == "format") {
      if (w.size() < 2)
        throw_input_error(here,
                          "expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      if (w[1] == "ascii")
        fmt = Fmt::Ascii;
      else if (w[1] == "binary_little_endian")
        fmt = Fmt::LE;
      else if (w[1] == "binary_big_endian")
        fmt = Fmt::BE;
      else
        throw_input_error(here, "unknown PLY format " + quote(w[1]) +
                                    ", expected ascii, binary_little_endian or binary_big_endian");
      have_format = true;
    } else if (w[0] == "element") {
      std::uint64_t n;
      if (w.size() != 3 || !detail::parse_uint64(w[2], n))
        throw_input_error(here, "expected 'element <name> <count>'");
      elements.push_back(Element{std::string(w[1]), n, {}, lines.line()});
    } else if (w[0] == "property") {
      if (elements.empty()) throw_input_error(here, "'property' before any 'element'");
      Property p;
      if (w.size() >= 2 && w[1] == "list") {
        if (w.size() != 5)
          throw_input_error(here, "expected 'property list <count type> <item type> <name>'");
        auto ct = ply_type(w[2]);
        auto it = ply_type(w[3]);
        if (!ct || !it)
          throw_input_error(
              here,
              "unknown property type " + quote(!ct ? w[2] : w[3]) +
                  ", expected char/uchar/short/ushort/int/uint/float/double (or int8..float64)");
        if (*ct == ScalarType::Float32 || *ct == ScalarType::Float64)
          throw_input_error(here, "list count type must be an integer type, found " + quote(w[2]));
        p.is_list = true;
        p.count_type = *ct;
        p.type = *it;
        p.name = std::string(w[4]);
      } else {
        if (w.size() != 3) throw_input_error(here, "expected 'property <type> <name>'");
        auto t = ply_type(w[1]);
        if (!t)
          throw_input_error(
              here,
              "unknown property type " + quote(w[1]) +
                  ", expected char/uchar/short/ushort/int/uint/float/double (or int8..float64)");
        p.type = *t;
        p.name = std::string(w[2]);
      }
      if (elements.back().props.size() == detail::kMaxRecordValues)
        throw_input_error(here, "element '" + elements.back().name + "' has more than " +
                                    std::to_string(detail::kMaxRecordValues) +
                                    " properties (the most a record may have)");
      elements.back().props.push_back(std::move(p));
    } else {
      throw_input_error(here, "unexpected header line starting with " + quote(w[0]));
    }
  }
  if (!have_end)
    throw_input_error({source, lines.line(), UINT64_MAX},
                      "unexpected end of file: no 'end_header'");
  if (!have_format) throw_input_error({source, 2, UINT64_MAX}, "missing 'format' line");
  return fmt;
}

/// Size sanity before any allocation: every element's records fit in the bytes that follow.
void check_sizes(const std::vector<Element>& elements, Fmt fmt, std::uint64_t remaining,
                 std::string_view source) {
  for (const auto& e : elements) {
    const SourceLocation here{source, e.header_line, UINT64_MAX};
    if (e.count > 0 && e.props.empty())
      throw_input_error(here, "element '" + e.name + "' has " + std::to_string(e.count) +
                                  " records but no properties");
    std::uint64_t min_bytes = 0;
    for (const auto& p : e.props) min_bytes += size_of(p.is_list ? p.count_type : p.type);
    if (fmt == Fmt::Ascii) min_bytes = e.props.size();  // at least one character per value
    if (e.count > remaining / std::max<std::uint64_t>(min_bytes, 1))
      throw_input_error(here, "element '" + e.name + "' declares " + std::to_string(e.count) +
                                  " records of at least " + std::to_string(min_bytes) +
                                  " bytes, but only " + std::to_string(remaining) +
                                  " bytes of data follow the header");
  }
}

/// Where each vertex property goes, and the cloud sized for the vertices.
struct VertexLayout {
  const Element* vertex = nullptr;
  std::vector<Target> targets;
  std::vector<int> attr_slot;
};

VertexLayout layout_vertices(const Element& vertex, std::string_view source, PointCloud& cloud,
                             ReadReport& report) {
  VertexLayout L;
  L.vertex = &vertex;
  bool has[detail::kFieldTargets] = {};
  detail::UniqueNames names;
  auto add_attr = [&](const Property& p) {
    cloud.attributes.push_back(Attribute{names.take(p.name), p.type, {}});
    return static_cast<int>(cloud.attributes.size() - 1);
  };
  auto integer = [](ScalarType t) { return t != ScalarType::Float32 && t != ScalarType::Float64; };
  for (const auto& p : vertex.props) {
    Target t = p.is_list ? Target::Skip : vertex_target(p.name);
    if (p.is_list && integer(p.type) && !cloud.find_list(p.name)) {
      // An index list per point (observing keyframes): PointCloud::lists.
      t = Target::List;
      cloud.lists.push_back(IndexList{p.name, {0}, {}});
      L.targets.push_back(t);
      L.attr_slot.push_back(static_cast<int>(cloud.lists.size() - 1));
      continue;
    }
    if (p.is_list)
      report.notes.push_back("vertex list property '" + p.name + "' ignored (" +
                             (integer(p.type) ? "a second list of that name" : "not integer") +
                             ")");
    if (t != Target::Skip && t != Target::Attr) {
      if (has[static_cast<int>(t)]) t = Target::Attr;  // duplicate name: keep as attribute
      has[static_cast<int>(t)] = true;
    }
    const int slot = t == Target::Attr ? add_attr(p) : -1;
    L.targets.push_back(t);
    L.attr_slot.push_back(slot);
  }
  if (!has[static_cast<int>(Target::X)] || !has[static_cast<int>(Target::Y)] ||
      !has[static_cast<int>(Target::Z)])
    throw_input_error({source, vertex.header_line, UINT64_MAX},
                      "vertex element lacks one of the properties x, y, z");
  const bool normals = has[static_cast<int>(Target::NX)] && has[static_cast<int>(Target::NY)] &&
                       has[static_cast<int>(Target::NZ)];
  const bool colors = has[static_cast<int>(Target::R)] && has[static_cast<int>(Target::G)] &&
                      has[static_cast<int>(Target::B)];
  if (!normals)
    for (std::size_t i = 0; i < L.targets.size(); ++i)
      if (L.targets[i] == Target::NX || L.targets[i] == Target::NY || L.targets[i] == Target::NZ) {
        L.targets[i] = Target::Attr;
        L.attr_slot[i] = add_attr(vertex.props[i]);
      }
  if (!colors)
    for (std::size_t i = 0; i < L.targets.size(); ++i)
      if (L.targets[i] == Target::R || L.targets[i] == Target::G || L.targets[i] == Target::B) {
        L.targets[i] = Target::Attr;
        L.attr_slot[i] = add_attr(vertex.props[i]);
      }
  const std::size_t nv = static_cast<std::size_t>(vertex.count);
  resize_huge(cloud.positions, nv);
  if (normals) resize_huge(cloud.normals, nv);
  if (colors) resize_huge(cloud.colors, nv);
  for (auto& a : cloud.attributes) resize_huge(a.values, nv);
  for (auto& l : cloud.lists) l.offsets.reserve(nv + 1);
  report.points_in_file = nv;
  return L;
}

/// The values of the body go into the mesh: vertex properties by the layout, faces
/// fan-triangulated; counts what was ignored.
struct BodySink {
  const VertexLayout& L;
  TriangleMesh& mesh;
  std::uint64_t degenerate_faces = 0;
  std::vector<std::int64_t> poly;

  void vertex(std::size_t i, std::size_t pi, double v) {
    detail::put_field(mesh.vertices, i, L.targets[pi], L.attr_slot[pi], L.vertex->props[pi].type,
                      v);
  }
  /// Vertex list property `pi`'s items in `poly` (one row's, rows in order) become that row's
  /// entries of its IndexList.
  void list(std::size_t pi, const SourceLocation& where) {
    IndexList& l = mesh.vertices.lists[static_cast<std::size_t>(L.attr_slot[pi])];
    for (auto v : poly) {
      if (v < 0 || v > static_cast<std::int64_t>(UINT32_MAX))
        throw_input_error(where, "list '" + l.name + "' holds " + std::to_string(v) +
                                     ", expected an index in 0.." + std::to_string(UINT32_MAX));
      l.values.push_back(static_cast<std::uint32_t>(v));
    }
    if (l.values.size() > UINT32_MAX)
      throw_input_error(where, "list '" + l.name + "' holds more than 2^32-1 entries in all");
    l.offsets.push_back(static_cast<std::uint32_t>(l.values.size()));
  }
  /// The polygon in `poly`, checked against the vertex count.
  void polygon(const SourceLocation& where) {
    const std::size_t nv = mesh.vertices.size();
    for (auto idx : poly)
      if (idx < 0 || static_cast<std::uint64_t>(idx) >= nv)
        throw_input_error(where, "face references vertex " + std::to_string(idx) +
                                     ", expected 0.." + std::to_string(nv == 0 ? 0 : nv - 1));
    if (poly.size() < 3) {
      ++degenerate_faces;
      return;
    }
    for (std::size_t k = 1; k + 1 < poly.size(); ++k)
      mesh.triangles.push_back({static_cast<std::uint32_t>(poly[0]),
                                static_cast<std::uint32_t>(poly[k]),
                                static_cast<std::uint32_t>(poly[k + 1])});
  }
};

/// Vertex property `pi` of rows [b, e), at `p` with `stride` bytes per row: the same values as
/// BodySink::vertex, with the type and target switches outside the row loop.
void decode_vertex_column(BodySink& sink, std::size_t pi, const char* p, std::size_t stride,
                          bool swap, std::size_t b, std::size_t e) {
  detail::decode_field_column(sink.mesh.vertices, sink.L.targets[pi], sink.L.attr_slot[pi],
                              sink.L.vertex->props[pi].type, p, stride, swap, b, e);
}

bool is_index_list(const Element& e, const Property& p) {
  return e.name == "face" && (p.name == "vertex_indices" || p.name == "vertex_index");
}

/// Returns the number of values after the last element (a file with more rows than its header
/// declares).
std::size_t read_ascii_body(const std::vector<Element>& elements, std::string_view bytes,
                            std::size_t data_start, std::uint64_t first_line,
                            std::string_view source, BodySink& sink) {
  detail::TokenCursor cur(bytes, data_start, first_line, source);
  for (const auto& e : elements) {
    const bool is_vertex = &e == sink.L.vertex;
    for (std::uint64_t r = 0; r < e.count; ++r) {
      for (std::size_t pi = 0; pi < e.props.size(); ++pi) {
        const Property& p = e.props[pi];
        if (p.is_list) {
          const std::int64_t n =
              cur.integer("list length of '" + p.name + "' in element '" + e.name + "'");
          if (n < 0 || static_cast<std::uint64_t>(n) > bytes.size())
            cur.fail("list length " + std::to_string(n) + " out of range");
          const bool indices = is_index_list(e, p);
          const bool listed = is_vertex && sink.L.targets[pi] == Target::List;
          const SourceLocation where{source, cur.line(), UINT64_MAX};
          sink.poly.clear();
          for (std::int64_t k = 0; k < n; ++k) {
            if (indices)
              sink.poly.push_back(cur.integer("vertex index"));
            else if (listed)
              sink.poly.push_back(cur.integer("index in list '" + p.name + "'"));
            else
              cur.number("list item");
          }
          if (indices) sink.polygon(where);
          if (listed) sink.list(pi, where);
        } else {
          const double v = (p.type == ScalarType::Float32 || p.type == ScalarType::Float64)
                               ? cur.number("property '" + p.name + "' of element '" + e.name + "'")
                               : static_cast<double>(cur.integer("integer property '" + p.name +
                                                                 "' of element '" + e.name + "'"));
          if (!detail::fits(v, p.type))
            cur.fail("property '" + p.name + "' of element '" + e.name + "' is " +
                     std::string(to_string(p.type)) + " (" + detail::integer_range(p.type) +
                     "), found " + std::to_string(static_cast<std::int64_t>(v)));
          if (is_vertex) sink.vertex(static_cast<std::size_t>(r), pi, v);
        }
      }
    }
  }
  std::size_t extra = 0;
  for (std::string_view tok; cur.next(tok);) ++extra;
  return extra;
}

/// Returns the offset after the last element.
std::size_t read_binary_body(const std::vector<Element>& elements, std::string_view bytes,
                             std::size_t data_start, bool swap, std::string_view source,
                             BodySink& sink, const Parallel& parallel) {
  std::size_t pos = data_start;
  auto need = [&](std::size_t n, const Element& e, const Property& p) {
    if (bytes.size() - pos < n)
      throw_input_error({source, 0, pos}, "unexpected end of data in element '" + e.name +
                                              "', property '" + p.name + "': expected " +
                                              std::to_string(n) + " more bytes");
  };
  for (const auto& e : elements) {
    const bool is_vertex = &e == sink.L.vertex;
    // Fixed-size records that are all present: decoded in parallel, rows apart, with no bounds
    // check per value. Otherwise (lists, a short file) value by value, so that an error names
    // the exact property and byte offset.
    std::size_t rec = 0;
    bool fixed = true;
    for (const auto& p : e.props) {
      fixed = fixed && !p.is_list;
      rec += size_of(p.type);
    }
    if (fixed && rec > 0 && e.count <= (bytes.size() - pos) / rec) {
      if (is_vertex) {
        std::vector<std::size_t> offset;
        for (std::size_t pi = 0, at = 0; pi < e.props.size(); at += size_of(e.props[pi].type), ++pi)
          offset.push_back(at);
        const char* base = bytes.data() + pos;
        parallel.for_range(static_cast<std::size_t>(e.count), 16384,
                           [&](std::size_t b, std::size_t end) {
                             for (std::size_t pi = 0; pi < e.props.size(); ++pi)
                               decode_vertex_column(sink, pi, base + offset[pi], rec, swap, b, end);
                           });
      }
      pos += static_cast<std::size_t>(e.count) * rec;
      continue;
    }
    for (std::uint64_t r = 0; r < e.count; ++r) {
      for (std::size_t pi = 0; pi < e.props.size(); ++pi) {
        const Property& p = e.props[pi];
        if (!p.is_list) {
          const std::size_t s = size_of(p.type);
          need(s, e, p);
          if (is_vertex)
            sink.vertex(static_cast<std::size_t>(r), pi,
                        detail::load_scalar(bytes.data() + pos, p.type, swap));
          pos += s;
          continue;
        }
        const std::size_t cs = size_of(p.count_type);
        need(cs, e, p);
        const double nd = detail::load_scalar(bytes.data() + pos, p.count_type, swap);
        const std::size_t list_at = pos;
        pos += cs;
        if (nd < 0)
          throw_input_error({source, 0, list_at}, "negative list length in '" + p.name + "'");
        const auto n = static_cast<std::uint64_t>(nd);
        const std::size_t is = size_of(p.type);
        if (n > (bytes.size() - pos) / is)
          throw_input_error({source, 0, list_at}, "list '" + p.name + "' declares " +
                                                      std::to_string(n) + " items but only " +
                                                      std::to_string(bytes.size() - pos) +
                                                      " bytes remain");
        if (is_index_list(e, p)) {
          sink.poly.clear();
          for (std::uint64_t k = 0; k < n; ++k) {
            const double d = detail::load_scalar(bytes.data() + pos + k * is, p.type, swap);
            sink.poly.push_back(d >= 0 && d < 9.2e18 ? static_cast<std::int64_t>(d) : -1);
          }
          sink.polygon({source, 0, list_at});
        } else if (is_vertex && sink.L.targets[pi] == Target::List) {
          sink.poly.clear();
          for (std::uint64_t k = 0; k < n; ++k) {
            const double d = detail::load_scalar(bytes.data() + pos + k * is, p.type, swap);
            sink.poly.push_back(d >= -1 && d < 9.2e18 ? static_cast<std::int64_t>(d) : -1);
          }
          sink.list(pi, {source, 0, list_at});
        }
        pos += static_cast<std::size_t>(n * is);
      }
    }
  }
  return pos;
}

}  // namespace

MeshData parse_ply(std::string_view bytes, std::string_view source, const Parallel& parallel) {
  MeshData out;
  out.report.format = "ply";
  detail::LineReader lines(bytes);
  std::vector<Element> elements;
  const Fmt fmt = read_header(lines, source, elements);
  out.report.encoding =
      fmt == Fmt::Ascii ? "ascii" : (fmt == Fmt::LE ? "binary_little_endian" : "binary_big_endian");
  const std::size_t data_start = lines.pos() > bytes.size() ? bytes.size() : lines.pos();
  check_sizes(elements, fmt, bytes.size() - data_start, source);
  const Element* vertex = nullptr;
  for (const auto& e : elements)
    if (e.name == "vertex") vertex = &e;
  if (!vertex) throw_input_error({source, 0, data_start}, "no 'vertex' element in the header");
  if (vertex->count > UINT32_MAX)
    throw_input_error({source, vertex->header_line, UINT64_MAX}, "more than 2^32-1 vertices");
  const VertexLayout layout = layout_vertices(*vertex, source, out.mesh.vertices, out.report);
  BodySink sink{layout, out.mesh, 0, {}};
  if (fmt == Fmt::Ascii) {
    const std::size_t extra =
        read_ascii_body(elements, bytes, data_start, lines.line() + 1, source, sink);
    if (extra > 0)
      out.report.notes.push_back(
          std::to_string(extra) +
          " values after the last element ignored (more rows than the header declares?)");
  } else {
    const bool swap = (fmt == Fmt::LE) != (std::endian::native == std::endian::little);
    const std::size_t pos =
        read_binary_body(elements, bytes, data_start, swap, source, sink, parallel);
    if (pos < bytes.size())
      out.report.notes.push_back(std::to_string(bytes.size() - pos) +
                                 " bytes after the last element ignored");
  }
  if (sink.degenerate_faces > 0)
    out.report.notes.push_back(std::to_string(sink.degenerate_faces) +
                               " faces with fewer than 3 vertices ignored");
  for (const auto& e : elements)
    if (&e != vertex && e.name != "face" && e.count > 0)
      out.report.notes.push_back("element '" + e.name + "' ignored");
  out.report.faces = out.mesh.triangles.size();
  return out;
}

namespace {

/// The header of a written PLY; `count_types` gets the count type of each index list: the
/// smallest of uchar, ushort, uint that holds the longest list.
std::string ply_header(const PointCloud& c, std::size_t faces, Encoding enc,
                       std::vector<ScalarType>& count_types) {
  const bool ascii = enc == Encoding::Ascii;
  const bool be = enc == Encoding::BinaryBigEndian;
  std::string s = "ply\nformat ";
  s += ascii ? "ascii" : (be ? "binary_big_endian" : "binary_little_endian");
  s += " 1.0\ncomment written by slampost\nelement vertex " + std::to_string(c.size()) + "\n";
  s += "property float x\nproperty float y\nproperty float z\n";
  if (c.has_normals()) s += "property float nx\nproperty float ny\nproperty float nz\n";
  if (c.has_colors()) s += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  for (const auto& a : c.attributes)
    s += "property " + std::string(ply_type_name(a.type)) + " " + a.name + "\n";
  for (const auto& l : c.lists) {
    std::uint32_t longest = 0;
    for (std::size_t i = 0; i < c.size(); ++i)
      longest = std::max(longest, l.offsets[i + 1] - l.offsets[i]);
    count_types.push_back(longest <= 255     ? ScalarType::UInt8
                          : longest <= 65535 ? ScalarType::UInt16
                                             : ScalarType::UInt32);
    s += "property list " + std::string(ply_type_name(count_types.back())) + " uint " + l.name +
         "\n";
  }
  if (faces > 0)
    s += "element face " + std::to_string(faces) + "\nproperty list uchar int vertex_indices\n";
  s += "end_header\n";
  return s;
}

/// The ascii body: a row per vertex (its lists after its fixed fields), then the faces.
void write_ascii_body(detail::Sink& sink, const PointCloud& c,
                      std::span<const std::array<std::uint32_t, 3>> triangles, std::size_t rec,
                      const Parallel& parallel) {
  detail::write_blocks(
      sink, c.size(), rec * 3, parallel, [&](std::size_t b, std::size_t e, std::string& out) {
        out.reserve((e - b) * rec * 3);
        for (std::size_t i = b; i < e; ++i) {
          detail::append_text_row(out, c, i, ply_storage);
          if (c.lists.empty()) continue;
          out.pop_back();  // the row's '\n'
          for (const auto& l : c.lists) {
            out += ' ';
            detail::append_number(out, l.offsets[i + 1] - l.offsets[i], ScalarType::UInt32);
            for (const std::uint32_t v : l.of(i)) {
              out += ' ';
              detail::append_number(out, v, ScalarType::UInt32);
            }
          }
          out += '\n';
        }
      });
  detail::write_blocks(sink, triangles.size(), 32, parallel,
                       [&](std::size_t b, std::size_t e, std::string& out) {
                         for (std::size_t i = b; i < e; ++i) {
                           out += "3";
                           for (auto v : triangles[i]) {
                             out += ' ';
                             detail::append_number(out, v, ScalarType::UInt32);
                           }
                           out += '\n';
                         }
                       });
}

/// The binary vertices with index lists: variable-length rows, each point's fixed fields, then
/// its lists (count, then uint items).
void write_binary_listed_vertices(detail::Sink& sink, const PointCloud& c,
                                  const std::vector<detail::BinaryField>& fields, std::size_t rec,
                                  const std::vector<ScalarType>& count_types, bool swap,
                                  const Parallel& parallel) {
  std::size_t entries = 0;
  for (const auto& l : c.lists) entries += l.values.size();
  const std::size_t row = rec + c.lists.size() + (c.size() ? 4 * entries / c.size() : 0);
  detail::write_blocks(sink, c.size(), row, parallel,
                       [&](std::size_t b, std::size_t e, std::string& out) {
                         unsigned char w[8];
                         for (std::size_t i = b; i < e; ++i) {
                           detail::encode_records(fields, i, i + 1, swap, out);
                           for (std::size_t k = 0; k < c.lists.size(); ++k) {
                             const IndexList& l = c.lists[k];
                             const ScalarType ct = count_types[k];
                             detail::store_scalar_to(w, l.offsets[i + 1] - l.offsets[i], ct, swap);
                             out.append(reinterpret_cast<const char*>(w), size_of(ct));
                             for (const std::uint32_t v : l.of(i)) {
                               detail::store_scalar_to(w, v, ScalarType::UInt32, swap);
                               out.append(reinterpret_cast<const char*>(w), 4);
                             }
                           }
                         }
                       });
}

}  // namespace

void write_ply(detail::Sink& sink, const PointCloud& c,
               std::span<const std::array<std::uint32_t, 3>> triangles, Encoding enc,
               const Parallel& parallel) {
  c.validate();
  const bool ascii = enc == Encoding::Ascii;
  const bool be = enc == Encoding::BinaryBigEndian;
  const bool swap = !ascii && (be != (std::endian::native == std::endian::big));
  std::vector<ScalarType> count_types;
  sink.write(ply_header(c, triangles.size(), enc, count_types));
  const std::vector<detail::BinaryField> fields = detail::cloud_fields(c, false, ply_storage);
  const std::size_t rec = detail::record_size(fields);
  if (ascii) return write_ascii_body(sink, c, triangles, rec, parallel);
  if (c.lists.empty()) {
    detail::write_blocks(sink, c.size(), rec, parallel,
                         [&](std::size_t b, std::size_t e, std::string& out) {
                           detail::encode_records(fields, b, e, swap, out);
                         });
  } else {
    write_binary_listed_vertices(sink, c, fields, rec, count_types, swap, parallel);
  }
  detail::write_blocks(
      sink, triangles.size(), 13, parallel, [&](std::size_t b, std::size_t e, std::string& out) {
        out.resize((e - b) * 13);
        auto* p = reinterpret_cast<unsigned char*>(out.data());
        for (std::size_t i = b; i < e; ++i, p += 13) {
          p[0] = 3;
          for (std::size_t k = 0; k < 3; ++k)
            detail::store_scalar_to(p + 1 + 4 * k, static_cast<double>(triangles[i][k]),
                                    ScalarType::Int32, swap);
        }
      });
}

}  // namespace slampost::io
