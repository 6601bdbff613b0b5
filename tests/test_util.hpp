#pragma once
#include <gtest/gtest.h>

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <random>
#include <string>
#include <system_error>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/sim/shapes.hpp"

/// SLAMPOST_TEST_ASAN: this build runs under AddressSanitizer (gcc defines __SANITIZE_ADDRESS__;
/// clang 14 only answers __has_feature(address_sanitizer)).
#if defined(__SANITIZE_ADDRESS__)
#define SLAMPOST_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SLAMPOST_TEST_ASAN 1
#endif
#endif

namespace slampost::test {

/// One camera at (-10, 0, 0) looking along +x: camera x (right) = world -y, camera y (down) =
/// world -z, camera z (forward) = world +x.
inline Trajectory looking_along_x() {
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d(0, -1, 0);
  R.col(1) = Eigen::Vector3d(0, 0, -1);
  R.col(2) = Eigen::Vector3d(1, 0, 0);
  Trajectory t;
  t.push_back(0.0, Eigen::Vector3d(-10, 0, 0), Eigen::Quaterniond(R));
  return t;
}

/// A room corner (sim::Shape::Planes: three orthogonal unit walls) of `points` points with
/// Gaussian noise along the normal and a fraction of uniform outliers.
inline PointCloud noisy_planes(std::size_t points, double noise, double outlier_fraction,
                               std::uint64_t seed) {
  sim::ShapeParams p;
  p.shape = sim::Shape::Planes;
  p.points = points;
  p.noise = noise;
  p.outlier_fraction = outlier_fraction;
  p.seed = seed;
  return sim::sample_shape(p);
}

/// The message of the slampost Error that f() throws; "" when it throws none.
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

/// The CPU seconds this process has used, all its threads together: what a call costs, whatever
/// else the machine runs meanwhile (a wall-clock bound fails on a loaded CI machine).
inline double cpu_seconds() {
  return static_cast<double>(std::clock()) / CLOCKS_PER_SEC;
}

/// The CPU seconds of this process's children that have ended (and of theirs): what a command
/// run with popen() or std::system() cost, once it has been waited for.
inline double child_cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_CHILDREN, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

/// A bound on a call's CPU seconds that tells a linear pass from a quadratic one (seconds against
/// minutes): four times more under the sanitizers, which run the same code several times slower.
inline double time_bound(double release_seconds) {
#ifdef SLAMPOST_TEST_ASAN
  return 4 * release_seconds;
#else
  return release_seconds;
#endif
}

/// The shared real data: $SLAMPOST_DATA, else ../shared/data beside the checkout.
inline std::filesystem::path data_dir() {
  if (const char* e = std::getenv("SLAMPOST_DATA"); e && *e) return e;
  return std::filesystem::path(SLAMPOST_SOURCE_DIR) / ".." / "shared" / "data";
}

/// Skips the test visibly when a shared data file is missing.
#define SLAMPOST_REQUIRE_DATA(rel)                                                         \
  const std::filesystem::path data_path_##__LINE__ = ::slampost::test::data_dir() / (rel); \
  if (!std::filesystem::exists(data_path_##__LINE__))                                      \
  GTEST_SKIP() << "shared data file " << data_path_##__LINE__                              \
               << " not found (set SLAMPOST_DATA or place shared/data beside the checkout)"

#ifdef SLAMPOST_CLI
/// Runs the slampost CLI with `args`; *out gets its stdout and stderr together. Returns the
/// exit code (-1 when it did not exit normally).
inline int run_cli_merged(const std::string& args, std::string* out) {
  const std::string cmd = std::string(SLAMPOST_CLI) + " " + args + " 2>&1";
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return -1;
  char buf[4096];
  std::size_t n;
  out->clear();
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) out->append(buf, n);
  const int st = pclose(f);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}
#endif

inline std::filesystem::path data_file(const std::string& rel) {
  return data_dir() / rel;
}

/// The temporary directories this test process made: removed when it exits, unless
/// SLAMPOST_KEEP_TEST_DIRS is set (to look at a failed test's files).
struct TempDirs {
  std::vector<std::filesystem::path> dirs;
  ~TempDirs() {
    if (std::getenv("SLAMPOST_KEEP_TEST_DIRS")) return;
    std::error_code ec;
    for (const auto& d : dirs) std::filesystem::remove_all(d, ec);
  }
};

/// A fresh temporary directory per test.
inline std::filesystem::path temp_dir() {
  static TempDirs made;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  auto d = std::filesystem::temp_directory_path() /
           ("slampost_test_" + std::string(info->test_suite_name()) + "_" + info->name() + "_" +
            std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  made.dirs.push_back(d);
  return d;
}

inline PointCloud random_cloud(std::size_t n, std::uint64_t seed, float scale = 1.0f) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<float> u(0.0f, scale);
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) c.positions.emplace_back(u(g), u(g), u(g));
  return c;
}

}  // namespace slampost::test
