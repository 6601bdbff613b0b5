#include "slampost/io/cloud_io.hpp"

#include <span>
#include <string>

#include "block_writer.hpp"
#include "parse_util.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"
#include "slampost/io/sparse_model.hpp"

namespace slampost::io {

void write_ply(detail::Sink& sink, const PointCloud& c,
               std::span<const std::array<std::uint32_t, 3>> triangles, Encoding enc,
               const Parallel& parallel);
void write_pcd(detail::Sink& sink, const PointCloud& c, Encoding enc, const Parallel& parallel);
void write_text(detail::Sink& sink, const PointCloud& c, const Parallel& parallel);
std::string serialize_off(const TriangleMesh& m);

std::string_view to_string(CloudFormat f) {
  switch (f) {
    case CloudFormat::Auto:
      return "auto";
    case CloudFormat::Ply:
      return "ply";
    case CloudFormat::Pcd:
      return "pcd";
    case CloudFormat::Text:
      return "text";
    case CloudFormat::Off:
      return "off";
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
  if (t.starts_with("# .PCD") || t.starts_with("VERSION") || t.starts_with("FIELDS"))
    return CloudFormat::Pcd;
  if (t.starts_with("OFF") || t.starts_with("COFF") || t.starts_with("NOFF") ||
      t.starts_with("CNOFF"))
    return CloudFormat::Off;
  const CloudFormat e = format_from_extension(hint);
  return e == CloudFormat::Auto ? CloudFormat::Text : e;
}

MeshData parse_any(std::string_view bytes, std::string_view source, CloudFormat format,
                   const std::filesystem::path& hint, const Parallel& parallel) {
  if (format == CloudFormat::Auto) format = detect_format(bytes, hint);
  MeshData d;
  switch (format) {
    case CloudFormat::Ply:
      d = parse_ply(bytes, source, parallel);
      break;
    case CloudFormat::Pcd:
      d = parse_pcd(bytes, source, parallel);
      break;
    case CloudFormat::Off:
      d = parse_off(bytes, source);
      break;
    case CloudFormat::Text:
    case CloudFormat::Auto:
      d = parse_text_cloud(bytes, source);
      break;
  }
  PointCloud& c = d.mesh.vertices;
  c.validate();
  // Drop non-finite vertices and remap triangles. Most files have none: count them first, so
  // that a clean file allocates nothing more (fresh memory costs a page fault per 4 KiB).
  const std::size_t n = c.size();
  auto finite = [&](std::size_t i) {
    return c.positions[i].allFinite() && (!c.has_normals() || c.normals[i].allFinite());
  };
  std::size_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) bad += finite(i) ? 0 : 1;
  if (bad == 0) return d;
  std::vector<std::uint32_t> keep, remap(d.mesh.triangles.empty() ? 0 : n, UINT32_MAX);
  keep.reserve(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (finite(i)) {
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
        if (remap[t[0]] == UINT32_MAX || remap[t[1]] == UINT32_MAX || remap[t[2]] == UINT32_MAX)
          continue;
        tris.push_back({remap[t[0]], remap[t[1]], remap[t[2]]});
      }
      if (tris.size() != d.mesh.triangles.size())
        d.report.notes.push_back(std::to_string(d.mesh.triangles.size() - tris.size()) +
                                 " triangles using non-finite vertices dropped");
      d.mesh.triangles = std::move(tris);
      d.report.faces = d.mesh.triangles.size();
    }
  }
  return d;
}

MeshData read_mesh(const std::filesystem::path& path, const ReadOptions& opt) {
  // A folder can only be a sparse model: say which of its files are missing.
  if (std::error_code ec; std::filesystem::is_directory(path, ec))
    throw InputError(why_not_a_model(path));
  const huge_vector<char> bytes = read_file_bytes(path);
  const std::string name = path.string();
  return parse_any(std::string_view(bytes.data(), bytes.size()), name, opt.format, path,
                   opt.parallel);
}

CloudData read_cloud(const std::filesystem::path& path, const ReadOptions& opt) {
  MapData m = read_map(path, opt);  // the one place that tells a sparse model from a cloud
  return CloudData{std::move(m.cloud), std::move(m.report)};
}

namespace {

void encode(detail::Sink& sink, const PointCloud& cloud,
            std::span<const std::array<std::uint32_t, 3>> triangles, CloudFormat format,
            Encoding enc, const Parallel& parallel) {
  switch (format) {
    case CloudFormat::Ply:
      return write_ply(sink, cloud, triangles,
                       enc == Encoding::BinaryCompressed ? Encoding::Binary : enc, parallel);
    case CloudFormat::Pcd:
      return write_pcd(sink, cloud, enc == Encoding::BinaryBigEndian ? Encoding::Binary : enc,
                       parallel);
    case CloudFormat::Off:
      return sink.write(serialize_off(TriangleMesh{cloud, {triangles.begin(), triangles.end()}}));
    case CloudFormat::Text:
      return write_text(sink, cloud, parallel);
    case CloudFormat::Auto:
      break;
  }
  throw ParameterError("serialize: no output format given");
}

CloudFormat output_format(const std::filesystem::path& path, const WriteOptions& opt) {
  CloudFormat f = opt.format == CloudFormat::Auto ? format_from_extension(path) : opt.format;
  if (f == CloudFormat::Auto)
    throw ParameterError(path.string() + ": unknown output extension '" +
                         path.extension().string() +
                         "', expected .ply, .pcd, .xyz, .txt, .csv or .off");
  return f;
}

void write_atomic(const std::filesystem::path& path, const PointCloud& cloud,
                  std::span<const std::array<std::uint32_t, 3>> triangles,
                  const WriteOptions& opt) {
  ensure_not_input(path, opt.inputs);
  const CloudFormat format = output_format(path, opt);
  AtomicFile file(path);
  detail::FileSink sink(file);
  encode(sink, cloud, triangles, format, opt.encoding, opt.parallel);
  file.commit();
}

}  // namespace

std::string serialize(const TriangleMesh& mesh, CloudFormat format, Encoding enc,
                      const Parallel& parallel) {
  std::string out;
  detail::StringSink sink(out);
  encode(sink, mesh.vertices, mesh.triangles, format, enc, parallel);
  return out;
}

std::string serialize(const PointCloud& cloud, CloudFormat format, Encoding enc,
                      const Parallel& parallel) {
  std::string out;
  detail::StringSink sink(out);
  encode(sink, cloud, {}, format, enc, parallel);
  return out;
}

void write_mesh(const std::filesystem::path& path, const TriangleMesh& mesh,
                const WriteOptions& opt) {
  write_atomic(path, mesh.vertices, mesh.triangles, opt);
}

void write_cloud(const std::filesystem::path& path, const PointCloud& cloud,
                 const WriteOptions& opt) {
  write_atomic(path, cloud, {}, opt);
}

}  // namespace slampost::io
