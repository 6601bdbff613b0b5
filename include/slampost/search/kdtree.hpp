#pragma once
/// @file kdtree.hpp
/// kNN and radius search over 3-D points (nanoflann kd-tree, zero-copy over the positions).
///
/// Conventions, everywhere in slampost::search:
///  - Distances returned are SQUARED Euclidean distances, computed in double from the float
///    coordinates (exact differences), in the cloud's units squared.
///  - Results are sorted by (squared distance, index): ties are broken by the smaller index, so
///    results are unique and do not depend on the tree's internal order or on thread count.
///  - A query point that is itself in the cloud IS returned (at distance 0) by the single-query
///    functions and by the *_batch functions; the *_self functions take exclude_self to drop it.
///  - Radius searches are inclusive: |p - q| <= radius.
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::search {

struct KdTreeParams {
  /// Maximum points per leaf. 16 is a good default for k in 10..50.
  int leaf_size = 16;
};

class KdTree {
 public:
  /// Indexes `points` without copying them: the span must stay valid while the tree is used.
  explicit KdTree(std::span<const Eigen::Vector3f> points, const KdTreeParams& params = {});
  explicit KdTree(const PointCloud& cloud, const KdTreeParams& params = {})
      : KdTree(std::span<const Eigen::Vector3f>(cloud.positions), params) {}
  ~KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;
  KdTree(const KdTree&) = delete;
  KdTree& operator=(const KdTree&) = delete;

  std::size_t size() const;
  std::span<const Eigen::Vector3f> points() const;

  /// The min(k, size()) nearest points to q. Writes indices and squared distances, returns the
  /// count written.
  std::size_t knn(const Eigen::Vector3f& q, std::size_t k, std::uint32_t* indices,
                  double* sq_dists) const;

  /// The nearest point to q (what knn(q, 1) finds, a little faster). Returns false when the
  /// tree is empty.
  bool nearest(const Eigen::Vector3f& q, std::uint32_t* index, double* sq_dist) const;

  /// The nearest indexed point i with keep[i] != 0 (keep has size() entries): exactly what knn(q,
  /// 1) on a tree of only those points would find (the same exact squared distance), without
  /// building that tree. Returns false when no point is kept.
  bool nearest_where(const Eigen::Vector3f& q, std::span<const char> keep, std::uint32_t* index,
                     double* sq_dist) const;

  /// All points within `radius` of q (inclusive). Replaces the contents of the outputs.
  void radius(const Eigen::Vector3f& q, double radius, std::vector<std::uint32_t>& indices,
              std::vector<double>& sq_dists) const;

  /// Number of points within `radius` of q (inclusive), counting stops at `stop_at`
  /// (so the result is min(true count, stop_at)).
  std::size_t radius_count(const Eigen::Vector3f& q, double radius,
                           std::size_t stop_at = SIZE_MAX) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Fixed-width kNN results: row i holds counts[i] <= k entries (the rest padded with
/// UINT32_MAX / +inf), sorted by (squared distance, index).
struct KnnResult {
  std::size_t k = 0;
  std::vector<std::uint32_t> indices;
  std::vector<double> sq_dists;
  std::vector<std::uint32_t> counts;

  std::size_t queries() const { return counts.size(); }
  std::span<const std::uint32_t> row_indices(std::size_t i) const {
    return {indices.data() + i * k, counts[i]};
  }
  std::span<const double> row_sq_dists(std::size_t i) const {
    return {sq_dists.data() + i * k, counts[i]};
  }
};

/// Variable-length results in CSR layout: row i is [offsets[i], offsets[i+1]).
struct RadiusResult {
  std::vector<std::size_t> offsets;
  std::vector<std::uint32_t> indices;
  std::vector<double> sq_dists;

  std::size_t queries() const { return offsets.empty() ? 0 : offsets.size() - 1; }
  std::span<const std::uint32_t> row_indices(std::size_t i) const {
    return {indices.data() + offsets[i], offsets[i + 1] - offsets[i]};
  }
  std::span<const double> row_sq_dists(std::size_t i) const {
    return {sq_dists.data() + offsets[i], offsets[i + 1] - offsets[i]};
  }
};

struct SelfQueryParams {
  /// Query i does not return point i itself (other points at distance 0, i.e. exact
  /// duplicates, are still returned).
  bool exclude_self = true;
  Parallel parallel;
};

/// k nearest neighbours of arbitrary query points.
KnnResult knn_batch(const KdTree& tree, std::span<const Eigen::Vector3f> queries, std::size_t k,
                    const Parallel& parallel = {});
/// k nearest neighbours of every indexed point (query i = tree.points()[i]).
KnnResult knn_self(const KdTree& tree, std::size_t k, const SelfQueryParams& params = {});

RadiusResult radius_batch(const KdTree& tree, std::span<const Eigen::Vector3f> queries,
                          double radius, const Parallel& parallel = {});
RadiusResult radius_self(const KdTree& tree, double radius, const SelfQueryParams& params = {});

}  // namespace slampost::search
