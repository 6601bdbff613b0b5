// The kd-tree's batch queries (knn_batch, knn_self, radius_batch, radius_self): one query per
// point, in parallel, in CSR or fixed-k layouts (kdtree.hpp).
#include <algorithm>
#include <cstddef>
#include <limits>
#include <vector>

#include "kdtree_detail.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::search {

using detail::check_radius;

namespace {

KnnResult knn_impl(const KdTree& tree, std::span<const Eigen::Vector3f> queries, std::size_t k,
                   bool exclude_self, const Parallel& par) {
  KnnResult r;
  r.k = k;
  const std::size_t n = queries.size();
  r.indices.assign(n * k, UINT32_MAX);
  r.sq_dists.assign(n * k, std::numeric_limits<double>::infinity());
  r.counts.assign(n, 0);
  if (k == 0) return r;
  const std::size_t kk = exclude_self ? k + 1 : k;
  par.for_range(n, 256, [&](std::size_t b, std::size_t e) {
    std::vector<std::uint32_t> idx(kk);
    std::vector<double> d(kk);
    for (std::size_t i = b; i < e; ++i) {
      std::size_t c = tree.knn(queries[i], kk, idx.data(), d.data());
      std::size_t w = 0;
      bool dropped = !exclude_self;
      for (std::size_t j = 0; j < c && w < k; ++j) {
        if (!dropped && idx[j] == i) {
          dropped = true;
          continue;
        }
        r.indices[i * k + w] = idx[j];
        r.sq_dists[i * k + w] = d[j];
        ++w;
      }
      r.counts[i] = static_cast<std::uint32_t>(w);
    }
  });
  return r;
}

RadiusResult radius_impl(const KdTree& tree, std::span<const Eigen::Vector3f> queries,
                         double radius, bool exclude_self, const Parallel& par) {
  check_radius(radius);
  const std::size_t n = queries.size();
  std::vector<std::vector<std::uint32_t>> idx(n);
  std::vector<std::vector<double>> dist(n);
  par.for_range(n, 256, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      tree.radius(queries[i], radius, idx[i], dist[i]);
      if (exclude_self) {
        auto it = std::find(idx[i].begin(), idx[i].end(), static_cast<std::uint32_t>(i));
        if (it != idx[i].end()) {
          dist[i].erase(dist[i].begin() + (it - idx[i].begin()));
          idx[i].erase(it);
        }
      }
    }
  });
  RadiusResult r;
  r.offsets.resize(n + 1, 0);
  for (std::size_t i = 0; i < n; ++i) r.offsets[i + 1] = r.offsets[i] + idx[i].size();
  r.indices.resize(r.offsets[n]);
  r.sq_dists.resize(r.offsets[n]);
  par.for_range(n, 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::copy(idx[i].begin(), idx[i].end(),
                r.indices.begin() + static_cast<std::ptrdiff_t>(r.offsets[i]));
      std::copy(dist[i].begin(), dist[i].end(),
                r.sq_dists.begin() + static_cast<std::ptrdiff_t>(r.offsets[i]));
    }
  });
  return r;
}

}  // namespace

KnnResult knn_batch(const KdTree& tree, std::span<const Eigen::Vector3f> queries, std::size_t k,
                    const Parallel& parallel) {
  return knn_impl(tree, queries, k, false, parallel);
}
KnnResult knn_self(const KdTree& tree, std::size_t k, const SelfQueryParams& params) {
  return knn_impl(tree, tree.points(), k, params.exclude_self, params.parallel);
}
RadiusResult radius_batch(const KdTree& tree, std::span<const Eigen::Vector3f> queries,
                          double radius, const Parallel& parallel) {
  return radius_impl(tree, queries, radius, false, parallel);
}
RadiusResult radius_self(const KdTree& tree, double radius, const SelfQueryParams& params) {
  return radius_impl(tree, tree.points(), radius, params.exclude_self, params.parallel);
}

}  // namespace slampost::search
