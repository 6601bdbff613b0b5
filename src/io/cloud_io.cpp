#include "slampost/io/cloud_io.hpp"

#include <span>
#include <string>

#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"

namespace slampost::io {

std::string serialize_ply(const PointCloud& c, std::span<const std::array<std::uint32_t, 3>> triangles, Encoding enc);
std::string serialize_pcd(const PointCloud& c, Encoding enc);
std::string serialize_text(const PointCloud& c);
std::string serialize_off(const TriangleMesh& m);

std::string_view to_string(CloudFormat f) {
  switch (f) {
    case CloudFormat::Auto: return "auto";
    case CloudFormat::Ply: return "ply";
    case CloudFormat::Pcd: return "pcd";
    case CloudFormat::Text: return "text";
    case CloudFormat::Off: return "off";
  }
  return "?";
}

CloudFormat format_from_extension(const std::filesystem::path& path) {
  const std::string ext = detail::lower(path.extension().string());
  if (ext == ".ply") return CloudFormat::Ply;
  if (ext == ".pcd") return CloudFormat::Pcd;
  if (ext == ".off") return CloudFormat::Off;
  if (ext == ".xyz" || ext == ".txt" || ext == ".csv" || ext == ".xyzn") return CloudFormat::Text;
  return CloudFormat::Auto;
}

CloudFormat detect_format(std::string_view bytes, const std::filesystem::path& hint) {
  std::string_view b = bytes;
  if (b.starts_with("\xEF\xBB\xBF")) b.remove_prefix(3);
  if (b.starts_with("ply\n") || b.starts_with("ply\r\n")) return CloudFormat::Ply;
  std::size_t i = 0;
  while (i < b.size() && detail::is_space(b[i])) ++i;
  const std::string_view t = b.substr(i, 16);
  if (t.starts_with("# .PCD") || t.starts_with("VERSION") || t.starts_with("FIELDS")) return CloudFormat::Pcd;
  if (t.starts_with("OFF") || t.starts_with("COFF") || t.starts_with("NOFF") || t.starts_with("CNOFF")) return CloudFormat::Off;
  const CloudFormat e = format_from_extension(hint);
  return e == CloudFormat::Auto ? CloudFormat::Text : e;
}

MeshData parse_any(std::string_view bytes, std::string_view source, CloudFormat format, const std::filesystem::path& hint) {
  if (format == CloudFormat::Auto) format = detect_format(bytes, hint);
  MeshData d;
  switch (format) {
    case CloudFormat::Ply: d = parse_ply(bytes, source); break;
    case CloudFormat::Pcd: d = parse_pcd(bytes, source); break;
    case CloudFormat::Off: d = parse_off(bytes, source); break;
    case CloudFormat::Text:
    case CloudFormat::Auto: d = parse_text_cloud(bytes, source); break;
  }
  PointCloud& c = d.mesh.vertices;
  c.validate();
  // Drop non-finite vertices and remap triangles.
  const std::size_t n = c.size();
  std::vector<std::uint32_t> keep, remap(d.mesh.triangles.empty() ? 0 : n, UINT32_MAX);
  keep.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    bool ok = c.positions[i].allFinite();
    if (ok && c.has_normals()) ok = c.normals[i].allFinite();
    if (ok) {
      if (!remap.empty()) remap[i] = static_cast<std::uint32_t>(keep.size());
      keep.push_back(static_cast<std::uint32_t>(i));
    }
  }
  if (keep.size() != n) {
    d.report.dropped_non_finite = n - keep.size();
    c = c.select(keep);
    if (!d.mesh.triangles.empty()) {
      std::vector<std::array<std::uint32_t, 3>> tris;
      for (const auto& t : d.mesh.triangles) {
        if (remap[t[0]] == UINT32_MAX || remap[t[1]] == UINT32_MAX || remap[t[2]] == UINT32_MAX) continue;
        tris.push_back({remap[t[0]], remap[t[1]], remap[t[2]]});
      }
      if (tris.size() != d.mesh.triangles.size())
        d.report.notes.push_back(std::to_string(d.mesh.triangles.size() - tris.size()) + " triangles using non-finite vertices dropped");
      d.mesh.triangles = std::move(tris);
      d.report.faces = d.mesh.triangles.size();
    }
  }
  return d;
}

MeshData read_mesh(const std::filesystem::path& path, const ReadOptions& opt) {
  const std::string bytes = read_file(path);
  const std::string name = path.string();
  return parse_any(bytes, name, opt.format, path);
}

CloudData read_cloud(const std::filesystem::path& path, const ReadOptions& opt) {
  MeshData m = read_mesh(path, opt);
  if (!m.mesh.triangles.empty()) m.report.notes.push_back(std::to_string(m.mesh.triangles.size()) + " triangles ignored: read as a point cloud");
  return CloudData{std::move(m.mesh.vertices), std::move(m.report)};
}

std::string serialize(const TriangleMesh& mesh, CloudFormat format, Encoding enc) {
  switch (format) {
    case CloudFormat::Ply: return serialize_ply(mesh.vertices, mesh.triangles, enc == Encoding::BinaryCompressed ? Encoding::Binary : enc);
    case CloudFormat::Pcd: return serialize_pcd(mesh.vertices, enc == Encoding::BinaryBigEndian ? Encoding::Binary : enc);
    case CloudFormat::Off: return serialize_off(mesh);
    case CloudFormat::Text: return serialize_text(mesh.vertices);
    case CloudFormat::Auto: break;
  }
  throw ParameterError("serialize: no output format given");
}

std::string serialize(const PointCloud& cloud, CloudFormat format, Encoding enc) {
  switch (format) {
    case CloudFormat::Ply: return serialize_ply(cloud, {}, enc == Encoding::BinaryCompressed ? Encoding::Binary : enc);
    case CloudFormat::Pcd: return serialize_pcd(cloud, enc == Encoding::BinaryBigEndian ? Encoding::Binary : enc);
    case CloudFormat::Off: return serialize_off(TriangleMesh{cloud, {}});
    case CloudFormat::Text: return serialize_text(cloud);
    case CloudFormat::Auto: break;
  }
  throw ParameterError("serialize: no output format given");
}

namespace {
CloudFormat output_format(const std::filesystem::path& path, const WriteOptions& opt) {
  CloudFormat f = opt.format == CloudFormat::Auto ? format_from_extension(path) : opt.format;
  if (f == CloudFormat::Auto)
    throw ParameterError(path.string() + ": unknown output extension '" + path.extension().string() + "', expected .ply, .pcd, .xyz, .txt, .csv or .off");
  return f;
}
}  // namespace

void write_mesh(const std::filesystem::path& path, const TriangleMesh& mesh, const WriteOptions& opt) {
  ensure_not_input(path, opt.inputs);
  write_file_atomic(path, serialize(mesh, output_format(path, opt), opt.encoding));
}

void write_cloud(const std::filesystem::path& path, const PointCloud& cloud, const WriteOptions& opt) {
  ensure_not_input(path, opt.inputs);
  write_file_atomic(path, serialize(cloud, output_format(path, opt), opt.encoding));
}

}  // namespace slampost::io
