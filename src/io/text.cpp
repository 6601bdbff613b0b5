// Text clouds (.xyz/.txt/.csv) and OFF meshes.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "block_writer.hpp"
#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/cloud_io.hpp"

namespace slampost::io {
namespace {

/// Columns a text cloud row may have (the bound of every reader).
constexpr std::size_t kMaxTextColumns = detail::kMaxRecordValues;

using detail::quote;

/// A token that starts as a number does ("-1", ".5", "0x1p3", "1,5e3"): a line of only such
/// tokens is a data row, even when one of them is not a number slampost reads.
bool starts_as_number(std::string_view t) {
  if (!t.empty() && (t.front() == '-' || t.front() == '+')) t.remove_prefix(1);
  if (!t.empty() && t.front() == '.') t.remove_prefix(1);
  return !t.empty() && t.front() >= '0' && t.front() <= '9';
}

bool all_numbers(const std::vector<std::string_view>& toks) {
  double d;
  for (auto t : toks)
    if (!detail::parse_double(t, d)) return false;
  return !toks.empty();
}

enum class Col { X, Y, Z, NX, NY, NZ, R, G, B, Attr };

Col column_role(const std::string& n) {
  if (n == "x" || n == "//x") return Col::X;
  if (n == "y") return Col::Y;
  if (n == "z") return Col::Z;
  if (n == "nx" || n == "normal_x") return Col::NX;
  if (n == "ny" || n == "normal_y") return Col::NY;
  if (n == "nz" || n == "normal_z") return Col::NZ;
  if (n == "r" || n == "red") return Col::R;
  if (n == "g" || n == "green") return Col::G;
  if (n == "b" || n == "blue") return Col::B;
  return Col::Attr;
}

}  // namespace

MeshData parse_text_cloud(std::string_view bytes, std::string_view source) {
  MeshData out;
  out.report.format = "text";
  out.report.encoding = "ascii";
  detail::LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> toks;
  std::vector<std::string> header;  // column names, when the file names them
  bool commas = false;
  std::size_t ncols = 0;
  std::uint64_t first_data_line = 0;
  std::size_t first_data_pos = 0;
  // A UTF-8 byte order mark (Windows editors write one) is not part of the first line.
  if (bytes.starts_with("\xEF\xBB\xBF")) {
    lines = detail::LineReader(bytes, 3);
    out.report.notes.push_back("a UTF-8 byte order mark skipped");
  }
  // Find the header (a comment or plain line of names) and the first data line.
  std::size_t line_start = 0;
  while (true) {
    line_start = lines.pos();
    if (!lines.next(line)) break;
    std::string_view l = line;
    while (!l.empty() && detail::is_space(l.front())) l.remove_prefix(1);
    if (l.empty()) continue;
    const bool comment = l.front() == '#' || l.starts_with("//");
    if (comment) l.remove_prefix(l.front() == '#' ? 1 : 2);
    const bool c = l.find(',') != std::string_view::npos || l.find(';') != std::string_view::npos;
    detail::split(l, toks, c);
    if (!comment && all_numbers(toks)) {
      commas = c;
      ncols = toks.size();
      first_data_line = lines.line();
      first_data_pos = line_start;
      break;
    }
    if (!comment && !toks.empty() && std::all_of(toks.begin(), toks.end(), starts_as_number)) {
      const auto bad = std::find_if(toks.begin(), toks.end(), [](std::string_view t) {
        double d;
        return !detail::parse_double(t, d);
      });
      throw_input_error({source, lines.line(), UINT64_MAX},
                        "expected a decimal number in column " +
                            std::to_string(bad - toks.begin() + 1) + ", found " + quote(*bad) +
                            " (hexadecimal floats and decimal commas are not read)");
    }
    if (!toks.empty() && !all_numbers(toks)) {
      if (!comment && !header.empty())
        throw_input_error({source, lines.line(), UINT64_MAX},
                          "expected a row of numbers, found " + quote(toks[0]));
      if (!comment || toks.size() >= 3) {
        header.clear();
        for (auto t : toks) header.push_back(detail::lower(t));
      }
    }
  }
  if (ncols == 0) {
    if (bytes.empty())
      throw_input_error({source, 0, UINT64_MAX}, "empty file: expected rows of 'x y z'");
    throw_input_error({source, lines.line(), UINT64_MAX}, "no data rows: expected rows of 'x y z'");
  }
  if (ncols < 3)
    throw_input_error({source, first_data_line, UINT64_MAX},
                      "expected at least 3 columns (x y z), found " + std::to_string(ncols));
  if (ncols > kMaxTextColumns)
    throw_input_error({source, first_data_line, UINT64_MAX},
                      "expected at most " + std::to_string(kMaxTextColumns) +
                          " columns per row, found " + std::to_string(ncols));

  // Column roles.
  std::vector<Col> roles(ncols, Col::Attr);
  std::vector<std::string> names(ncols);
  if (!header.empty() && header.size() == ncols) {
    for (std::size_t i = 0; i < ncols; ++i) {
      names[i] = header[i];
      roles[i] = column_role(header[i]);
    }
    out.report.notes.push_back("columns named by the header line");
  } else {
    if (!header.empty())
      out.report.notes.push_back("header line has " + std::to_string(header.size()) +
                                 " names for " + std::to_string(ncols) + " columns: ignored");
    std::size_t first = 0;
    if (ncols == 4 || ncols == 7) {
      first = 1;
      names[0] = "id";
      out.report.notes.push_back(
          std::to_string(ncols) +
          " columns: the first is taken as an index/timestamp column ('id')");
    }
    roles[first] = Col::X;
    roles[first + 1] = Col::Y;
    roles[first + 2] = Col::Z;
    if (ncols - first == 6) {
      roles[first + 3] = Col::NX;
      roles[first + 4] = Col::NY;
      roles[first + 5] = Col::NZ;
      out.report.notes.push_back("6 coordinate columns: read as x y z nx ny nz");
    }
    for (std::size_t i = 0; i < ncols; ++i)
      if (roles[i] == Col::Attr && names[i].empty()) names[i] = "field" + std::to_string(i);
    if (ncols - first > 6 || ncols - first == 4 || ncols - first == 5)
      out.report.notes.push_back("extra columns kept as attributes field<N>");
  }
  auto count = [&](Col c) { return std::count(roles.begin(), roles.end(), c); };
  if (count(Col::X) != 1 || count(Col::Y) != 1 || count(Col::Z) != 1)
    throw_input_error({source, first_data_line, UINT64_MAX},
                      "the header must name exactly one x, y and z column");
  const bool normals = count(Col::NX) == 1 && count(Col::NY) == 1 && count(Col::NZ) == 1;
  const bool colors = count(Col::R) == 1 && count(Col::G) == 1 && count(Col::B) == 1;
  PointCloud& cloud = out.mesh.vertices;
  std::vector<int> slot(ncols, -1);
  detail::UniqueNames used;
  for (std::size_t i = 0; i < ncols; ++i) {
    if ((!normals && (roles[i] == Col::NX || roles[i] == Col::NY || roles[i] == Col::NZ)) ||
        (!colors && (roles[i] == Col::R || roles[i] == Col::G || roles[i] == Col::B)))
      roles[i] = Col::Attr;
    if (roles[i] == Col::Attr) {
      const std::string n = used.take(names[i].empty() ? "field" + std::to_string(i) : names[i]);
      cloud.attributes.push_back(Attribute{n, ScalarType::Float64, {}});
      slot[i] = static_cast<int>(cloud.attributes.size() - 1);
    }
  }
  // Reserve from a bound: every row needs at least 2*ncols-1 bytes.
  const std::size_t bound = (bytes.size() - first_data_pos) / (2 * ncols - 1) + 1;
  cloud.positions.reserve(bound);
  if (normals) cloud.normals.reserve(bound);
  if (colors) cloud.colors.reserve(bound);
  for (auto& a : cloud.attributes) a.values.reserve(bound);

  detail::LineReader rows(bytes, first_data_pos, first_data_line);
  double v[64];
  std::vector<double> vals(ncols);
  while (rows.next(line)) {
    std::string_view l = line;
    while (!l.empty() && detail::is_space(l.front())) l.remove_prefix(1);
    if (l.empty() || l.front() == '#' || l.starts_with("//")) continue;
    detail::split(l, toks, commas);
    const SourceLocation here{source, rows.line(), UINT64_MAX};
    if (toks.size() != ncols)
      throw_input_error(here, "expected " + std::to_string(ncols) + " values (as on line " +
                                  std::to_string(first_data_line) + "), found " +
                                  std::to_string(toks.size()));
    for (std::size_t i = 0; i < ncols; ++i)
      if (!detail::parse_double(toks[i], vals[i]))
        throw_input_error(here, "expected a number in column " + std::to_string(i + 1) +
                                    ", found " + quote(toks[i]));
    Eigen::Vector3f p = Eigen::Vector3f::Zero(), n = Eigen::Vector3f::Zero();
    Color col{0, 0, 0};
    for (std::size_t i = 0; i < ncols; ++i) {
      switch (roles[i]) {
        case Col::X:
          p.x() = static_cast<float>(vals[i]);
          break;
        case Col::Y:
          p.y() = static_cast<float>(vals[i]);
          break;
        case Col::Z:
          p.z() = static_cast<float>(vals[i]);
          break;
        case Col::NX:
          n.x() = static_cast<float>(vals[i]);
          break;
        case Col::NY:
          n.y() = static_cast<float>(vals[i]);
          break;
        case Col::NZ:
          n.z() = static_cast<float>(vals[i]);
          break;
        case Col::R:
        case Col::G:
        case Col::B:
          // A colour outside 0..255 is an error, never clamped.
          if (!(vals[i] >= 0 && vals[i] <= 255))
            throw_input_error(here, "colour column " + std::to_string(i + 1) + " ('" + names[i] +
                                        "') is " + quote(toks[i]) + ", expected 0 .. 255");
          col[static_cast<int>(roles[i]) - static_cast<int>(Col::R)] =
              static_cast<std::uint8_t>(vals[i]);
          break;
        case Col::Attr:
          cloud.attributes[static_cast<std::size_t>(slot[i])].values.push_back(vals[i]);
          break;
      }
    }
    (void)v;
    cloud.positions.push_back(p);
    if (normals) cloud.normals.push_back(n);
    if (colors) cloud.colors.push_back(col);
  }
  if (cloud.size() > UINT32_MAX)
    throw_input_error({source, 0, UINT64_MAX}, "more than 2^32-1 points");
  out.report.points_in_file = cloud.size();
  return out;
}

void write_text(detail::Sink& sink, const PointCloud& c, const Parallel& parallel) {
  c.validate();
  std::string s = "# x y z";
  if (c.has_normals()) s += " nx ny nz";
  if (c.has_colors()) s += " red green blue";
  for (const auto& a : c.attributes) s += " " + a.name;
  s += '\n';
  sink.write(s);
  detail::write_blocks(sink, c.size(), (3 + c.attributes.size()) * 12, parallel,
                       [&](std::size_t b, std::size_t e, std::string& out) {
                         out.reserve((e - b) * (3 + c.attributes.size()) * 12);
                         // float32 attributes as float64 text, as the text writer always did
                         for (std::size_t i = b; i < e; ++i)
                           detail::append_text_row(out, c, i, [](ScalarType t) {
                             return t == ScalarType::Float32 ? ScalarType::Float64 : t;
                           });
                       });
}

namespace {

/// The tokens of an OFF file after its keyword, '#' comments stripped, each with its line; the
/// cursor the parser reads them with.
struct OffTokens {
  std::vector<std::pair<std::string_view, std::uint64_t>> all;  // token, line
  bool has_normals = false, has_colors = false;
  std::uint64_t last_line = 0;  ///< the line an error past the last token names
  std::string_view source;
  std::size_t t = 0;  ///< the next token

  SourceLocation loc() const {
    return {source, t < all.size() ? all[t].second : last_line, UINT64_MAX};
  }
  double num(std::string_view what) {
    if (t >= all.size())
      throw_input_error(loc(), "unexpected end of file, expected " + std::string(what));
    double d;
    if (!detail::parse_double(all[t].first, d))
      throw_input_error(
          loc(), "expected a number (" + std::string(what) + "), found " + quote(all[t].first));
    ++t;
    return d;
  }
  std::int64_t integer(std::string_view what) {
    if (t >= all.size())
      throw_input_error(loc(), "unexpected end of file, expected " + std::string(what));
    std::int64_t v;
    if (!detail::parse_int64(all[t].first, v))
      throw_input_error(
          loc(), "expected an integer (" + std::string(what) + "), found " + quote(all[t].first));
    ++t;
    return v;
  }
  /// Skips the rest of line `line` (an alpha value, per-face colour values).
  void skip_line(std::uint64_t line) {
    while (t < all.size() && all[t].second == line) ++t;
  }
};

/// The OFF keyword (OFF, COFF, NOFF, CNOFF) checked, and the tokens after it.
OffTokens off_tokens(std::string_view bytes, std::string_view source) {
  OffTokens T;
  T.source = source;
  // Strip '#' comments while keeping line numbers: tokenise line by line.
  detail::LineReader lines(bytes);
  std::string_view line;
  std::vector<std::string_view> toks;
  bool first = true;
  while (lines.next(line)) {
    const auto hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
    detail::split(line, toks, false);
    std::size_t k = 0;
    if (first && !toks.empty()) {
      std::string_view kw = toks[0];
      if (!kw.ends_with("OFF"))
        throw_input_error({source, lines.line(), UINT64_MAX},
                          "expected the OFF keyword (OFF, COFF, NOFF, CNOFF), found " + quote(kw));
      std::string_view pre = kw.substr(0, kw.size() - 3);
      T.has_colors = pre.find('C') != std::string_view::npos;
      T.has_normals = pre.find('N') != std::string_view::npos;
      if (pre.find_first_not_of("CN") != std::string_view::npos)
        throw_input_error(
            {source, lines.line(), UINT64_MAX},
            "unsupported OFF variant " + quote(kw) + ", expected OFF, COFF, NOFF or CNOFF");
      first = false;
      k = 1;
    }
    for (; k < toks.size(); ++k) T.all.emplace_back(toks[k], lines.line());
  }
  if (first)
    throw_input_error({source, 1, UINT64_MAX}, bytes.empty()
                                                   ? "empty file: expected the OFF keyword"
                                                   : "expected the OFF keyword");
  T.last_line = lines.line();
  return T;
}

/// The vertex colours from their values (three a vertex): either all 0..255 integers or all
/// 0..1 floats, decided once for the file.
void off_colours(const std::vector<double>& colour_values, PointCloud& c) {
  bool unit = true;
  for (double v : colour_values) unit = unit && v >= 0.0 && v <= 1.0;
  bool fractional = false;
  for (double v : colour_values) fractional = fractional || std::floor(v) != v;
  const double scale = unit && fractional ? 255.0 : 1.0;
  for (std::size_t i = 0; i < colour_values.size(); ++i) {
    const double v = colour_values[i] * scale;
    c.colors[i / 3][i % 3] =
        static_cast<std::uint8_t>(std::lround(std::clamp(v == v ? v : 0.0, 0.0, 255.0)));
  }
}

/// `nf` faces fan-triangulated into `mesh`; returns how many had fewer than 3 vertices.
std::uint64_t off_faces(OffTokens& T, std::int64_t nf, std::int64_t nv, TriangleMesh& mesh) {
  std::uint64_t skipped = 0;
  for (std::int64_t f = 0; f < nf; ++f) {
    const std::uint64_t fl = T.t < T.all.size() ? T.all[T.t].second : 0;
    const std::int64_t k = T.integer("face vertex count");
    if (k < 0 || static_cast<std::uint64_t>(k) > T.all.size() - T.t)
      throw_input_error({T.source, fl, UINT64_MAX},
                        "face vertex count " + std::to_string(k) + " out of range");
    std::vector<std::uint32_t> poly;
    for (std::int64_t j = 0; j < k; ++j) {
      const std::int64_t idx = T.integer("vertex index");
      if (idx < 0 || idx >= nv)
        throw_input_error({T.source, fl, UINT64_MAX}, "face references vertex " +
                                                          std::to_string(idx) + ", expected 0.." +
                                                          std::to_string(nv - 1));
      poly.push_back(static_cast<std::uint32_t>(idx));
    }
    // Optional per-face colour values up to the end of the line.
    T.skip_line(fl);
    if (poly.size() < 3) {
      ++skipped;
      continue;
    }
    for (std::size_t j = 1; j + 1 < poly.size(); ++j)
      mesh.triangles.push_back({poly[0], poly[j], poly[j + 1]});
  }
  return skipped;
}

}  // namespace

MeshData parse_off(std::string_view bytes, std::string_view source) {
  MeshData out;
  out.report.format = "off";
  out.report.encoding = "ascii";
  OffTokens T = off_tokens(bytes, source);
  const bool has_normals = T.has_normals, has_colors = T.has_colors;
  const std::int64_t nv = T.integer("vertex count");
  const std::int64_t nf = T.integer("face count");
  T.integer("edge count");
  const std::size_t per_vertex = 3 + (has_normals ? 3 : 0) + (has_colors ? 3 : 0);
  const std::uint64_t values_left = T.all.size() - T.t;
  if (nv < 0 || nf < 0 || static_cast<std::uint64_t>(nv) > values_left / per_vertex ||
      static_cast<std::uint64_t>(nv) * per_vertex + static_cast<std::uint64_t>(nf) > values_left)
    throw_input_error(T.loc(), "counts " + std::to_string(nv) + " vertices / " +
                                   std::to_string(nf) + " faces exceed the " +
                                   std::to_string(T.all.size() - T.t) + " values in the file");
  PointCloud& c = out.mesh.vertices;
  c.positions.resize(static_cast<std::size_t>(nv));
  if (has_normals) c.normals.resize(static_cast<std::size_t>(nv));
  if (has_colors) c.colors.resize(static_cast<std::size_t>(nv));
  std::vector<double> colour_values;
  for (std::int64_t i = 0; i < nv; ++i) {
    const auto ii = static_cast<std::size_t>(i);
    const std::uint64_t vl = T.t < T.all.size() ? T.all[T.t].second : 0;
    for (int d = 0; d < 3; ++d) c.positions[ii][d] = static_cast<float>(T.num("vertex coordinate"));
    if (has_normals)
      for (int d = 0; d < 3; ++d) c.normals[ii][d] = static_cast<float>(T.num("vertex normal"));
    if (has_colors)
      for (std::size_t d = 0; d < 3; ++d) colour_values.push_back(T.num("vertex colour"));
    T.skip_line(vl);  // the rest of the line, e.g. an alpha value
  }
  if (has_colors) off_colours(colour_values, c);
  const std::uint64_t skipped = off_faces(T, nf, nv, out.mesh);
  if (skipped)
    out.report.notes.push_back(std::to_string(skipped) +
                               " faces with fewer than 3 vertices ignored");
  out.report.points_in_file = static_cast<std::uint64_t>(nv);
  out.report.faces = out.mesh.triangles.size();
  return out;
}

std::string serialize_off(const TriangleMesh& m) {
  const PointCloud& c = m.vertices;
  std::string s = c.has_colors() ? "COFF\n" : "OFF\n";
  s += std::to_string(c.size()) + " " + std::to_string(m.triangles.size()) + " 0\n";
  for (std::size_t i = 0; i < c.size(); ++i) {
    for (int d = 0; d < 3; ++d) {
      if (d) s += ' ';
      detail::append_float(s, c.positions[i][d]);
    }
    if (c.has_colors())
      for (std::size_t d = 0; d < 3; ++d) {
        s += ' ';
        detail::append_number(s, c.colors[i][d], ScalarType::UInt8);
      }
    s += '\n';
  }
  for (const auto& t : m.triangles)
    s += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) +
         "\n";
  return s;
}

}  // namespace slampost::io
