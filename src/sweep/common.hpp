#pragma once
// Internal to src/sweep: number texts, FNV-1a hashing and timing shared by the sweep's
// configuration, runner, log and report.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

#include "slampost/search/spacing.hpp"

namespace slampost::pipeline::detail {

using Clock = std::chrono::steady_clock;
inline double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// "%.10g": the text of a number in labels, fingerprints and CSV headers.
inline std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}
inline std::string len_text(const search::Length& l) {
  return num(l.value) + (l.relative ? "x" : "");
}

constexpr std::uint64_t kFnvBasis = 1469598103934665603ull, kFnvPrime = 1099511628211ull;
inline std::uint64_t fnv(std::uint64_t h, const void* data, std::size_t n) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * kFnvPrime;
  return h;
}
inline std::string hex64(std::uint64_t h) {
  char b[32];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

}  // namespace slampost::pipeline::detail
