#pragma once
/// @file file.hpp
/// Whole-file reading and atomic writing.
#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

#include "slampost/core/memory.hpp"

namespace slampost::io {

/// The longest file name (one path component) that Linux file systems take, in bytes.
inline constexpr std::size_t kMaxFileName = 255;

/// Reads a whole regular file; throws InputError naming the path when it cannot be read, or is
/// a folder, a FIFO, a socket or a device (which could block or never end).
std::string read_file(const std::filesystem::path& path);

/// read_file into a buffer for large inputs: not zero-filled first, and backed by huge pages
/// (memory.hpp), so that a cloud of hundreds of MB costs few page faults. Same checks and errors.
huge_vector<char> read_file_bytes(const std::filesystem::path& path);

/// A new temporary file name in path's folder: path's name (shortened when needed, so that the
/// result fits kMaxFileName) with ".tmp.<pid>.<counter>".
std::filesystem::path temp_path_beside(const std::filesystem::path& path);

/// A file written in pieces and put in place atomically: the bytes go to a temporary file beside
/// `path` (temp_path_beside) with plain write(2) calls, no user-space copy, and commit() renames
/// it over `path`, so readers never see a partial file. Destroyed without commit(), or when a
/// write fails, the temporary file is removed and `path` is untouched. Throws InputError naming
/// `path` on failure.
class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  void write(std::string_view bytes);
  /// Closes the file and renames it into place; later writes are errors.
  void commit();
  /// Bytes written so far.
  std::uint64_t size() const { return written_; }

 private:
  void discard() noexcept;
  std::filesystem::path path_, tmp_;
  int fd_ = -1;
  std::uint64_t written_ = 0;
};

/// Writes `contents` to a temporary file beside `path` and renames it over `path`, so readers
/// never see a partial file. Throws InputError on failure (the temporary file is removed).
void write_file_atomic(const std::filesystem::path& path, std::string_view contents);

/// The one guard of every path a command writes, called before any work: no output is an
/// input (the same file, or a file in a folder that an input is read from: a COLMAP model's
/// folder, which its model files stand for too) or the same file as another output, a folder or
/// a name over kMaxFileName bytes, and each one's folder exists and is writable. Empty paths are
/// skipped. Throws ParameterError naming the output.
void check_outputs(std::span<const std::filesystem::path> outputs,
                   std::span<const std::filesystem::path> inputs);

/// The same for a command that writes into a folder `dir` (created when missing): it is not a
/// file, and it or the folder it is created in is writable; `names` are the files written in it,
/// checked as check_outputs does; a name ending in '*' stands for every file with that prefix.
void check_output_folder(const std::filesystem::path& dir, std::span<const std::string> names,
                         std::span<const std::filesystem::path> inputs);

/// Throws ParameterError when `out` exists and is one of `inputs` or lies in a folder read as
/// one (slampost never overwrites an input); the writers call it again before they write.
void ensure_not_input(const std::filesystem::path& out,
                      std::span<const std::filesystem::path> inputs);

}  // namespace slampost::io
