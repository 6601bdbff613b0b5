#include "slampost/io/file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <system_error>
#include <vector>

#include "slampost/core/error.hpp"

namespace slampost::io {

namespace {

/// Opens `path` for reading after the checks of read_file; returns the stream and its size.
std::ifstream open_for_reading(const std::filesystem::path& path, std::size_t& size) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (std::filesystem::is_directory(st))
    throw InputError(path.string() + ": is a directory, expected a file");
  if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
    throw InputError(path.string() +
                     ": is not a regular file (a FIFO, socket or device): slampost reads only "
                     "regular files, which cannot block or be endless");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw InputError(path.string() + ": cannot open for reading (" + std::strerror(errno) + ")");
  in.seekg(0, std::ios::end);
  const auto end = in.tellg();
  if (end < 0) throw InputError(path.string() + ": cannot determine the file size");
  in.seekg(0, std::ios::beg);
  size = static_cast<std::size_t>(end);
  return in;
}

void read_into(std::ifstream& in, char* data, std::size_t size, const std::filesystem::path& path) {
  if (size > 0 && !in.read(data, static_cast<std::streamsize>(size)))
    throw InputError(path.string() + ": read failed after " + std::to_string(in.gcount()) +
                     " bytes");
}

}  // namespace

std::string read_file(const std::filesystem::path& path) {
  std::size_t size = 0;
  std::ifstream in = open_for_reading(path, size);
  std::string data(size, '\0');
  read_into(in, data.data(), size, path);
  return data;
}

huge_vector<char> read_file_bytes(const std::filesystem::path& path) {
  std::size_t size = 0;
  std::ifstream in = open_for_reading(path, size);
  huge_vector<char> data;
  try {
    data.resize(size);
  } catch (const std::bad_alloc&) {
    throw_out_of_memory(size);
  }
  read_into(in, data.data(), size, path);
  return data;
}

std::filesystem::path temp_path_beside(const std::filesystem::path& path) {
  static std::atomic<unsigned> counter{0};
  const std::string suffix = ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  std::string name = path.filename().string();
  if (name.size() + suffix.size() > kMaxFileName) name.resize(kMaxFileName - suffix.size());
  return path.parent_path() / (name + suffix);
}

AtomicFile::AtomicFile(std::filesystem::path path) : path_(std::move(path)) {
  // The folders of a new output are created (check_outputs has checked the one above them).
  std::error_code ec;
  const std::filesystem::path dir = path_.parent_path();
  if (!dir.empty() && !std::filesystem::exists(dir, ec) &&
      !std::filesystem::create_directories(dir, ec) && ec)
    throw InputError(path_.string() + ": cannot create the folder " + dir.string() + " (" +
                     ec.message() + ")");
  // O_EXCL: never write into a file that is there already (a temporary file left by a crashed
  // process with the same pid); take the next name instead.
  for (int attempt = 0; attempt < 100; ++attempt) {
    tmp_ = temp_path_beside(path_);
    fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd_ >= 0 || errno != EEXIST) break;
  }
  if (fd_ < 0)
    throw InputError(path_.string() + ": cannot open for writing (" + std::strerror(errno) + ")");
}

AtomicFile::~AtomicFile() {
  discard();
}

void AtomicFile::discard() noexcept {
  if (fd_ < 0) return;
  ::close(fd_);
  fd_ = -1;
  std::error_code ec;
  std::filesystem::remove(tmp_, ec);
}

void AtomicFile::write(std::string_view bytes) {
  if (fd_ < 0) throw InputError(path_.string() + ": write after the file was closed");
  const char* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    // Linux writes at most 0x7ffff000 bytes per call.
    const ssize_t n = ::write(fd_, p, std::min<std::size_t>(left, std::size_t{1} << 30));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = n < 0 ? std::strerror(errno) : "no progress";
      discard();
      throw InputError(path_.string() + ": write failed after " + std::to_string(written_) +
                       " bytes (" + why + ")");
    }
    p += n;
    left -= static_cast<std::size_t>(n);
    written_ += static_cast<std::uint64_t>(n);
  }
}

void AtomicFile::commit() {
  if (fd_ < 0) throw InputError(path_.string() + ": commit after the file was closed");
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) {
    const std::string why = std::strerror(errno);
    std::error_code ec;
    std::filesystem::remove(tmp_, ec);
    throw InputError(path_.string() + ": write failed (" + why + ")");
  }
  std::error_code ec;
  std::filesystem::rename(tmp_, path_, ec);
  if (ec) {
    std::error_code ec2;
    std::filesystem::remove(tmp_, ec2);
    throw InputError(path_.string() + ": cannot rename the temporary file into place (" +
                     ec.message() + ")");
  }
}

void write_file_atomic(const std::filesystem::path& path, std::string_view contents) {
  AtomicFile f(path);
  f.write(contents);
  f.commit();
}

namespace {

namespace fs = std::filesystem;

/// The folders that reading `in` reads files from: for a folder (a COLMAP model) the folder and
/// sparse/0, 0 and sparse in it, where the model may sit; for a file of a COLMAP model its folder
/// (the reader reads the other two files beside it); else none.
std::vector<fs::path> folders_read(const fs::path& in) {
  std::error_code ec;
  if (fs::is_directory(in, ec)) return {in, in / "sparse" / "0", in / "0", in / "sparse"};
  const std::string stem = in.stem().string(), ext = in.extension().string();
  if ((ext != ".bin" && ext != ".txt") ||
      (stem != "cameras" && stem != "images" && stem != "points3D"))
    return {};
  // Only when the three files are there (an images.txt alone may be any text file).
  const fs::path dir = in.parent_path().empty() ? fs::path(".") : in.parent_path();
  for (const char* f : {"cameras", "images", "points3D"})
    if (!fs::is_regular_file(dir / (f + ext), ec)) return {};
  return {dir};
}

/// The checks of one output file but the input ones: not a folder, a name that fits, and (when
/// `folder_must_exist`) a folder that exists and is writable.
void check_output_file(const fs::path& out, bool folder_must_exist) {
  std::error_code ec;
  if (fs::is_directory(out, ec))
    throw ParameterError(out.string() + ": is a folder, expected a file to write");
  if (out.filename().string().size() > kMaxFileName)
    throw ParameterError(out.string() + ": the file name is longer than " +
                         std::to_string(kMaxFileName) + " bytes");
  if (!folder_must_exist) return;
  fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
  // A missing folder is created by the writer (AtomicFile), as process creates --out: what must
  // exist is the nearest folder above it, and be writable.
  while (!fs::exists(parent, ec) && parent.has_relative_path() && parent != parent.parent_path())
    parent = parent.parent_path().empty() ? fs::path(".") : parent.parent_path();
  if (!fs::exists(parent, ec))
    throw ParameterError(out.string() + ": the folder " + parent.string() + " does not exist");
  if (!fs::is_directory(parent, ec))
    throw ParameterError(out.string() + ": " + parent.string() + " is not a folder");
  if (::access(parent.c_str(), W_OK | X_OK) != 0)
    throw ParameterError(out.string() + ": cannot write in the folder " + parent.string() + " (" +
                         std::strerror(errno) + ")");
}

}  // namespace

void ensure_not_input(const fs::path& out, std::span<const fs::path> inputs) {
  std::error_code ec;
  if (!fs::exists(out, ec)) return;
  for (const auto& in : inputs) {
    if (in.empty()) continue;
    if (fs::equivalent(out, in, ec) && !ec)
      throw ParameterError("refusing to overwrite the input file " + in.string() + " (output " +
                           out.string() + ")");
    // A folder read as an input (a COLMAP model): every file in it is an input.
    const fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    for (const fs::path& dir : folders_read(in))
      if (fs::equivalent(parent, dir, ec) && !ec && !fs::is_directory(out, ec))
        throw ParameterError("refusing to overwrite the input file " + out.string() +
                             " (the input " + in.string() + " is read from its folder)");
  }
}

void check_outputs(std::span<const fs::path> outputs, std::span<const fs::path> inputs) {
  std::vector<fs::path> seen;
  for (const fs::path& out : outputs) {
    if (out.empty()) continue;
    ensure_not_input(out, inputs);
    check_output_file(out, true);
    std::error_code ec;
    const fs::path norm = fs::weakly_canonical(fs::absolute(out, ec), ec);
    for (std::size_t i = 0; i < seen.size(); ++i)
      if (seen[i] == norm) throw ParameterError(out.string() + ": two outputs name the same file");
    seen.push_back(norm);
  }
}

void check_output_folder(const fs::path& dir, std::span<const std::string> names,
                         std::span<const fs::path> inputs) {
  if (dir.empty()) throw ParameterError("an empty output folder name");
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw ParameterError(dir.string() + ": is a file, expected a folder for the outputs");
  // The folder, or the nearest folder above it that exists (where it will be created).
  fs::path there = fs::absolute(dir, ec).lexically_normal();
  while (!fs::exists(there, ec) && there.has_relative_path()) there = there.parent_path();
  if (!fs::is_directory(there, ec))
    throw ParameterError(dir.string() + ": " + there.string() +
                         " is a file, expected a folder for the outputs");
  if (::access(there.c_str(), W_OK | X_OK) != 0) {
    const std::string why = std::strerror(errno);
    const bool exists = fs::equivalent(there, fs::absolute(dir, ec), ec) && !ec;
    throw ParameterError(dir.string() + ": cannot " + (exists ? "write in" : "create") +
                         " the folder (" + why + (exists ? "" : " in " + there.string()) + ")");
  }
  for (const std::string& name : names) {
    if (!name.empty() && name.back() == '*') {
      // A family of files ("stage_*"): no input in the folder may have that prefix.
      const std::string prefix = name.substr(0, name.size() - 1);
      for (const fs::path& in : inputs) {
        const fs::path parent = in.parent_path().empty() ? fs::path(".") : in.parent_path();
        if (in.filename().string().rfind(prefix, 0) == 0 && fs::equivalent(parent, dir, ec) && !ec)
          throw ParameterError("refusing to overwrite the input file " + in.string() +
                               " (the outputs " + (dir / name).string() + ")");
      }
      continue;
    }
    const fs::path out = dir / name;
    ensure_not_input(out, inputs);
    check_output_file(out, false);
  }
}

}  // namespace slampost::io
