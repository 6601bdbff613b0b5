// PCD reader and writer (v0.5 - v0.7; ascii, binary, binary_compressed with LZF).
#include <lzf.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "block_writer.hpp"
#include "field_target.hpp"
#include "lzf_stream.hpp"
#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"

namespace slampost::io {
namespace {

using detail::quote;

std::optional<ScalarType> pcd_type(char type, std::uint64_t size) {
  if (type == 'F') {
    if (size == 4) return ScalarType::Float32;
    if (size == 8) return ScalarType::Float64;
  } else if (type == 'I') {
    if (size == 1) return ScalarType::Int8;
    if (size == 2) return ScalarType::Int16;
    if (size == 4) return ScalarType::Int32;
    if (size == 8) return ScalarType::Int64;
  } else if (type == 'U') {
    if (size == 1) return ScalarType::UInt8;
    if (size == 2) return ScalarType::UInt16;
    if (size == 4) return ScalarType::UInt32;
    if (size == 8) return ScalarType::UInt64;
  }
  return std::nullopt;
}

char pcd_type_char(ScalarType t) {
  switch (t) {
    case ScalarType::Float32:
    case ScalarType::Float64:
      return 'F';
    case ScalarType::Int8:
    case ScalarType::Int16:
    case ScalarType::Int32:
    case ScalarType::Int64:
      return 'I';
    default:
      return 'U';
  }
}

using Target = detail::FieldTarget;

struct Field {
  std::string name;
  std::uint64_t size = 4;
  char type = 'F';
  std::uint64_t count = 1;
  ScalarType st = ScalarType::Float32;
  Target target = Target::Skip;
  int slot = -1;
  std::uint64_t offset = 0;  // within an interleaved record
};

using detail::raw_u32;
using detail::unpack_rgb;

}  // namespace

namespace {

/// The PCD header up to its DATA line.
struct PcdHeader {
  std::vector<Field> fields;
  std::vector<std::uint64_t> sizes, counts;
  std::vector<char> types;
  std::optional<std::uint64_t> width, height, points;
  std::string data_kind;
  std::uint64_t fields_line = 0, height_line = 0;
};

PcdHeader read_header(detail::LineReader& lines, std::string_view source) {
  PcdHeader h;
  std::string_view line;
  std::vector<std::string_view> w;
  while (lines.next(line)) {
    detail::split(line, w, false);
    if (w.empty() || w[0].front() == '#') continue;
    const SourceLocation here{source, lines.line(), UINT64_MAX};
    const std::string key = detail::lower(w[0]);
    auto uint_value = [&](std::string_view what) {
      std::uint64_t v;
      if (w.size() < 2 || !detail::parse_uint64(w[1], v))
        throw_input_error(here, "expected '" + std::string(what) + " <non-negative integer>'");
      return v;
    };
    if (key == "version" || key == "viewpoint") {
      // The version and the sensor pose are not used.
    } else if (key == "fields" || key == "columns") {
      h.fields_line = lines.line();
      h.fields.clear();
      if (w.size() - 1 > detail::kMaxRecordValues)
        throw_input_error(here, std::to_string(w.size() - 1) + " FIELDS, more than " +
                                    std::to_string(detail::kMaxRecordValues) +
                                    " (the most a record may have)");
      for (std::size_t i = 1; i < w.size(); ++i) h.fields.push_back(Field{std::string(w[i])});
    } else if (key == "size") {
      h.sizes.clear();
      for (std::size_t i = 1; i < w.size(); ++i) {
        std::uint64_t v;
        if (!detail::parse_uint64(w[i], v) || (v != 1 && v != 2 && v != 4 && v != 8))
          throw_input_error(here, "SIZE entries must be 1, 2, 4 or 8, found " + quote(w[i]));
        h.sizes.push_back(v);
      }
    } else if (key == "type") {
      h.types.clear();
      for (std::size_t i = 1; i < w.size(); ++i) {
        if (w[i].size() != 1 || (w[i][0] != 'F' && w[i][0] != 'I' && w[i][0] != 'U'))
          throw_input_error(here, "TYPE entries must be F, I or U, found " + quote(w[i]));
        h.types.push_back(w[i][0]);
      }
    } else if (key == "count") {
      h.counts.clear();
      for (std::size_t i = 1; i < w.size(); ++i) {
        std::uint64_t v;
        if (!detail::parse_uint64(w[i], v) || v == 0 || v > (1u << 20))
          throw_input_error(here,
                            "COUNT entries must be integers in 1..1048576, found " + quote(w[i]));
        h.counts.push_back(v);
      }
    } else if (key == "width") {
      h.width = uint_value("WIDTH");
    } else if (key == "height") {
      h.height = uint_value("HEIGHT");
      h.height_line = lines.line();
    } else if (key == "points") {
      h.points = uint_value("POINTS");
    } else if (key == "data") {
      if (w.size() < 2) throw_input_error(here, "expected 'DATA ascii|binary|binary_compressed'");
      h.data_kind = detail::lower(w[1]);
      if (h.data_kind != "ascii" && h.data_kind != "binary" && h.data_kind != "binary_compressed")
        throw_input_error(here, "unknown DATA kind " + quote(w[1]) +
                                    ", expected ascii, binary or binary_compressed");
      return h;
    } else {
      throw_input_error(here, "unknown PCD header key " + quote(w[0]) +
                                  ", expected VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, "
                                  "VIEWPOINT, POINTS or DATA");
    }
  }
  throw_input_error({source, lines.line(), UINT64_MAX},
                    "unexpected end of file: no DATA line in the PCD header");
}

/// Where each field goes (position, normal, colour, attribute), its offset in a record, and the
/// cloud's attributes. Returns the record size; sets `normals` and `colors`.
std::uint64_t layout_fields(PcdHeader& h, const SourceLocation& fields_loc, PointCloud& cloud,
                            ReadReport& report, bool& normals, bool& colors) {
  if (h.fields.empty())
    throw_input_error(fields_loc, h.fields_line ? "an empty FIELDS line"
                                                : "no FIELDS line before DATA in the PCD header");
  const std::string n = std::to_string(h.fields.size());
  if (h.sizes.size() != h.fields.size())
    throw_input_error(fields_loc,
                      n + " FIELDS but " + std::to_string(h.sizes.size()) + " SIZE entries");
  if (h.types.size() != h.fields.size())
    throw_input_error(fields_loc,
                      n + " FIELDS but " + std::to_string(h.types.size()) + " TYPE entries");
  if (h.counts.empty()) h.counts.assign(h.fields.size(), 1);  // COUNT is optional before v0.7
  if (h.counts.size() != h.fields.size())
    throw_input_error(fields_loc,
                      n + " FIELDS but " + std::to_string(h.counts.size()) + " COUNT entries");
  std::uint64_t point_size = 0;
  bool has[detail::kFieldTargets] = {};
  for (std::size_t i = 0; i < h.fields.size(); ++i) {
    Field& f = h.fields[i];
    f.size = h.sizes[i];
    f.type = h.types[i];
    f.count = h.counts[i];
    f.offset = point_size;
    point_size += f.size * f.count;
    auto st = pcd_type(f.type, f.size);
    if (!st)
      throw_input_error(fields_loc, "field '" + f.name + "': TYPE " + std::string(1, f.type) +
                                        " with SIZE " + std::to_string(f.size) +
                                        " is not a valid PCD type");
    f.st = *st;
    if (f.count != 1) {
      if (f.name != "_")
        report.notes.push_back("field '" + f.name + "' has COUNT " + std::to_string(f.count) +
                               ": ignored");
      continue;
    }
    if (f.name == "_") continue;
    Target t = Target::Attr;
    if (f.name == "x")
      t = Target::X;
    else if (f.name == "y")
      t = Target::Y;
    else if (f.name == "z")
      t = Target::Z;
    else if (f.name == "normal_x")
      t = Target::NX;
    else if (f.name == "normal_y")
      t = Target::NY;
    else if (f.name == "normal_z")
      t = Target::NZ;
    else if ((f.name == "rgb" || f.name == "rgba") && f.size == 4)
      t = Target::Rgb;
    if (t != Target::Attr && has[static_cast<int>(t)]) t = Target::Attr;
    if (t != Target::Attr) has[static_cast<int>(t)] = true;
    f.target = t;
  }
  if (!has[static_cast<int>(Target::X)] || !has[static_cast<int>(Target::Y)] ||
      !has[static_cast<int>(Target::Z)])
    throw_input_error(fields_loc, "FIELDS lacks one of x, y, z");
  normals = has[static_cast<int>(Target::NX)] && has[static_cast<int>(Target::NY)] &&
            has[static_cast<int>(Target::NZ)];
  detail::UniqueNames names;
  for (auto& f : h.fields) {
    if (!normals && (f.target == Target::NX || f.target == Target::NY || f.target == Target::NZ))
      f.target = Target::Attr;
    if (f.target == Target::Attr) {
      cloud.attributes.push_back(Attribute{names.take(f.name), f.st, {}});
      f.slot = static_cast<int>(cloud.attributes.size() - 1);
    }
  }
  colors = has[static_cast<int>(Target::Rgb)];
  return point_size;
}

/// The point count and the payload. POINTS, WIDTH*HEIGHT and the payload must agree; when they
/// do not, the payload size decides between the header's candidates (said in a note).
struct Payload {
  std::uint64_t n = 0;
  huge_vector<char> decompressed;  // not zero-filled: lzf_decompress writes it whole
  std::string_view bytes;
  bool soa = false;  ///< field-major (binary_compressed) rather than interleaved records
};

/// The point counts the header declares: POINTS and WIDTH*HEIGHT (either may be absent).
struct DeclaredCount {
  std::optional<std::uint64_t> points, wh;
  std::uint64_t declared = 0;  ///< POINTS, else WIDTH*HEIGHT
  bool consistent = true;      ///< POINTS and WIDTH*HEIGHT agree (or one is absent)

  /// The candidate count equal to `available_points` (how many whole records the payload
  /// holds), else (not `exact`) the first that does not exceed it; UINT64_MAX if none.
  std::uint64_t choose_by_payload(std::uint64_t available_points, bool exact) const {
    std::vector<std::uint64_t> cands;
    if (points) cands.push_back(*points);
    if (wh && (!points || *wh != *points)) cands.push_back(*wh);
    for (auto c : cands)
      if (c == available_points) return c;
    if (!exact)
      for (auto c : cands)
        if (c <= available_points) return c;
    return UINT64_MAX;
  }
  /// The note on a disagreement, `what` after the header's counts.
  std::string disagreement(const std::string& what) const {
    return "header disagrees (POINTS " + (points ? std::to_string(*points) : "-") +
           ", WIDTH*HEIGHT " + (wh ? std::to_string(*wh) : "-") + ")" + what;
  }
};

DeclaredCount declared_count(const PcdHeader& h, std::uint64_t data_line, std::string_view source) {
  DeclaredCount d;
  if (h.width && h.height && *h.height != 0 && *h.width > UINT64_MAX / *h.height)
    throw_input_error({source, h.height_line, UINT64_MAX},
                      "WIDTH " + std::to_string(*h.width) + " x HEIGHT " +
                          std::to_string(*h.height) + " points does not fit 64 bits");
  if (h.width && h.height)
    d.wh = *h.width * *h.height;
  else if (h.width && !h.height)
    d.wh = *h.width;
  d.points = h.points;
  if (!d.points && !d.wh)
    throw_input_error({source, data_line - 1, UINT64_MAX},
                      "header has neither POINTS nor WIDTH/HEIGHT");
  d.declared = d.points ? *d.points : *d.wh;
  d.consistent = !(d.points && d.wh && *d.points != *d.wh);
  return d;
}

/// DATA binary: the point count the payload holds whole records of, and the payload.
void binary_payload(const DeclaredCount& d, std::string_view bytes, std::size_t data_start,
                    std::uint64_t point_size, std::string_view source, ReadReport& report,
                    Payload& pl) {
  const std::uint64_t avail = (bytes.size() - data_start) / std::max<std::uint64_t>(point_size, 1);
  if (!d.consistent || d.declared > avail) {
    const std::uint64_t c = d.choose_by_payload(avail, false);
    if (c == UINT64_MAX)
      throw_input_error({source, 0, data_start},
                        "truncated binary data: the header declares " + std::to_string(d.declared) +
                            " points of " + std::to_string(point_size) + " bytes, but only " +
                            std::to_string(bytes.size() - data_start) + " bytes follow");
    if (c != d.declared || !d.consistent)
      report.notes.push_back(d.disagreement("; payload holds " + std::to_string(avail) +
                                            " records: read " + std::to_string(c)));
    pl.n = c;
  }
  pl.bytes = bytes.substr(data_start, static_cast<std::size_t>(pl.n * point_size));
}

/// DATA binary_compressed: the sizes checked, the point count, the payload decompressed.
void compressed_payload(const DeclaredCount& d, std::string_view bytes, std::size_t data_start,
                        std::uint64_t point_size, std::string_view source, ReadReport& report,
                        Payload& pl) {
  if (bytes.size() - data_start < 8)
    throw_input_error({source, 0, data_start},
                      "truncated binary_compressed data: expected 8 bytes of sizes");
  const std::uint32_t csize =
      raw_u32(bytes.data() + data_start, std::endian::native != std::endian::little);
  const std::uint32_t usize =
      raw_u32(bytes.data() + data_start + 4, std::endian::native != std::endian::little);
  if (csize > bytes.size() - data_start - 8)
    throw_input_error({source, 0, data_start},
                      "compressed size " + std::to_string(csize) + " exceeds the " +
                          std::to_string(bytes.size() - data_start - 8) + " bytes present");
  // LZF cannot expand data by more than ~100x: reject absurd sizes before allocating.
  if (static_cast<std::uint64_t>(usize) > static_cast<std::uint64_t>(csize) * 128 + 1024)
    throw_input_error({source, 0, data_start + 4}, "uncompressed size " + std::to_string(usize) +
                                                       " is impossible for " +
                                                       std::to_string(csize) + " compressed bytes");
  if (point_size == 0 || usize % point_size != 0)
    throw_input_error({source, 0, data_start + 4}, "uncompressed size " + std::to_string(usize) +
                                                       " is not a multiple of the point size " +
                                                       std::to_string(point_size));
  const std::uint64_t avail = usize / point_size;
  const std::uint64_t c = d.choose_by_payload(avail, true);
  if (c == UINT64_MAX)
    throw_input_error({source, 0, data_start + 4}, "uncompressed size " + std::to_string(usize) +
                                                       " holds " + std::to_string(avail) +
                                                       " points, but the header declares " +
                                                       std::to_string(d.declared));
  if (c != d.declared || !d.consistent)
    report.notes.push_back(d.disagreement("; compressed payload holds " + std::to_string(avail) +
                                          " points: read " + std::to_string(c)));
  pl.n = c;
  pl.decompressed.resize(usize);
  if (usize > 0) {
    const unsigned got =
        lzf_decompress(bytes.data() + data_start + 8, csize, pl.decompressed.data(), usize);
    if (got != usize)
      throw_input_error({source, 0, data_start + 8}, "LZF decompression failed: expected " +
                                                         std::to_string(usize) + " bytes, got " +
                                                         std::to_string(got));
  }
  pl.bytes = std::string_view(pl.decompressed.data(), pl.decompressed.size());
  pl.soa = true;
}

/// DATA ascii: the data rows counted first, which bounds every allocation; the point count.
void ascii_payload(const DeclaredCount& d, std::string_view bytes, std::size_t data_start,
                   std::uint64_t data_line, std::string_view source, ReadReport& report,
                   Payload& pl) {
  detail::LineReader rows(bytes, data_start, data_line);
  std::string_view line;
  std::uint64_t nrows = 0;
  while (rows.next(line)) {
    std::size_t k = 0;
    while (k < line.size() && detail::is_space(line[k])) ++k;
    if (k < line.size() && line[k] != '#') ++nrows;
  }
  if (!(d.consistent && nrows == d.declared)) {
    const std::uint64_t c = d.choose_by_payload(nrows, false);
    if (c == UINT64_MAX)
      throw_input_error({source, rows.line(), UINT64_MAX},
                        "unexpected end of file: the header declares " +
                            std::to_string(d.declared) + " points but only " +
                            std::to_string(nrows) + " data rows follow");
    report.notes.push_back(d.disagreement(" or with the " + std::to_string(nrows) +
                                          " data rows: read " + std::to_string(c)));
    pl.n = c;
  }
}

Payload resolve_payload(const PcdHeader& h, std::string_view bytes, std::size_t data_start,
                        std::uint64_t data_line, std::uint64_t point_size, std::string_view source,
                        ReadReport& report) {
  const DeclaredCount d = declared_count(h, data_line, source);
  Payload pl;
  pl.n = d.declared;
  if (h.data_kind == "binary")
    binary_payload(d, bytes, data_start, point_size, source, report, pl);
  else if (h.data_kind == "binary_compressed")
    compressed_payload(d, bytes, data_start, point_size, source, report, pl);
  else
    ascii_payload(d, bytes, data_start, data_line, source, report, pl);
  if (pl.n > UINT32_MAX) throw_input_error({source, 0, data_start}, "more than 2^32-1 points");
  if (d.wh && *d.wh == pl.n && h.height && *h.height > 1 && h.width) {
    report.width = static_cast<std::uint32_t>(std::min<std::uint64_t>(*h.width, UINT32_MAX));
    report.height = static_cast<std::uint32_t>(std::min<std::uint64_t>(*h.height, UINT32_MAX));
  }
  return pl;
}

void put(PointCloud& cloud, std::size_t i, const Field& f, double v) {
  detail::put_field(cloud, i, f.target, f.slot, f.st, v);
}

void read_ascii_rows(const std::vector<Field>& fields, std::string_view bytes,
                     std::size_t data_start, std::uint64_t data_line, std::size_t np,
                     std::string_view source, PointCloud& cloud) {
  detail::LineReader rows(bytes, data_start, data_line);
  std::string_view line;
  std::vector<std::string_view> w;
  std::size_t i = 0;
  std::uint64_t tokens_per_row = 0;
  for (const auto& f : fields) tokens_per_row += f.count;
  while (i < np && rows.next(line)) {
    detail::split(line, w, false);
    if (w.empty() || w[0].front() == '#') continue;
    const SourceLocation here{source, rows.line(), UINT64_MAX};
    if (w.size() != tokens_per_row)
      throw_input_error(here, "expected " + std::to_string(tokens_per_row) +
                                  " values per row, found " + std::to_string(w.size()));
    std::size_t t = 0;
    for (const auto& f : fields) {
      if (f.count != 1 || f.target == Target::Skip) {
        t += static_cast<std::size_t>(f.count);
        continue;
      }
      const std::string_view tok = w[t++];
      if (f.target == Target::Rgb) {
        std::uint64_t u;
        double d;
        if (detail::parse_uint64(tok, u) && u <= UINT32_MAX) {
          cloud.colors[i] =
              unpack_rgb(static_cast<std::uint32_t>(u));  // PCL writes packed rgb as an integer
        } else if (detail::parse_double(tok, d)) {
          const float fl = static_cast<float>(d);
          cloud.colors[i] = unpack_rgb(std::bit_cast<std::uint32_t>(fl));
        } else {
          throw_input_error(
              here, "expected a packed rgb value for field '" + f.name + "', found " + quote(tok));
        }
        continue;
      }
      double v;
      if (!detail::parse_double(tok, v))
        throw_input_error(here,
                          "expected a number for field '" + f.name + "', found " + quote(tok));
      if (!detail::fits(v, f.st))
        throw_input_error(here, "field '" + f.name + "' is " + std::string(to_string(f.st)) + " (" +
                                    detail::integer_range(f.st) + "), found " + quote(tok));
      put(cloud, i, f, v);
    }
    ++i;
  }
}

void read_binary_fields(const std::vector<Field>& fields, const Payload& pl,
                        std::uint64_t point_size, std::size_t np, PointCloud& cloud,
                        const Parallel& parallel) {
  const bool swap = std::endian::native != std::endian::little;
  for (const auto& f : fields) {
    if (f.count != 1 || f.target == Target::Skip) continue;
    // Field-major (binary_compressed) or interleaved (binary) layout.
    const std::size_t base =
        pl.soa ? static_cast<std::size_t>(f.offset * pl.n) : static_cast<std::size_t>(f.offset);
    const std::size_t stride =
        pl.soa ? static_cast<std::size_t>(f.size) : static_cast<std::size_t>(point_size);
    const char* p = pl.bytes.data() + base;
    // Rows apart in parallel: each writes only its own points. The same values as put().
    parallel.for_range(np, 65536, [&](std::size_t b, std::size_t e) {
      detail::decode_field_column(cloud, f.target, f.slot, f.st, p, stride, swap, b, e);
    });
  }
}

}  // namespace

MeshData parse_pcd(std::string_view bytes, std::string_view source, const Parallel& parallel) {
  MeshData out;
  out.report.format = "pcd";
  detail::LineReader lines(bytes);
  PcdHeader h = read_header(lines, source);
  out.report.encoding = h.data_kind;
  PointCloud& cloud = out.mesh.vertices;
  bool normals = false, colors = false;
  // Without a FIELDS line, the DATA line (where the fields were due).
  const SourceLocation fields_loc{source, h.fields_line ? h.fields_line : lines.line(), UINT64_MAX};
  const std::uint64_t point_size = layout_fields(h, fields_loc, cloud, out.report, normals, colors);
  const std::size_t data_start = lines.pos() > bytes.size() ? bytes.size() : lines.pos();
  const std::uint64_t data_line = lines.line() + 1;
  const Payload pl =
      resolve_payload(h, bytes, data_start, data_line, point_size, source, out.report);
  const std::size_t np = static_cast<std::size_t>(pl.n);
  resize_huge(cloud.positions, np);
  if (normals) resize_huge(cloud.normals, np);
  if (colors) resize_huge(cloud.colors, np);
  for (auto& a : cloud.attributes) resize_huge(a.values, np);
  out.report.points_in_file = np;
  if (h.data_kind == "ascii")
    read_ascii_rows(h.fields, bytes, data_start, data_line, np, source, cloud);
  else
    read_binary_fields(h.fields, pl, point_size, np, cloud, parallel);
  return out;
}

namespace {

/// The header of a written PCD: one field per x y z, normal, packed rgb and attribute.
std::string pcd_header(const PointCloud& c, const std::vector<detail::BinaryField>& fields,
                       const std::string& kind) {
  std::vector<std::string> names = {"x", "y", "z"};
  if (c.has_normals()) names.insert(names.end(), {"normal_x", "normal_y", "normal_z"});
  if (c.has_colors()) names.push_back("rgb");
  for (const auto& a : c.attributes) names.push_back(a.name);
  std::string s = "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS";
  for (const auto& n : names) {
    s += ' ';
    s += n;
  }
  s += "\nSIZE";
  for (const auto& f : fields) {
    s += ' ';
    s += std::to_string(f.size);
  }
  s += "\nTYPE";
  for (const auto& f : fields) {
    s += ' ';
    s += pcd_type_char(f.type);
  }
  s += "\nCOUNT";
  for (std::size_t k = 0; k < fields.size(); ++k) s += " 1";
  s += "\nWIDTH " + std::to_string(c.size()) + "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS " +
       std::to_string(c.size()) + "\nDATA " + kind + "\n";
  return s;
}

/// DATA ascii: a row per point, rgb packed as an integer.
void write_ascii_rows(detail::Sink& sink, const PointCloud& c,
                      const std::vector<detail::BinaryField>& fields, const Parallel& parallel) {
  const std::size_t first_attr = fields.size() - c.attributes.size();
  detail::write_blocks(
      sink, c.size(), detail::record_size(fields) * 3, parallel,
      [&](std::size_t b, std::size_t e, std::string& out) {
        out.reserve((e - b) * fields.size() * 10);
        for (std::size_t i = b; i < e; ++i) {
          for (int d = 0; d < 3; ++d) {
            if (d) out += ' ';
            detail::append_number(out, c.positions[i][d], ScalarType::Float32);
          }
          if (c.has_normals())
            for (int d = 0; d < 3; ++d) {
              out += ' ';
              detail::append_number(out, c.normals[i][d], ScalarType::Float32);
            }
          if (c.has_colors()) {
            const auto& col = c.colors[i];
            out += ' ';
            detail::append_number(out,
                                  (static_cast<std::uint32_t>(col[0]) << 16) |
                                      (static_cast<std::uint32_t>(col[1]) << 8) | col[2],
                                  ScalarType::UInt32);
          }
          for (std::size_t a = 0; a < c.attributes.size(); ++a) {
            out += ' ';
            detail::append_number(out, c.attributes[a].values[i], fields[first_attr + a].type);
          }
          out += '\n';
        }
      });
}

/// DATA binary_compressed: one LZF stream over the whole column-major payload, as PCL writes it
/// (its readers expect exactly that). The columns are laid out in parallel, and so is the
/// compression.
void write_compressed(detail::Sink& sink, const PointCloud& c,
                      const std::vector<detail::BinaryField>& fields, bool swap,
                      const Parallel& parallel) {
  const std::size_t n = c.size();
  const std::size_t rec = detail::record_size(fields);
  if (static_cast<double>(n) * static_cast<double>(rec) > static_cast<double>(UINT32_MAX))
    throw ParameterError(
        "PCD writer: binary_compressed holds at most 4 GiB of point data; use binary");
  const std::size_t usize = n * rec;
  // Huge-page buffers, not zero-filled (memory.hpp): both are written whole before use.
  huge_vector<char> body(usize > 0 ? usize : 1);
  std::size_t col_at = 0;
  for (const auto& f : fields) {
    char* dst = body.data() + col_at;
    parallel.for_range(n, detail::kBlockRecords, [&](std::size_t b, std::size_t e) {
      detail::encode_column(f, b, e, swap, dst + b * f.size);
    });
    col_at += n * f.size;
  }
  // The stream one lzf_compress call writes, computed on all threads (lzf_stream.hpp).
  const detail::LzfStream z = detail::lzf_compress_stream(body.data(), usize, parallel);
  if (z.size > UINT32_MAX)
    throw ParameterError("PCD writer: the compressed data exceeds 4 GiB; use binary");
  char head[8];
  const std::uint32_t cs = static_cast<std::uint32_t>(z.size),
                      us = static_cast<std::uint32_t>(usize);
  std::memcpy(head, &cs, 4);
  std::memcpy(head + 4, &us, 4);
  sink.write(std::string_view(head, 8));
  for (const std::string_view piece : z.pieces) sink.write(piece);
}

}  // namespace

void write_pcd(detail::Sink& sink, const PointCloud& c, Encoding enc, const Parallel& parallel) {
  c.validate();
  const std::string kind =
      enc == Encoding::Ascii ? "ascii"
                             : (enc == Encoding::BinaryCompressed ? "binary_compressed" : "binary");
  const std::vector<detail::BinaryField> fields =
      detail::cloud_fields(c, true, [](ScalarType t) { return t; });
  sink.write(pcd_header(c, fields, kind));
  const bool swap = std::endian::native != std::endian::little;
  if (enc == Encoding::Ascii) return write_ascii_rows(sink, c, fields, parallel);
  if (enc == Encoding::BinaryCompressed) return write_compressed(sink, c, fields, swap, parallel);
  detail::write_blocks(sink, c.size(), detail::record_size(fields), parallel,
                       [&](std::size_t b, std::size_t e, std::string& out) {
                         detail::encode_records(fields, b, e, swap, out);
                       });
}

}  // namespace slampost::io
