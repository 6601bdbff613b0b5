#pragma once
// The CLI under a time guard, for the hostile-input tests: exit code, merged output, seconds.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "test_util.hpp"

namespace slampost::test {

struct CliResult {
  int code = -1;
  std::string text;    ///< stdout and stderr
  double seconds = 0;  ///< CPU seconds of the command (all its processes and threads)
};

/// The CLI with a 30 s guard: a command that blocks or explodes fails the test instead of CI.
inline CliResult cli(const std::string& args) {
  const std::string cmd = "timeout 30 " + std::string(SLAMPOST_CLI) + " " + args + " 2>&1";
  CliResult r;
  const double t0 = child_cpu_seconds();
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf;
  std::size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.text.append(buf.data(), n);
  const int st = pclose(p);
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.seconds = child_cpu_seconds() - t0;
  return r;
}

inline bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

inline std::size_t files_in(const std::filesystem::path& dir) {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++n;
  return n;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

inline void spit(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary) << bytes;
}

}  // namespace slampost::test
