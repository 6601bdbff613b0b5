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

void ensure_not_input(const std::filesystem::path& out,
                      std::span<const std::filesystem::path> inputs) {
  std::error_code ec;
  if (!std::filesystem::exists(out, ec)) return;
  for (const auto& in : inputs) {
    if (std::filesystem::equivalent(out, in, ec) && !ec)
      throw ParameterError("refusing to overwrite the input file " + in.string() + " (output " +
                           out.string() + ")");
  }
}

void check_outputs(std::span<const std::filesystem::path> outputs,
                   std::span<const std::filesystem::path> inputs) {
  namespace fs = std::filesystem;
  std::vector<fs::path> seen;
  for (const fs::path& out : outputs) {
    if (out.empty()) continue;
    ensure_not_input(out, inputs);
    std::error_code ec;
    if (fs::is_directory(out, ec))
      throw ParameterError(out.string() + ": is a folder, expected a file to write");
    if (out.filename().string().size() > kMaxFileName)
      throw ParameterError(out.string() + ": the file name is longer than " +
                           std::to_string(kMaxFileName) + " bytes");
    const fs::path parent = out.parent_path().empty() ? fs::path(".") : out.parent_path();
    if (!fs::exists(parent, ec))
      throw ParameterError(out.string() + ": the folder " + parent.string() + " does not exist");
    if (!fs::is_directory(parent, ec))
      throw ParameterError(out.string() + ": " + parent.string() + " is not a folder");
    if (::access(parent.c_str(), W_OK | X_OK) != 0)
      throw ParameterError(out.string() + ": cannot write in the folder " + parent.string() + " (" +
                           std::strerror(errno) + ")");
    const fs::path norm = fs::weakly_canonical(fs::absolute(out, ec), ec);
    for (std::size_t i = 0; i < seen.size(); ++i)
      if (seen[i] == norm) throw ParameterError(out.string() + ": two outputs name the same file");
    seen.push_back(norm);
  }
}

}  // namespace slampost::io
