// OccupancyMap's files: liboctomap's .bt (binary, maximum likelihood) and .ot (full), written
// as liboctomap writes them and read after checking what liboctomap would read unchecked.
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "occupancy_impl.hpp"
#include "slampost/core/error.hpp"
#include "slampost/io/file.hpp"

namespace slampost::octo {

namespace {

/// The first lines of liboctomap's files: .bt (binary, maximum likelihood) and .ot (full).
constexpr std::string_view kBtHeader = "# Octomap OcTree binary file";
constexpr std::string_view kOtHeader = "# Octomap OcTree file";

/// The offset of the tree data after liboctomap's header lines ("id", "size", "res", "data", one
/// per line, as its writers make them), and the resolution; throws InputError for a header
/// without a data line, an id other than OcTree, or a resolution that is not a finite number > 0.
std::size_t check_header(std::string_view bytes, const std::string& src, double& res) {
  std::size_t pos = bytes.find('\n');
  res = 0;
  bool have_res = false;
  std::string id;
  for (int lines = 0; pos != std::string_view::npos && lines < 64; ++lines) {
    const std::size_t end = bytes.find('\n', pos + 1);
    if (end == std::string_view::npos) break;
    std::istringstream ls{std::string(bytes.substr(pos + 1, end - pos - 1))};
    pos = end;
    std::string key;
    ls >> key;
    if (key == "id") ls >> id;
    if (key == "res") have_res = static_cast<bool>(ls >> res);
    if (key != "data") continue;
    if (id != "OcTree")
      throw InputError(src + ": OctoMap header: id '" + id + "' is not an occupancy OcTree");
    if (!have_res || !(res > 0) || !std::isfinite(res))
      throw InputError(src + ": OctoMap header: 'res' must be a finite number > 0");
    return end + 1;
  }
  throw InputError(src + ": OctoMap header without a 'data' line");
}

/// Walks the tree data as liboctomap will read it, without building anything: a node of a .bt
/// is 2 bytes (2 bits per child: 01 occupied leaf, 10 free leaf, 11 inner), of an .ot a 4-byte
/// value and a byte of child bits. liboctomap reads past the end and below the finest level
/// without checking, so a truncated or deeper tree is an InputError naming the byte offset.
/// Returns the end of the tree data; `nodes` gets the tree's node count.
std::size_t check_tree(std::string_view bytes, std::size_t at, bool bt, const std::string& src,
                       std::size_t& nodes) {
  std::size_t off = at;
  nodes = 1;
  auto fail = [&](const std::string& what) {
    throw InputError(src + ": byte " + std::to_string(off) + ": " + what);
  };
  // Depth-first, in liboctomap's order: a stack of nodes still to read, with their depth.
  std::vector<std::uint8_t> stack{0};
  while (!stack.empty()) {
    const std::uint8_t depth = stack.back();
    stack.pop_back();
    const std::size_t record = bt ? 2 : 5;
    if (bytes.size() - off < record) fail("the tree data ends inside a node");
    unsigned inner = 0;  // children with records of their own, all one level down
    if (bt) {
      for (int half = 0; half < 2; ++half) {
        const auto b = static_cast<unsigned char>(bytes[off + static_cast<std::size_t>(half)]);
        for (int i = 0; i < 4; ++i) {
          const unsigned code = (b >> (2 * i)) & 3u;
          nodes += code != 0;
          inner += code == 3u;
        }
      }
    } else {
      const auto b = static_cast<unsigned char>(bytes[off + 4]);
      for (int i = 0; i < 8; ++i) inner += (b >> i) & 1u;
      nodes += inner;
    }
    // A .bt's leaf children are cells one level down: inner nodes stop one level earlier.
    const unsigned max_depth = bt ? 15u : 16u;
    if (inner > 0 && depth + 1u > max_depth) fail("a node below the octree's 16 levels");
    off += record;
    stack.insert(stack.end(), inner, static_cast<std::uint8_t>(depth + 1));
  }
  return off;
}

}  // namespace

std::string OccupancyMap::serialize_bt() const {
  // liboctomap's writeBinaryConst, byte for byte (its header, with the resolution at the
  // stream's default 6 significant digits), without the line it prints on stderr after it.
  std::ostringstream os(std::ios::binary);
  os << kBtHeader
     << "\n# (feel free to add / change comments, but leave the first line as it is!)\n#\n"
     << "id " << impl_->tree.getTreeType() << "\nsize " << impl_->tree.size() << "\nres "
     << impl_->tree.getResolution() << "\ndata\n";
  if (!impl_->tree.writeBinaryData(os)) throw Error("octomap: writing the .bt stream failed");
  return os.str();
}

std::string OccupancyMap::serialize_ot() const {
  std::ostringstream os(std::ios::binary);
  if (!impl_->tree.write(os)) throw Error("octomap: writing the .ot stream failed");
  return os.str();
}

void OccupancyMap::write_bt(const std::filesystem::path& path,
                            const std::vector<std::filesystem::path>& inputs) const {
  io::ensure_not_input(path, inputs);
  io::write_file_atomic(path, serialize_bt());
}

void OccupancyMap::write_ot(const std::filesystem::path& path,
                            const std::vector<std::filesystem::path>& inputs) const {
  io::ensure_not_input(path, inputs);
  io::write_file_atomic(path, serialize_ot());
}

OccupancyMap OccupancyMap::read_bt(const std::filesystem::path& path) {
  const std::string bytes = io::read_file(path);
  if (!bytes.starts_with(kBtHeader))
    throw InputError(path.string() + ": not a readable OctoMap binary (.bt) file");
  return parse(bytes, path.string());
}

OccupancyMap OccupancyMap::read(const std::filesystem::path& path) {
  return parse(io::read_file(path), path.string());
}

bool OccupancyMap::is_octree_file(const std::filesystem::path& path) {
  // Only a regular file is opened: a FIFO would block here, and the readers refuse it.
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return false;
  std::ifstream f(path, std::ios::binary);
  char head[32] = {};
  f.read(head, sizeof head);
  const std::string_view h(head, static_cast<std::size_t>(f.gcount()));
  return h.starts_with(kBtHeader) || h.starts_with(kOtHeader);
}

OccupancyMap OccupancyMap::parse(std::string_view bytes, std::string_view source) {
  const std::string src(source);
  const bool bt = bytes.starts_with(kBtHeader);
  if (!bt && !bytes.starts_with(kOtHeader))
    throw InputError(src +
                     ": not an OctoMap file (expected the first line '# Octomap OcTree binary "
                     "file' (.bt) or '# Octomap OcTree file' (.ot))");
  // liboctomap reads a header of our making and exactly the tree data checked here.
  double res = 0;
  std::size_t nodes = 0;
  const std::size_t data = check_header(bytes, src, res);
  const std::size_t end = check_tree(bytes, data, bt, src, nodes);
  // The header is checked: liboctomap reads the node data only (its readers print the tree
  // type and the node count on stderr, and the library never prints).
  OccupancyParams p;
  p.resolution = res;
  OccupancyMap m(p);
  std::istringstream data_only{std::string(bytes.substr(data, end - data)), std::ios::binary};
  auto& tree = m.impl_->tree;
  if (bt ? !tree.readBinaryData(data_only) : !tree.readData(data_only))
    throw InputError(src + (bt ? ": not a readable OctoMap binary (.bt) file"
                               : ": not a readable OcTree (.ot) file"));
  if (tree.size() != nodes)
    throw InputError(src + ": liboctomap read " + std::to_string(tree.size()) +
                     " nodes where the data holds " + std::to_string(nodes));
  return m;
}

}  // namespace slampost::octo
