// kd-tree build and kNN self-query throughput: slampost vs naive nanoflann vs PCL vs Open3D.
//
// Data: n points uniform in the unit cube (slampost::sim::sample_shape, Shape::Cube, seed 42),
// n = 100,000 and 1,000,000. Every point is queried against the cloud it is in; every library
// returns the k nearest points INCLUDING the query point itself (slampost: exclude_self = false),
// so all do the same search work. Results are written to one n*k array per library.
//
// items_per_second = queries per second (wall time, UseRealTime). The counter kth_d2 (mean
// squared distance to the k-th neighbour, computed outside the timed region) must agree
// across libraries up to float rounding; it is a cheap check that all of them searched the same.
#include <benchmark/benchmark.h>
#include <nanoflann.hpp>

#include <cstdint>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "bench_util.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/sim/shapes.hpp"

#ifdef SLAMPOST_HAVE_PCL
#include <pcl/kdtree/kdtree_flann.h>
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
#include <open3d/geometry/KDTreeFlann.h>
#endif

namespace {

using slampost::PointCloud;

const PointCloud& cube(std::size_t n) {
  static std::map<std::size_t, PointCloud> cache;
  auto it = cache.find(n);
  if (it == cache.end()) {
    slampost::sim::ShapeParams p;
    p.shape = slampost::sim::Shape::Cube;
    p.points = n;
    p.size = 1.0;
    p.seed = 42;
    it = cache.emplace(n, slampost::sim::sample_shape(p)).first;
  }
  return it->second;
}

/// Mean squared distance to the k-th neighbour over all queries (distances row-major n x k).
template <class D>
double kth_mean(const std::vector<D>& d, std::size_t n, std::size_t k) {
  double s = 0.0;
  for (std::size_t i = 0; i < n; ++i) s += static_cast<double>(d[i * k + k - 1]);
  return s / static_cast<double>(n);
}

void finish(benchmark::State& state, std::size_t items, double kth) {
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) *
                          static_cast<std::int64_t>(items));
  if (kth >= 0) state.counters["kth_d2"] = kth;
}

/// The timed loop of a reference library's kNN: search(i, ki, kd) queries point i (of n) into
/// the library's own index and distance vectors, which are copied into n x k rows.
template <class Indices, class Dists, class Search>
void knn_rows(benchmark::State& state, std::size_t n, std::size_t k, Search search) {
  std::vector<std::uint32_t> idx(n * k);
  std::vector<typename Dists::value_type> d2(n * k);
  Indices ki;
  Dists kd;
  for (auto _ : state) {
    for (std::size_t i = 0; i < n; ++i) {
      search(i, ki, kd);
      for (std::size_t j = 0; j < k; ++j) {
        idx[i * k + j] = static_cast<std::uint32_t>(ki[j]);
        d2[i * k + j] = kd[j];
      }
    }
    benchmark::DoNotOptimize(idx.data());
    benchmark::ClobberMemory();
  }
  finish(state, n, kth_mean(d2, n, k));
}

// ---------------------------------------------------------------- naive nanoflann

struct NfAdaptor {
  const std::vector<Eigen::Vector3f>& pts;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  float kdtree_get_pt(std::size_t i, std::size_t d) const { return pts[i][static_cast<int>(d)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using NfTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, NfAdaptor>,
                                                   NfAdaptor, 3>;

// ---------------------------------------------------------------- build

void BM_Build_Slampost(benchmark::State& state) {
  const PointCloud& c = cube(static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    slampost::search::KdTree tree(c);
    benchmark::DoNotOptimize(&tree);
  }
  finish(state, c.size(), -1);
}

void BM_Build_Nanoflann(benchmark::State& state) {
  const PointCloud& c = cube(static_cast<std::size_t>(state.range(0)));
  const NfAdaptor ad{c.positions};
  for (auto _ : state) {
    NfTree tree(3, ad, nanoflann::KDTreeSingleIndexAdaptorParams(10));
    benchmark::DoNotOptimize(&tree);
  }
  finish(state, c.size(), -1);
}

#ifdef SLAMPOST_HAVE_PCL
void BM_Build_PCL(benchmark::State& state) {
  const auto pc = slampost::bench::to_pcl(cube(static_cast<std::size_t>(state.range(0))));
  for (auto _ : state) {
    pcl::KdTreeFLANN<pcl::PointXYZ> tree;
    tree.setInputCloud(pc);
    benchmark::DoNotOptimize(&tree);
  }
  finish(state, pc->size(), -1);
}
#endif

#ifdef SLAMPOST_HAVE_OPEN3D
void BM_Build_Open3D(benchmark::State& state) {
  const auto pc = slampost::bench::to_o3d(cube(static_cast<std::size_t>(state.range(0))));
  for (auto _ : state) {
    open3d::geometry::KDTreeFlann tree(pc);
    benchmark::DoNotOptimize(&tree);
  }
  finish(state, pc.points_.size(), -1);
}
#endif

// ---------------------------------------------------------------- kNN self-query

void BM_Knn_Slampost(benchmark::State& state) {
  const PointCloud& c = cube(static_cast<std::size_t>(state.range(0)));
  const auto k = static_cast<std::size_t>(state.range(1));
  const slampost::search::KdTree tree(c);
  slampost::search::SelfQueryParams sp;
  sp.exclude_self = false;
  sp.parallel = slampost::Parallel{static_cast<int>(state.range(2))};
  slampost::search::KnnResult r;
  for (auto _ : state) {
    r = slampost::search::knn_self(tree, k, sp);
    benchmark::DoNotOptimize(r.indices.data());
  }
  finish(state, c.size(), kth_mean(r.sq_dists, c.size(), k));
}

void BM_Knn_Nanoflann(benchmark::State& state) {
  const PointCloud& c = cube(static_cast<std::size_t>(state.range(0)));
  const auto k = static_cast<std::size_t>(state.range(1));
  const std::size_t n = c.size();
  const NfAdaptor ad{c.positions};
  const NfTree tree(3, ad, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  std::vector<std::uint32_t> idx(n * k);
  std::vector<float> d2(n * k);
  for (auto _ : state) {
    for (std::size_t i = 0; i < n; ++i)
      tree.knnSearch(c.positions[i].data(), k, idx.data() + i * k, d2.data() + i * k);
    benchmark::DoNotOptimize(idx.data());
    benchmark::ClobberMemory();
  }
  finish(state, n, kth_mean(d2, n, k));
}

#ifdef SLAMPOST_HAVE_PCL
void BM_Knn_PCL(benchmark::State& state) {
  const auto pc = slampost::bench::to_pcl(cube(static_cast<std::size_t>(state.range(0))));
  const auto k = static_cast<std::size_t>(state.range(1));
  const std::size_t n = pc->size();
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud(pc);
  knn_rows<pcl::Indices, std::vector<float>>(state, n, k, [&](std::size_t i, auto& ki, auto& kd) {
    tree.nearestKSearch((*pc)[i], static_cast<int>(k), ki, kd);
  });
}
#endif

#ifdef SLAMPOST_HAVE_OPEN3D
void BM_Knn_Open3D(benchmark::State& state) {
  const auto pc = slampost::bench::to_o3d(cube(static_cast<std::size_t>(state.range(0))));
  const auto k = static_cast<std::size_t>(state.range(1));
  const std::size_t n = pc.points_.size();
  const open3d::geometry::KDTreeFlann tree(pc);
  knn_rows<std::vector<int>, std::vector<double>>(
      state, n, k, [&](std::size_t i, auto& ki, auto& kd) {
        tree.SearchKNN(pc.points_[i], static_cast<int>(k), ki, kd);
      });
}
#endif

void configure(benchmark::internal::Benchmark* b, std::int64_t n) {
  b->UseRealTime()->Unit(benchmark::kMillisecond);
  // 1M: one iteration is seconds long already; 100k: a few iterations.
  if (n >= 1000000)
    b->Iterations(1);
  else
    b->MinTime(0.5);
}

void register_all() {
  using benchmark::RegisterBenchmark;
  const std::vector<std::int64_t> sizes = {100000, 1000000};
  const std::vector<std::int64_t> ks = {10, 50};
  for (std::int64_t n : sizes) {
    configure(RegisterBenchmark("build/slampost", BM_Build_Slampost)->ArgNames({"n"})->Args({n}),
              n);
    configure(RegisterBenchmark("build/nanoflann", BM_Build_Nanoflann)->ArgNames({"n"})->Args({n}),
              n);
#ifdef SLAMPOST_HAVE_PCL
    configure(RegisterBenchmark("build/pcl", BM_Build_PCL)->ArgNames({"n"})->Args({n}), n);
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
    configure(RegisterBenchmark("build/open3d", BM_Build_Open3D)->ArgNames({"n"})->Args({n}), n);
#endif
  }
  for (std::int64_t n : sizes) {
    for (std::int64_t k : ks) {
      for (std::int64_t t : {1, 2})
        configure(RegisterBenchmark("knn/slampost", BM_Knn_Slampost)
                      ->ArgNames({"n", "k", "threads"})
                      ->Args({n, k, t}),
                  n);
      configure(RegisterBenchmark("knn/nanoflann_naive", BM_Knn_Nanoflann)
                    ->ArgNames({"n", "k"})
                    ->Args({n, k}),
                n);
#ifdef SLAMPOST_HAVE_PCL
      configure(RegisterBenchmark("knn/pcl", BM_Knn_PCL)->ArgNames({"n", "k"})->Args({n, k}), n);
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
      configure(RegisterBenchmark("knn/open3d", BM_Knn_Open3D)->ArgNames({"n", "k"})->Args({n, k}),
                n);
#endif
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  register_all();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  std::fprintf(stderr, "references:%s%s nanoflann(naive)\n",
#ifdef SLAMPOST_HAVE_PCL
               " PCL",
#else
               "",
#endif
#ifdef SLAMPOST_HAVE_OPEN3D
               " Open3D"
#else
               ""
#endif
  );
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
