// Statistical and radius outlier removal on 1,000,000-point clouds: slampost (1 and 2 threads)
// vs PCL StatisticalOutlierRemoval / RadiusOutlierRemoval vs Open3D, same data, same run.
//
// Data sets (deterministic, slampost::sim::sample_shape):
//   cube   : 1,000,000 points uniform in the unit cube (seed 42).
//   planes : a sparse-map-like room corner: Shape::Planes (three orthogonal unit walls/floor),
//            952,381 surface points with Gaussian noise 0.002 along the normal, plus 5 %
//            (47,619) uniform outliers in the box grown by 20 % -> 1,000,000 points (seed 7).
// Parameters: SOR k = 50, h = 1.0 on both. ROR b = 5 with r = 0.015 (cube, the parameters of
// docs/STUDY.md, section 3) and r = 0.01 (planes: about 100 neighbours on a wall, about 0.07
// around an outlier).
//
// Every filter call includes its own kd-tree build. Conversions into PCL/Open3D clouds are
// outside the timed region. One iteration each (PCL's SOR on 1M points takes ~15 s).
// Reference parameter mapping (docs/STUDY.md, sections 2-3):
//   PCL    SOR setMeanK(k), setStddevMulThresh(h);  ROR setRadiusSearch(r),
//   setMinNeighborsInRadius(b) Open3D RemoveStatisticalOutliers(k + 1, h) (its k counts the point
//   itself);
//          RemoveRadiusOutliers(b, r) (its count includes the point, kept iff count > b).
// After the benchmarks a table of kept counts, set comparisons against PCL and time ratios is
// printed to stdout, then the peak RSS of the process.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/sim/shapes.hpp"

#ifdef SLAMPOST_HAVE_PCL
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#endif

namespace {

using slampost::PointCloud;
using slampost::bench::Clock;
using slampost::bench::since;

enum class Filter { Statistical, Radius };

struct Case {
  std::string name;  // e.g. "sor/cube"
  std::string data;  // "cube" or "planes"
  Filter filter;
  int k = 50;
  double h = 1.0;
  double r = 0.0;
  int b = 0;
};

struct Run {
  double seconds = 0.0;
  std::vector<std::uint32_t> kept;  // ascending input indices
};

// results[case][impl]
std::map<std::string, std::map<std::string, Run>> g_results;

const PointCloud& dataset(const std::string& name) {
  static std::map<std::string, PointCloud> cache;
  auto it = cache.find(name);
  if (it != cache.end()) return it->second;
  slampost::sim::ShapeParams p;
  if (name == "cube") {
    p.shape = slampost::sim::Shape::Cube;
    p.points = 1000000;
    p.seed = 42;
  } else {
    p.shape = slampost::sim::Shape::Planes;
    p.points = 952381;
    p.noise = 0.002;
    p.outlier_fraction = 0.05;
    p.seed = 7;
  }
  p.size = 1.0;
  return cache.emplace(name, slampost::sim::sample_shape(p)).first->second;
}

void record(benchmark::State& state, const Case& c, const std::string& impl, double seconds,
            std::vector<std::uint32_t> kept) {
  std::sort(kept.begin(), kept.end());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(dataset(c.data).size()));
  state.counters["kept"] = static_cast<double>(kept.size());
  state.counters["removed"] = static_cast<double>(dataset(c.data).size() - kept.size());
  g_results[c.name][impl] = Run{seconds, std::move(kept)};
}

void bench_slampost(benchmark::State& state, const Case& c, int threads) {
  const PointCloud& cloud = dataset(c.data);
  std::vector<std::uint32_t> kept;
  double secs = 1e300;  // the best of the iterations
  for (auto _ : state) {
    const auto t0 = Clock::now();
    if (c.filter == Filter::Statistical) {
      slampost::filters::StatisticalParams p;
      p.k = c.k;
      p.std_mul = c.h;
      p.parallel = slampost::Parallel{threads};
      auto r = slampost::filters::statistical_outlier_removal(cloud, p);
      secs = std::min(secs, since(t0));
      kept = std::move(r.kept);
    } else {
      slampost::filters::RadiusParams p;
      p.radius = c.r;
      p.min_neighbors = c.b;
      p.parallel = slampost::Parallel{threads};
      auto r = slampost::filters::radius_outlier_removal(cloud, p);
      secs = std::min(secs, since(t0));
      kept = std::move(r.kept);
    }
    benchmark::DoNotOptimize(kept.data());
  }
  record(state, c, "slampost_t" + std::to_string(threads), secs, std::move(kept));
}

#ifdef SLAMPOST_HAVE_PCL
void bench_pcl(benchmark::State& state, const Case& c) {
  const PointCloud& cloud = dataset(c.data);
  const auto pc = slampost::bench::to_pcl(cloud);
  pcl::Indices out;
  double secs = 1e300;  // the best of the iterations
  for (auto _ : state) {
    const auto t0 = Clock::now();
    if (c.filter == Filter::Statistical) {
      pcl::StatisticalOutlierRemoval<pcl::PointXYZ> f;
      f.setInputCloud(pc);
      f.setMeanK(c.k);
      f.setStddevMulThresh(c.h);
      f.filter(out);
    } else {
      pcl::RadiusOutlierRemoval<pcl::PointXYZ> f;
      f.setInputCloud(pc);
      f.setRadiusSearch(c.r);
      f.setMinNeighborsInRadius(c.b);
      f.filter(out);
    }
    secs = std::min(secs, since(t0));
    benchmark::DoNotOptimize(out.data());
  }
  std::vector<std::uint32_t> kept(out.begin(), out.end());
  record(state, c, "pcl", secs, std::move(kept));
}
#endif

#ifdef SLAMPOST_HAVE_OPEN3D
void bench_open3d(benchmark::State& state, const Case& c) {
  const PointCloud& cloud = dataset(c.data);
  const open3d::geometry::PointCloud pc = slampost::bench::to_o3d(cloud);
  std::vector<std::size_t> out;
  double secs = 1e300;  // the best of the iterations
  for (auto _ : state) {
    const auto t0 = Clock::now();
    if (c.filter == Filter::Statistical) {
      auto res = pc.RemoveStatisticalOutliers(static_cast<std::size_t>(c.k) + 1, c.h);
      out = std::move(std::get<1>(res));
    } else {
      auto res = pc.RemoveRadiusOutliers(static_cast<std::size_t>(c.b), c.r);
      out = std::move(std::get<1>(res));
    }
    secs = std::min(secs, since(t0));
    benchmark::DoNotOptimize(out.data());
  }
  std::vector<std::uint32_t> kept(out.begin(), out.end());
  record(state, c, "open3d", secs, std::move(kept));
}
#endif

std::vector<Case> cases() {
  return {
      {"sor/cube", "cube", Filter::Statistical, 50, 1.0, 0.0, 0},
      {"sor/planes", "planes", Filter::Statistical, 50, 1.0, 0.0, 0},
      {"ror/cube", "cube", Filter::Radius, 0, 0.0, 0.015, 5},
      {"ror/planes", "planes", Filter::Radius, 0, 0.0, 0.01, 5},
  };
}

void register_all() {
  for (const Case& c : cases()) {
    auto cfg = [](benchmark::internal::Benchmark* b) {
      // Iterations per case: SLAMPOST_BENCH_REPEAT (default 1). The tables report the best
      // (shortest) iteration of slampost and of each reference alike; the first is cold.
      b->Iterations(slampost::bench::bench_repeat(1))->UseRealTime()->Unit(benchmark::kMillisecond);
    };
    for (int t : {1, 2})
      cfg(benchmark::RegisterBenchmark((c.name + "/slampost/threads:" + std::to_string(t)).c_str(),
                                       [c, t](benchmark::State& s) { bench_slampost(s, c, t); }));
#ifdef SLAMPOST_HAVE_PCL
    cfg(benchmark::RegisterBenchmark((c.name + "/pcl").c_str(),
                                     [c](benchmark::State& s) { bench_pcl(s, c); }));
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
    cfg(benchmark::RegisterBenchmark((c.name + "/open3d").c_str(),
                                     [c](benchmark::State& s) { bench_open3d(s, c); }));
#endif
  }
}

/// Points kept by exactly one of a and b (both ascending).
std::size_t symmetric_difference(const std::vector<std::uint32_t>& a,
                                 const std::vector<std::uint32_t>& b) {
  std::size_t i = 0, j = 0, d = 0;
  while (i < a.size() && j < b.size()) {
    if (a[i] == b[j]) {
      ++i;
      ++j;
    } else if (a[i] < b[j]) {
      ++i;
      ++d;
    } else {
      ++j;
      ++d;
    }
  }
  return d + (a.size() - i) + (b.size() - j);
}

const Run* find(const std::map<std::string, Run>& m, const std::string& impl) {
  auto it = m.find(impl);
  return it == m.end() ? nullptr : &it->second;
}

void report() {
  std::printf("\n== kept points (symmetric difference of the kept sets vs PCL in brackets) ==\n");
  std::printf("%-12s %12s %12s %12s %12s %12s\n", "case", "n", "slampost_t1", "slampost_t2", "pcl",
              "open3d");
  for (const Case& c : cases()) {
    auto it = g_results.find(c.name);
    if (it == g_results.end()) continue;
    const auto& m = it->second;
    const Run* pcl = find(m, "pcl");
    std::printf("%-12s %12zu", c.name.c_str(), dataset(c.data).size());
    for (const char* impl : {"slampost_t1", "slampost_t2", "pcl", "open3d"}) {
      const Run* r = find(m, impl);
      if (!r) {
        std::printf(" %12s", "-");
        continue;
      }
      std::string s = std::to_string(r->kept.size());
      if (pcl && r != pcl)
        s += " [" + std::to_string(symmetric_difference(r->kept, pcl->kept)) + "]";
      std::printf(" %12s", s.c_str());
    }
    std::printf("\n");
    // Checks (outside every timed region).
    const Run* s1 = find(m, "slampost_t1");
    const Run* s2 = find(m, "slampost_t2");
    if (s1 && s2 && s1->kept != s2->kept)
      std::fprintf(stderr,
                   "MISMATCH %s: slampost kept sets differ between 1 and 2 threads (%zu vs %zu)\n",
                   c.name.c_str(), s1->kept.size(), s2->kept.size());
    for (const Run* s : {s1, s2}) {
      if (!s || !pcl) continue;
      if (s->kept.size() != pcl->kept.size())
        std::fprintf(stderr, "MISMATCH %s: slampost kept %zu points, PCL kept %zu\n",
                     c.name.c_str(), s->kept.size(), pcl->kept.size());
      else if (s->kept != pcl->kept)
        std::fprintf(stderr, "MISMATCH %s: same kept count (%zu) as PCL but %zu points differ\n",
                     c.name.c_str(), s->kept.size(), symmetric_difference(s->kept, pcl->kept));
      break;  // t2 == t1 is checked above
    }
  }

  std::printf("\n== wall time, seconds, and ratios (reference time / slampost time) ==\n");
  std::printf("%-12s %9s %9s %9s %9s %10s %10s %10s %10s\n", "case", "slp_t1", "slp_t2", "pcl",
              "open3d", "pcl/t1", "pcl/t2", "o3d/t1", "o3d/t2");
  for (const Case& c : cases()) {
    auto it = g_results.find(c.name);
    if (it == g_results.end()) continue;
    const auto& m = it->second;
    const Run* s1 = find(m, "slampost_t1");
    const Run* s2 = find(m, "slampost_t2");
    const Run* pcl = find(m, "pcl");
    const Run* o3d = find(m, "open3d");
    auto secs = [](const Run* r) {
      return r ? std::to_string(r->seconds).substr(0, 7) : std::string("-");
    };
    auto ratio = [](const Run* a, const Run* b) {
      if (!a || !b || b->seconds <= 0) return std::string("-");
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.2fx", a->seconds / b->seconds);
      return std::string(buf);
    };
    std::printf("%-12s %9s %9s %9s %9s %10s %10s %10s %10s\n", c.name.c_str(), secs(s1).c_str(),
                secs(s2).c_str(), secs(pcl).c_str(), secs(o3d).c_str(), ratio(pcl, s1).c_str(),
                ratio(pcl, s2).c_str(), ratio(o3d, s1).c_str(), ratio(o3d, s2).c_str());
  }

  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  std::printf("\npeak RSS: %.1f MiB (ru_maxrss, whole process)\n",
              static_cast<double>(ru.ru_maxrss) / 1024.0);
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  std::fprintf(stderr, "references:%s%s\n",
#ifdef SLAMPOST_HAVE_PCL
               " PCL",
#else
               " (no PCL)",
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
               " Open3D"
#else
               " (no Open3D)"
#endif
  );
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  report();
  return 0;
}
