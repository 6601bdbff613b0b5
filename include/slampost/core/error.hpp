#pragma once
/// @file error.hpp
/// Error types. The library never prints: every failure is reported by throwing one of these,
/// with a message that names the file, the line or byte offset, and what was expected.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

namespace slampost {

/// Base class of every error slampost throws.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Bad input data (a file that does not parse, inconsistent counts, ...).
class InputError : public Error {
 public:
  using Error::Error;
};

/// A parameter outside its allowed range (k <= 0, negative radius, NaN, ...).
class ParameterError : public Error {
 public:
  using Error::Error;
};

/// An allocation failed. what(): "out of memory while <context>: could not allocate ~N GB
/// (<bytes> bytes) in one block"; the context and the size are each left out when unknown
/// (bytes 0). Thrown by the large-buffer allocators (memory.hpp) and given its context by the
/// stage runner (pipeline::run_stage).
class OutOfMemory : public Error {
 public:
  OutOfMemory(std::size_t bytes, std::string context);
  std::size_t bytes() const { return bytes_; }
  const std::string& context() const { return context_; }

 private:
  std::size_t bytes_;
  std::string context_;
};

/// Where in an input a problem was found. `line` is 1-based (0 = unknown); `offset` is a byte
/// offset from the start of the file (npos = unknown).
struct SourceLocation {
  std::string_view source;
  std::uint64_t line = 0;
  std::uint64_t offset = UINT64_MAX;
};

/// Throws InputError("<source>:<line>: <what>") or "<source>: byte <offset>: <what>".
[[noreturn]] void throw_input_error(const SourceLocation& where, std::string_view what);

}  // namespace slampost
