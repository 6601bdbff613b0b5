// MLS smoothing and upsampling: slampost vs PCL MovingLeastSquares (1 and 2 threads each), same
// data, same run, every method.
//
// Data sets:
//   sphere  : 100,000 points on the unit sphere with Gaussian noise 0.002 along the normal
//             (slampost::sim::sample_shape, seed 3).
//   office1 : ../shared/data/scans/office1.pcd (254,456 finite points), when present.
// Parameters, in multiples of the median nearest-neighbour spacing sp (docs/STUDY.md, section 4):
//   R = 3 sp, order 2, SIMPLE projection, normals off;
//   SAMPLE_LOCAL_PLANE a = 1.5 sp, s = 0.5 sp; RANDOM_UNIFORM_DENSITY density 100;
//   VOXEL_GRID_DILATION voxel 0.5 sp, 1 iteration.
// slampost runs with pcl_compatible() guard rails off, so both compute the same thing.
// Every call includes its own neighbour structure (PCL builds its kd-tree in process()).
// Conversions into PCL clouds are outside the timed region. Memory: the growth of the process's
// peak RSS during the call (VmHWM, reset through /proc/self/clear_refs before each call).
// After the benchmarks a table of output counts, RMS distance to the true sphere, times,
// ratios and memory is printed.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/io/cloud_io.hpp"
#include "slampost/search/spacing.hpp"
#include "slampost/sim/shapes.hpp"
#include "slampost/upsample/mls.hpp"

#ifdef SLAMPOST_HAVE_PCL
#include <pcl/search/kdtree.h>
#include <pcl/surface/mls.h>
#endif

namespace {

using slampost::PointCloud;
using slampost::upsample::Method;

struct Data {
  PointCloud cloud;
  double spacing = 0.0;
  bool sphere = false;
};

const Data* dataset(const std::string& name) {
  static std::map<std::string, Data> cache;
  if (auto it = cache.find(name); it != cache.end()) return &it->second;
  Data d;
  if (name == "sphere") {
    slampost::sim::ShapeParams p;
    p.shape = slampost::sim::Shape::Sphere;
    p.points = 100000;
    p.noise = 0.002;
    p.seed = 3;
    d.cloud = slampost::sim::sample_shape(p);
    d.sphere = true;
  } else {
    const char* env = std::getenv("SLAMPOST_DATA");
    const std::filesystem::path dir =
        env && *env ? env : std::filesystem::path(SLAMPOST_SOURCE_DIR) / ".." / "shared" / "data";
    const auto f = dir / "scans" / "office1.pcd";
    if (!std::filesystem::exists(f)) return nullptr;
    d.cloud = slampost::io::read_cloud(f).cloud;
  }
  d.cloud.attributes.clear();
  d.spacing = slampost::search::compute_spacing(d.cloud).median;
  return &cache.emplace(name, std::move(d)).first->second;
}

struct Run {
  double seconds = 0.0;
  std::size_t points = 0;
  double rms_sphere = -1.0;
  double peak_mib = 0.0;
};
std::map<std::string, std::map<std::string, Run>> g_results;  // [case][impl]

double rss_field(const char* key) {
  std::ifstream f("/proc/self/status");
  std::string line;
  const std::string k = key;
  while (std::getline(f, line))
    if (line.rfind(k, 0) == 0) return std::stod(line.substr(k.size() + 1)) / 1024.0;  // kB -> MiB
  return 0.0;
}
void reset_peak() {
  std::ofstream("/proc/self/clear_refs") << "5";
}

const std::vector<std::string> kMethods = {"none", "sample-local-plane", "random-uniform-density",
                                           "voxel-grid-dilation"};

slampost::upsample::MlsParams params_for(const Data& d, const std::string& method, int threads) {
  slampost::upsample::MlsParams p;
  p.search_radius = 3.0 * d.spacing;
  p.order = 2;
  p.method = slampost::upsample::method_from_string(method);
  p.upsampling_radius = 1.5 * d.spacing;
  p.upsampling_step = 0.5 * d.spacing;
  p.point_density = 100;
  p.voxel_size = 0.5 * d.spacing;
  p.dilation_iterations = 1;
  p.seed = 1;
  p.parallel.threads = threads;
  return slampost::upsample::pcl_compatible(p);
}

/// RMS distance to the unit sphere; `xyz` maps an element of `pts` to its position.
template <class V, class F>
double rms_sphere(const V& pts, F&& xyz) {
  double s = 0;
  for (const auto& p : pts) {
    const double r = xyz(p).norm() - 1.0;
    s += r * r;
  }
  return pts.empty() ? 0.0 : std::sqrt(s / static_cast<double>(pts.size()));
}

/// The data set, or nullptr with the benchmark skipped (office1.pcd not found).
const Data* dataset_or_skip(benchmark::State& state, const std::string& data) {
  const Data* d = dataset(data);
  if (!d) state.SkipWithError("office1.pcd not found");
  return d;
}

void bench_slampost(benchmark::State& state, const std::string& data, const std::string& method,
                    int threads) {
  const Data* d = dataset_or_skip(state, data);
  if (!d) return;
  const auto p = params_for(*d, method, threads);
  Run run;
  for (auto _ : state) {
    reset_peak();
    const double base = rss_field("VmRSS:");
    const auto t0 = slampost::bench::Clock::now();
    auto r = slampost::upsample::mls(d->cloud, p);
    const double secs = slampost::bench::since(t0);
    state.SetIterationTime(secs);
    run.seconds = run.seconds > 0 ? std::min(run.seconds, secs) : secs;  // the best iteration
    run.peak_mib = std::max(run.peak_mib, rss_field("VmHWM:") - base);
    run.points = r.cloud.size();
    if (d->sphere)
      run.rms_sphere =
          rms_sphere(r.cloud.positions, [](const Eigen::Vector3f& q) { return q.cast<double>(); });
    benchmark::DoNotOptimize(r.cloud.positions.data());
  }
  state.counters["out"] = static_cast<double>(run.points);
  g_results[data + "/" + method]["slampost_t" + std::to_string(threads)] = run;
}

#ifdef SLAMPOST_HAVE_PCL
void bench_pcl(benchmark::State& state, const std::string& data, const std::string& method,
               int threads) {
  const Data* d = dataset_or_skip(state, data);
  if (!d) return;
  const auto p = params_for(*d, method, threads);
  const auto pc = slampost::bench::to_pcl(d->cloud);
  using MLS = pcl::MovingLeastSquares<pcl::PointXYZ, pcl::PointXYZ>;
  Run run;
  for (auto _ : state) {
    pcl::PointCloud<pcl::PointXYZ> out;
    reset_peak();
    const double base = rss_field("VmRSS:");
    const auto t0 = slampost::bench::Clock::now();
    MLS mls;
    mls.setInputCloud(pc);
    mls.setSearchMethod(std::make_shared<pcl::search::KdTree<pcl::PointXYZ>>());
    mls.setSearchRadius(p.search_radius);
    mls.setPolynomialOrder(p.order);
    mls.setComputeNormals(false);
    mls.setNumberOfThreads(static_cast<unsigned>(threads));
    switch (p.method) {
      case Method::None:
        mls.setUpsamplingMethod(MLS::NONE);
        break;
      case Method::SampleLocalPlane:
        mls.setUpsamplingMethod(MLS::SAMPLE_LOCAL_PLANE);
        mls.setUpsamplingRadius(p.upsampling_radius);
        mls.setUpsamplingStepSize(p.upsampling_step);
        break;
      case Method::RandomUniformDensity:
        mls.setUpsamplingMethod(MLS::RANDOM_UNIFORM_DENSITY);
        mls.setPointDensity(p.point_density);
        break;
      case Method::VoxelGridDilation:
        mls.setUpsamplingMethod(MLS::VOXEL_GRID_DILATION);
        mls.setDilationVoxelSize(static_cast<float>(p.voxel_size));
        mls.setDilationIterations(p.dilation_iterations);
        break;
    }
    mls.process(out);
    const double secs = slampost::bench::since(t0);
    state.SetIterationTime(secs);
    run.seconds = run.seconds > 0 ? std::min(run.seconds, secs) : secs;  // the best iteration
    run.peak_mib = std::max(run.peak_mib, rss_field("VmHWM:") - base);
    run.points = out.size();
    if (d->sphere)
      run.rms_sphere = rms_sphere(
          out.points, [](const pcl::PointXYZ& q) { return Eigen::Vector3d(q.x, q.y, q.z); });
    benchmark::DoNotOptimize(out.points.data());
  }
  state.counters["out"] = static_cast<double>(run.points);
  g_results[data + "/" + method]["pcl_t" + std::to_string(threads)] = run;
}
#endif

void register_all() {
  for (const std::string data : {"sphere", "office1"})
    for (const auto& m : kMethods)
      for (int t : {1, 2}) {
        auto cfg = [](benchmark::internal::Benchmark* b) {
          // Iterations per case: SLAMPOST_BENCH_REPEAT (default 1). The table reports the best
          // (shortest) iteration of slampost and of PCL alike; the first is cold.
          b->Iterations(slampost::bench::bench_repeat(1))
              ->UseManualTime()
              ->Unit(benchmark::kMillisecond);
        };
        cfg(benchmark::RegisterBenchmark(
            (data + "/" + m + "/slampost/threads:" + std::to_string(t)).c_str(),
            [data, m, t](benchmark::State& s) { bench_slampost(s, data, m, t); }));
#ifdef SLAMPOST_HAVE_PCL
        cfg(benchmark::RegisterBenchmark(
            (data + "/" + m + "/pcl/threads:" + std::to_string(t)).c_str(),
            [data, m, t](benchmark::State& s) { bench_pcl(s, data, m, t); }));
#endif
      }
}

void report() {
  std::printf(
      "\n== MLS: output points, seconds, ratio PCL/slampost at the same thread count, memory ==\n");
  std::printf("%-34s %9s %9s %8s %8s %8s %8s %7s %7s %9s %9s %10s %10s\n", "case", "out_slp",
              "out_pcl", "slp_t1", "slp_t2", "pcl_t1", "pcl_t2", "x_t1", "x_t2", "rms_slp",
              "rms_pcl", "MiB_slp_t2", "MiB_pcl_t2");
  for (const auto& [name, m] : g_results) {
    auto get = [&](const char* k) -> const Run* {
      auto it = m.find(k);
      return it == m.end() ? nullptr : &it->second;
    };
    const Run *s1 = get("slampost_t1"), *s2 = get("slampost_t2"), *p1 = get("pcl_t1"),
              *p2 = get("pcl_t2");
    auto num = [](const Run* r, double Run::*f, const char* fmt) {
      char b[32] = "-";
      if (r) std::snprintf(b, sizeof b, fmt, r->*f);
      return std::string(b);
    };
    auto ratio = [](const Run* a, const Run* b) {
      char buf[32] = "-";
      if (a && b && b->seconds > 0)
        std::snprintf(buf, sizeof buf, "%.1fx", a->seconds / b->seconds);
      return std::string(buf);
    };
    std::printf("%-34s %9s %9s %8s %8s %8s %8s %7s %7s %9s %9s %10s %10s\n", name.c_str(),
                s2 ? std::to_string(s2->points).c_str() : "-",
                p2 ? std::to_string(p2->points).c_str() : "-",
                num(s1, &Run::seconds, "%.3f").c_str(), num(s2, &Run::seconds, "%.3f").c_str(),
                num(p1, &Run::seconds, "%.3f").c_str(), num(p2, &Run::seconds, "%.3f").c_str(),
                ratio(p1, s1).c_str(), ratio(p2, s2).c_str(),
                s2 && s2->rms_sphere >= 0 ? num(s2, &Run::rms_sphere, "%.2e").c_str() : "-",
                p2 && p2->rms_sphere >= 0 ? num(p2, &Run::rms_sphere, "%.2e").c_str() : "-",
                num(s2, &Run::peak_mib, "%.1f").c_str(), num(p2, &Run::peak_mib, "%.1f").c_str());
    if (s1 && s2 && s1->points != s2->points)
      std::fprintf(stderr, "MISMATCH %s: slampost output differs between 1 and 2 threads\n",
                   name.c_str());
  }
  for (const std::string data : {"sphere", "office1"})
    if (const Data* d = dataset(data))
      std::printf("%s: %zu points, median spacing %.6g\n", data.c_str(), d->cloud.size(),
                  d->spacing);
}

}  // namespace

int main(int argc, char** argv) {
  return slampost::bench::run_then_report(argc, argv, register_all, report);
}
