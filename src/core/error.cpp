#include "slampost/core/error.hpp"

#include <cstdio>
#include <string>

namespace slampost {

namespace {

std::string out_of_memory_message(std::size_t bytes, const std::string& context) {
  std::string m = "out of memory";
  if (!context.empty()) {
    m += " while ";
    m += context;
  }
  if (bytes > 0) {
    char b[96];
    std::snprintf(b, sizeof b, ": could not allocate ~%.3g GB (%zu bytes) in one block",
                  static_cast<double>(bytes) / 1e9, bytes);
    m += b;
  }
  return m;
}

}  // namespace

OutOfMemory::OutOfMemory(std::size_t bytes, std::string context)
    : Error(out_of_memory_message(bytes, context)), bytes_(bytes), context_(std::move(context)) {}

void throw_input_error(const SourceLocation& where, std::string_view what) {
  std::string msg(where.source.empty() ? std::string_view("<input>") : where.source);
  if (where.line > 0) {
    msg += ":" + std::to_string(where.line);
  } else if (where.offset != UINT64_MAX) {
    msg += ": byte " + std::to_string(where.offset);
  }
  msg += ": ";
  msg += what;
  throw InputError(msg);
}

}  // namespace slampost
