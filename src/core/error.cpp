#include "slampost/core/error.hpp"

#include <string>

namespace slampost {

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
