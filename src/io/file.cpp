#include "slampost/io/file.hpp"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <system_error>
#include <vector>

#include "slampost/core/error.hpp"

namespace slampost::io {

std::string read_file(const std::filesystem::path& path) {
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
  const auto size = in.tellg();
  if (size < 0) throw InputError(path.string() + ": cannot determine the file size");
  in.seekg(0, std::ios::beg);
  std::string data(static_cast<std::size_t>(size), '\0');
  if (size > 0 && !in.read(data.data(), size))
    throw InputError(path.string() + ": read failed after " + std::to_string(in.gcount()) +
                     " bytes");
  return data;
}

std::filesystem::path temp_path_beside(const std::filesystem::path& path) {
  static std::atomic<unsigned> counter{0};
  const std::string suffix = ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter++);
  std::string name = path.filename().string();
  if (name.size() + suffix.size() > kMaxFileName) name.resize(kMaxFileName - suffix.size());
  return path.parent_path() / (name + suffix);
}

void write_file_atomic(const std::filesystem::path& path, std::string_view contents) {
  const std::filesystem::path tmp = temp_path_beside(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      throw InputError(path.string() + ": cannot open for writing (" + std::strerror(errno) + ")");
    out.write(contents.data(), static_cast<std::streamsize>(contents.size()));
    out.flush();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw InputError(path.string() + ": write failed (" + std::strerror(errno) + ")");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ec2;
    std::filesystem::remove(tmp, ec2);
    throw InputError(path.string() + ": cannot rename the temporary file into place (" +
                     ec.message() + ")");
  }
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
