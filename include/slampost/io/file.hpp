#pragma once
/// @file file.hpp
/// Whole-file reading and atomic writing.
#include <filesystem>
#include <span>
#include <string>
#include <string_view>

namespace slampost::io {

/// Reads a whole file; throws InputError naming the path when it cannot be read.
std::string read_file(const std::filesystem::path& path);

/// Writes `contents` to a temporary file beside `path` and renames it over `path`, so readers
/// never see a partial file. Throws InputError on failure (the temporary file is removed).
void write_file_atomic(const std::filesystem::path& path, std::string_view contents);

/// Throws ParameterError when `out` names the same file as one of `inputs` (slampost never
/// overwrites an input).
void ensure_not_input(const std::filesystem::path& out,
                      std::span<const std::filesystem::path> inputs);

}  // namespace slampost::io
