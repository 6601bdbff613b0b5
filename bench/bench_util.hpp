#pragma once
// Helpers shared by the Google Benchmark executables: timing, the iteration count, clouds in the
// reference libraries' types, and main's run-then-report.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <memory>

#include "slampost/core/point_cloud.hpp"

#ifdef SLAMPOST_HAVE_PCL
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
#include <open3d/geometry/PointCloud.h>
#endif

namespace slampost::bench {

using Clock = std::chrono::steady_clock;

/// Seconds since t0.
inline double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// Iterations per case: SLAMPOST_BENCH_REPEAT, else `fallback`; 1 to 20.
inline int bench_repeat(int fallback) {
  const char* e = std::getenv("SLAMPOST_BENCH_REPEAT");
  return std::clamp(e ? std::atoi(e) : fallback, 1, 20);
}

#ifdef SLAMPOST_HAVE_PCL
/// The positions of c as a PCL cloud.
inline pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const PointCloud& c) {
  auto out = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  out->resize(c.size());
  for (std::size_t i = 0; i < c.size(); ++i) {
    const auto& p = c.positions[i];
    (*out)[i] = pcl::PointXYZ(p.x(), p.y(), p.z());
  }
  return out;
}
#endif

#ifdef SLAMPOST_HAVE_OPEN3D
/// The positions of c as an Open3D cloud (double positions).
inline open3d::geometry::PointCloud to_o3d(const PointCloud& c) {
  open3d::geometry::PointCloud out;
  out.points_.reserve(c.size());
  for (const auto& p : c.positions) out.points_.push_back(p.cast<double>());
  return out;
}
#endif

/// main's work: registers the benchmarks, runs those that the command line selects, then prints
/// the report. 1 (nothing run) for an argument Google Benchmark does not know.
inline int run_then_report(int argc, char** argv, void (*register_all)(), void (*report)()) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  report();
  return 0;
}

}  // namespace slampost::bench
