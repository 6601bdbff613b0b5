// Cloud file reading and writing: slampost against PCL's and Open3D's readers and writers, and
// against copying the same bytes (std::filesystem::copy_file, what `cp` does), in one run.
//
// Data (deterministic): N points uniform in a 10 m cube with unit normals and colours, for
// N = 1,000,000 and 10,000,000 (SLAMPOST_BENCH_IO_SIZES, e.g. "1" or "1,10", millions).
// Every format and encoding that each library writes: PLY binary little endian and ascii, PCD
// binary, binary_compressed and ascii. Each library reads back the file it wrote. PCL uses
// pcl::PointXYZRGBNormal (its PLY adds a curvature property; its PCD packs rgb in a float, as
// slampost's does); Open3D keeps double positions and writes them as double in PLY.
// Conversions into PCL/Open3D types are outside the timed region; files go to
// SLAMPOST_BENCH_DIR (default: the system temporary folder), i.e. usually the page cache.
//
// After the benchmarks a table prints seconds, MB/s (file bytes) and each reference's time over
// slampost's, the best of SLAMPOST_BENCH_REPEAT iterations (default 2; the first is cold).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/io/cloud_io.hpp"

#ifdef SLAMPOST_HAVE_PCL
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
#include <open3d/geometry/PointCloud.h>
#include <open3d/io/PointCloudIO.h>
#endif

namespace {

namespace fs = std::filesystem;
using slampost::PointCloud;
using slampost::bench::bench_repeat;
using slampost::bench::Clock;
using slampost::bench::since;
using slampost::io::CloudFormat;
using slampost::io::Encoding;

struct Variant {
  std::string name;  // "ply-binary"
  CloudFormat format;
  Encoding encoding;
  std::string ext;
};

const std::vector<Variant>& variants() {
  static const std::vector<Variant> v = {
      {"ply-binary", CloudFormat::Ply, Encoding::Binary, ".ply"},
      {"ply-ascii", CloudFormat::Ply, Encoding::Ascii, ".ply"},
      {"pcd-binary", CloudFormat::Pcd, Encoding::Binary, ".pcd"},
      {"pcd-compressed", CloudFormat::Pcd, Encoding::BinaryCompressed, ".pcd"},
      {"pcd-ascii", CloudFormat::Pcd, Encoding::Ascii, ".pcd"},
  };
  return v;
}

std::vector<std::size_t> sizes() {
  const char* e = std::getenv("SLAMPOST_BENCH_IO_SIZES");
  std::string s = e ? e : "1,10";
  std::vector<std::size_t> out;
  std::size_t pos = 0;
  while (pos < s.size()) {
    const std::size_t end = std::min(s.find(',', pos), s.size());
    const long m = std::atol(s.substr(pos, end - pos).c_str());
    if (m > 0 && m <= 100) out.push_back(static_cast<std::size_t>(m) * 1000000);
    pos = end + 1;
  }
  return out;
}

fs::path bench_dir() {
  static const fs::path dir = [] {
    const char* e = std::getenv("SLAMPOST_BENCH_DIR");
    fs::path d = (e ? fs::path(e) : fs::temp_directory_path()) /
                 ("slampost-bench-io-" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

const PointCloud& dataset(std::size_t n) {
  static std::map<std::size_t, PointCloud> cache;
  auto it = cache.find(n);
  if (it != cache.end()) return it->second;
  cache.clear();  // one size at a time: 10 M points in three libraries' types is GBs
  PointCloud c;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<float> u(0.f, 10.f);
  std::normal_distribution<float> g(0.f, 1.f);
  c.positions.resize(n);
  c.normals.resize(n);
  c.colors.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    c.positions[i] = {u(rng), u(rng), u(rng)};
    Eigen::Vector3f nv(g(rng), g(rng), g(rng));
    c.normals[i] = nv.norm() > 0 ? Eigen::Vector3f(nv.normalized()) : Eigen::Vector3f(0, 0, 1);
    c.colors[i] = {static_cast<std::uint8_t>(rng()), static_cast<std::uint8_t>(rng()),
                   static_cast<std::uint8_t>(rng())};
  }
  return cache.emplace(n, std::move(c)).first->second;
}

struct Run {
  double seconds = 0;
  std::uintmax_t bytes = 0;
};
// g_results[case "write ply-binary 1M"][library]
std::map<std::string, std::map<std::string, Run>> g_results;
std::vector<std::string> g_order;

std::string mpoints(std::size_t n) {
  return std::to_string(n / 1000000) + "M";
}

void record(benchmark::State& state, const std::string& key, const std::string& lib, double secs,
            const fs::path& file) {
  Run r{secs, fs::exists(file) ? fs::file_size(file) : 0};
  state.counters["MB/s"] = secs > 0 ? static_cast<double>(r.bytes) / secs / 1e6 : 0;
  state.counters["seconds"] = secs;
  if (!g_results.count(key)) g_order.push_back(key);
  g_results[key][lib] = r;
}

fs::path file_for(const std::string& lib, const Variant& v, std::size_t n) {
  return bench_dir() / (lib + "-" + v.name + "-" + mpoints(n) + v.ext);
}

// ---- slampost --------------------------------------------------------------------------------

void slampost_write(benchmark::State& state, Variant v, std::size_t n, int threads) {
  const PointCloud& c = dataset(n);
  const std::string lib = "slampost_t" + std::to_string(threads);
  const fs::path f = file_for("slampost", v, n);
  slampost::io::WriteOptions o;
  o.format = v.format;
  o.encoding = v.encoding;
  o.parallel = slampost::Parallel{threads};
  double best = 1e300;
  for (auto _ : state) {
    fs::remove(f);
    const auto t0 = Clock::now();
    slampost::io::write_cloud(f, c, o);
    best = std::min(best, since(t0));
  }
  record(state, "write " + v.name + " " + mpoints(n), lib, best, f);
}

void slampost_read(benchmark::State& state, Variant v, std::size_t n, int threads) {
  const fs::path f = file_for("slampost", v, n);
  if (!fs::exists(f)) {
    state.SkipWithError("the write benchmark did not run");
    for (auto _ : state) {
    }
    return;
  }
  slampost::io::ReadOptions o;
  o.parallel = slampost::Parallel{threads};
  double best = 1e300;
  for (auto _ : state) {
    const auto t0 = Clock::now();
    auto d = slampost::io::read_cloud(f, o);
    best = std::min(best, since(t0));
    benchmark::DoNotOptimize(d.cloud.positions.data());
  }
  record(state, "read " + v.name + " " + mpoints(n), "slampost_t" + std::to_string(threads), best,
         f);
}

void copy_bytes(benchmark::State& state, Variant v, std::size_t n) {
  const fs::path src = file_for("slampost", v, n);
  const fs::path dst = bench_dir() / ("cp-" + v.name + "-" + mpoints(n) + v.ext);
  double best = 1e300;
  for (auto _ : state) {
    fs::remove(dst);
    const auto t0 = Clock::now();
    fs::copy_file(src, dst);
    best = std::min(best, since(t0));
  }
  record(state, "write " + v.name + " " + mpoints(n), "cp", best, dst);
  fs::remove(dst);
}

// ---- PCL ---------------------------------------------------------------------------------------

#ifdef SLAMPOST_HAVE_PCL
pcl::PointCloud<pcl::PointXYZRGBNormal>& pcl_cloud(std::size_t n) {
  static pcl::PointCloud<pcl::PointXYZRGBNormal> cloud;
  static std::size_t made = 0;
  if (made != n) {
    const PointCloud& c = dataset(n);
    cloud.clear();
    cloud.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      auto& p = cloud[i];
      p.x = c.positions[i].x();
      p.y = c.positions[i].y();
      p.z = c.positions[i].z();
      p.normal_x = c.normals[i].x();
      p.normal_y = c.normals[i].y();
      p.normal_z = c.normals[i].z();
      p.r = c.colors[i][0];
      p.g = c.colors[i][1];
      p.b = c.colors[i][2];
      p.curvature = 0;
    }
    cloud.width = static_cast<std::uint32_t>(n);
    cloud.height = 1;
    made = n;
  }
  return cloud;
}

void pcl_write(benchmark::State& state, Variant v, std::size_t n) {
  auto& cloud = pcl_cloud(n);
  const fs::path f = file_for("pcl", v, n);
  double best = 1e300;
  for (auto _ : state) {
    fs::remove(f);
    const auto t0 = Clock::now();
    int rc = 0;
    if (v.format == CloudFormat::Ply)
      rc = v.encoding == Encoding::Ascii ? pcl::io::savePLYFileASCII(f.string(), cloud)
                                         : pcl::io::savePLYFileBinary(f.string(), cloud);
    else if (v.encoding == Encoding::Ascii)
      rc = pcl::io::savePCDFileASCII(f.string(), cloud);
    else if (v.encoding == Encoding::BinaryCompressed)
      rc = pcl::io::savePCDFileBinaryCompressed(f.string(), cloud);
    else
      rc = pcl::io::savePCDFileBinary(f.string(), cloud);
    best = std::min(best, since(t0));
    if (rc != 0) state.SkipWithError("PCL's writer failed");
  }
  record(state, "write " + v.name + " " + mpoints(n), "PCL", best, f);
}

void pcl_read(benchmark::State& state, Variant v, std::size_t n) {
  const fs::path f = file_for("pcl", v, n);
  double best = 1e300;
  for (auto _ : state) {
    pcl::PointCloud<pcl::PointXYZRGBNormal> cloud;
    const auto t0 = Clock::now();
    const int rc = v.format == CloudFormat::Ply ? pcl::io::loadPLYFile(f.string(), cloud)
                                                : pcl::io::loadPCDFile(f.string(), cloud);
    best = std::min(best, since(t0));
    if (rc != 0 || cloud.size() != n) state.SkipWithError("PCL's reader failed");
  }
  record(state, "read " + v.name + " " + mpoints(n), "PCL", best, f);
}
#endif

// ---- Open3D ------------------------------------------------------------------------------------

#ifdef SLAMPOST_HAVE_OPEN3D
open3d::geometry::PointCloud& o3d_cloud(std::size_t n) {
  static open3d::geometry::PointCloud cloud;
  static std::size_t made = 0;
  if (made != n) {
    const PointCloud& c = dataset(n);
    cloud.Clear();
    cloud.points_.resize(n);
    cloud.normals_.resize(n);
    cloud.colors_.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      cloud.points_[i] = c.positions[i].cast<double>();
      cloud.normals_[i] = c.normals[i].cast<double>();
      for (int d = 0; d < 3; ++d)
        cloud.colors_[i][d] = c.colors[i][static_cast<std::size_t>(d)] / 255.0;
    }
    made = n;
  }
  return cloud;
}

void o3d_write(benchmark::State& state, Variant v, std::size_t n) {
  auto& cloud = o3d_cloud(n);
  const fs::path f = file_for("open3d", v, n);
  using Opt = open3d::io::WritePointCloudOption;
  const Opt opt(v.encoding == Encoding::Ascii ? Opt::IsAscii::Ascii : Opt::IsAscii::Binary,
                v.encoding == Encoding::BinaryCompressed ? Opt::Compressed::Compressed
                                                         : Opt::Compressed::Uncompressed);
  double best = 1e300;
  for (auto _ : state) {
    fs::remove(f);
    const auto t0 = Clock::now();
    const bool ok = open3d::io::WritePointCloud(f.string(), cloud, opt);
    best = std::min(best, since(t0));
    if (!ok) state.SkipWithError("Open3D's writer failed");
  }
  record(state, "write " + v.name + " " + mpoints(n), "Open3D", best, f);
}

void o3d_read(benchmark::State& state, Variant v, std::size_t n) {
  const fs::path f = file_for("open3d", v, n);
  double best = 1e300;
  for (auto _ : state) {
    open3d::geometry::PointCloud cloud;
    const auto t0 = Clock::now();
    const bool ok = open3d::io::ReadPointCloud(f.string(), cloud);
    best = std::min(best, since(t0));
    if (!ok || cloud.points_.size() != n) state.SkipWithError("Open3D's reader failed");
  }
  record(state, "read " + v.name + " " + mpoints(n), "Open3D", best, f);
}
#endif

void register_all() {
  const int rep = bench_repeat(2);
  auto reg = [&](const std::string& name, auto fn) {
    benchmark::RegisterBenchmark(name.c_str(), fn)
        ->Iterations(rep)
        ->Unit(benchmark::kMillisecond)
        ->UseRealTime();
  };
  for (std::size_t n : sizes()) {
    for (const Variant& v : variants()) {
      const std::string tag = v.name + "/" + mpoints(n);
      for (int t : {1, 2})
        reg("write/" + tag + "/slampost_t" + std::to_string(t),
            [v, n, t](benchmark::State& s) { slampost_write(s, v, n, t); });
      reg("write/" + tag + "/cp", [v, n](benchmark::State& s) { copy_bytes(s, v, n); });
      for (int t : {1, 2})
        reg("read/" + tag + "/slampost_t" + std::to_string(t),
            [v, n, t](benchmark::State& s) { slampost_read(s, v, n, t); });
#ifdef SLAMPOST_HAVE_PCL
      reg("write/" + tag + "/PCL", [v, n](benchmark::State& s) { pcl_write(s, v, n); });
      reg("read/" + tag + "/PCL", [v, n](benchmark::State& s) { pcl_read(s, v, n); });
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
      reg("write/" + tag + "/Open3D", [v, n](benchmark::State& s) { o3d_write(s, v, n); });
      reg("read/" + tag + "/Open3D", [v, n](benchmark::State& s) { o3d_read(s, v, n); });
#endif
    }
  }
}

void report() {
  std::printf("\n%-28s %-12s %10s %10s %12s\n", "case", "library", "seconds", "MB/s", "x slampost");
  for (const std::string& key : g_order) {
    const auto& libs = g_results[key];
    double base = 0;
    for (const char* ours : {"slampost_t2", "slampost_t1"})
      if (libs.count(ours)) {
        base = libs.at(ours).seconds;
        break;
      }
    for (const char* lib : {"slampost_t1", "slampost_t2", "cp", "PCL", "Open3D"}) {
      auto it = libs.find(lib);
      if (it == libs.end()) continue;
      const Run& r = it->second;
      const double mbs = r.seconds > 0 ? static_cast<double>(r.bytes) / r.seconds / 1e6 : 0;
      std::printf("%-28s %-12s %10.3f %10.0f %12.2f\n", key.c_str(), lib, r.seconds, mbs,
                  base > 0 ? r.seconds / base : 0.0);
    }
  }
  std::printf(
      "(x slampost: this row's time over slampost_t2's; below 1 is faster than slampost)\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (const int rc = slampost::bench::run_then_report(argc, argv, register_all, report)) return rc;
  std::error_code ec;
  fs::remove_all(bench_dir(), ec);
  return 0;
}
