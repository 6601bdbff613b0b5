#include "slampost/search/kdtree.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <cmath>
#include <limits>

#include "slampost/core/error.hpp"
#include "float_bound.hpp"

namespace slampost::search {
namespace {

/// Zero-copy dataset adaptor. The tree is built and traversed in float (as fast as plain
/// nanoflann); the result sets below recompute every accepted candidate's distance exactly in
/// double, so returned distances and orders are exact.
struct Dataset {
  std::span<const Eigen::Vector3f> pts;
  std::size_t kdtree_get_point_count() const { return pts.size(); }
  float kdtree_get_pt(std::uint32_t i, std::size_t d) const { return pts[i][static_cast<int>(d)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const { return false; }
};

using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Dataset, float>, Dataset, 3, std::uint32_t>;

using detail::widen_float_bound;

inline double exact_d2(const Eigen::Vector3d& q, const Eigen::Vector3f& p) {
  const double dx = q.x() - static_cast<double>(p.x()), dy = q.y() - static_cast<double>(p.y()), dz = q.z() - static_cast<double>(p.z());
  return dx * dx + dy * dy + dz * dz;
}

inline bool before(double d1, std::uint32_t i1, double d2, std::uint32_t i2) {
  return d1 < d2 || (d1 == d2 && i1 < i2);
}

/// k best by (exact distance, index), insertion-sorted.
class KnnSet {
 public:
  KnnSet(std::size_t k, std::uint32_t* idx, double* dist, const Eigen::Vector3d& q, std::span<const Eigen::Vector3f> pts)
      : k_(k), idx_(idx), dist_(dist), q_(q), pts_(pts) {}
  std::size_t size() const { return n_; }
  bool full() const { return n_ == k_; }
  float worstDist() const { return worst_; }
  bool addPoint(float, std::uint32_t i) {
    const double d = exact_d2(q_, pts_[i]);
    if (n_ == k_ && !before(d, i, dist_[k_ - 1], idx_[k_ - 1])) return true;
    std::size_t j = n_ < k_ ? n_++ : k_ - 1;
    while (j > 0 && before(d, i, dist_[j - 1], idx_[j - 1])) {
      dist_[j] = dist_[j - 1];
      idx_[j] = idx_[j - 1];
      --j;
    }
    dist_[j] = d;
    idx_[j] = i;
    if (n_ == k_) worst_ = widen_float_bound(dist_[k_ - 1]);
    return true;
  }

 private:
  std::size_t k_;
  std::size_t n_ = 0;
  std::uint32_t* idx_;
  double* dist_;
  Eigen::Vector3d q_;
  std::span<const Eigen::Vector3f> pts_;
  float worst_ = std::numeric_limits<float>::infinity();
};

/// The nearest point among those with keep[i] != 0, by (exact distance, index). Points not
/// kept are ignored, so the pruning bound is always that of a kept point: the search is exact.
class MaskedNearestSet {
 public:
  MaskedNearestSet(std::span<const char> keep, const Eigen::Vector3d& q,
                   std::span<const Eigen::Vector3f> pts)
      : keep_(keep), q_(q), pts_(pts) {}
  std::size_t size() const { return found_ ? 1 : 0; }
  bool full() const { return found_; }
  float worstDist() const { return worst_; }
  bool addPoint(float, std::uint32_t i) {
    if (!keep_[i]) return true;
    const double d = exact_d2(q_, pts_[i]);
    if (found_ && !before(d, i, dist_, idx_)) return true;
    found_ = true;
    dist_ = d;
    idx_ = i;
    worst_ = widen_float_bound(d);
    return true;
  }
  std::uint32_t index() const { return idx_; }
  double dist() const { return dist_; }

 private:
  std::span<const char> keep_;
  Eigen::Vector3d q_;
  std::span<const Eigen::Vector3f> pts_;
  bool found_ = false;
  std::uint32_t idx_ = 0;
  double dist_ = 0;
  float worst_ = std::numeric_limits<float>::infinity();
};

class RadiusSet {
 public:
  RadiusSet(double r2, std::vector<std::uint32_t>& idx, std::vector<double>& dist, const Eigen::Vector3d& q, std::span<const Eigen::Vector3f> pts)
      : r2_(r2), w_(widen_float_bound(r2)), idx_(idx), dist_(dist), q_(q), pts_(pts) {}
  std::size_t size() const { return idx_.size(); }
  bool full() const { return true; }
  float worstDist() const { return w_; }
  bool addPoint(float, std::uint32_t i) {
    const double d = exact_d2(q_, pts_[i]);
    if (d <= r2_) {
      idx_.push_back(i);
      dist_.push_back(d);
    }
    return true;
  }

 private:
  double r2_;
  float w_;
  std::vector<std::uint32_t>& idx_;
  std::vector<double>& dist_;
  Eigen::Vector3d q_;
  std::span<const Eigen::Vector3f> pts_;
};

class CountSet {
 public:
  CountSet(double r2, std::size_t stop, const Eigen::Vector3d& q, std::span<const Eigen::Vector3f> pts)
      : r2_(r2), w_(widen_float_bound(r2)), stop_(stop), q_(q), pts_(pts) {}
  std::size_t size() const { return n_; }
  bool full() const { return true; }
  float worstDist() const { return w_; }
  bool addPoint(float, std::uint32_t i) {
    if (exact_d2(q_, pts_[i]) <= r2_ && ++n_ >= stop_) return false;
    return true;
  }

 private:
  double r2_;
  float w_;
  std::size_t stop_;
  std::size_t n_ = 0;
  Eigen::Vector3d q_;
  std::span<const Eigen::Vector3f> pts_;
};

void sort_pairs(std::vector<std::uint32_t>& idx, std::vector<double>& dist) {
  const std::size_t n = idx.size();
  bool sorted = true;
  for (std::size_t i = 1; i < n && sorted; ++i) sorted = before(dist[i - 1], idx[i - 1], dist[i], idx[i]);
  if (sorted) return;
  std::vector<std::pair<double, std::uint32_t>> tmp(n);
  for (std::size_t i = 0; i < n; ++i) tmp[i] = {dist[i], idx[i]};
  std::sort(tmp.begin(), tmp.end());
  for (std::size_t i = 0; i < n; ++i) {
    dist[i] = tmp[i].first;
    idx[i] = tmp[i].second;
  }
}

void check_radius(double r) {
  if (!(r >= 0.0) || !std::isfinite(r)) throw ParameterError("search radius must be a finite number >= 0, got " + std::to_string(r));
}

}  // namespace

/// Coordinates beyond this make float distances overflow inside nanoflann (squared
/// differences above FLT_MAX): such clouds are searched exhaustively instead.
constexpr float kMaxTreeCoordinate = 1e15f;

bool has_huge(std::span<const Eigen::Vector3f> pts) {
  for (const auto& p : pts)
    if (p.cwiseAbs().maxCoeff() > kMaxTreeCoordinate) return true;
  return false;
}

struct KdTree::Impl {
  Dataset data;
  bool exhaustive;
  Tree tree;
  template <class Set>
  void find(Set& set, const Eigen::Vector3f& q) const {
    if (!exhaustive && q.cwiseAbs().maxCoeff() <= kMaxTreeCoordinate) {
      tree.findNeighbors(set, q.data(), nanoflann::SearchParams());
      return;
    }
    for (std::uint32_t i = 0; i < data.pts.size(); ++i)
      if (!set.addPoint(0.0f, i)) return;
  }
  Impl(std::span<const Eigen::Vector3f> pts, int leaf)
      : data{pts},
        exhaustive(has_huge(pts)),
        tree(3, data,
             nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<std::size_t>(std::max(1, leaf)),
                                                       nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex)) {
    // nanoflann's constructor would build the index itself: build it once, and only when there
    // is something to index.
    if (!pts.empty() && !exhaustive) tree.buildIndex();
  }
};

KdTree::KdTree(std::span<const Eigen::Vector3f> points, const KdTreeParams& params) {
  if (points.size() > UINT32_MAX) throw ParameterError("KdTree: more than 2^32-1 points");
  impl_ = std::make_unique<Impl>(points, params.leaf_size);
}
KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

std::size_t KdTree::size() const { return impl_->data.pts.size(); }
std::span<const Eigen::Vector3f> KdTree::points() const { return impl_->data.pts; }

std::size_t KdTree::knn(const Eigen::Vector3f& q, std::size_t k, std::uint32_t* indices, double* sq_dists) const {
  k = std::min(k, size());
  if (k == 0) return 0;
  KnnSet set(k, indices, sq_dists, q.cast<double>(), impl_->data.pts);
  impl_->find(set, q);
  return set.size();
}

bool KdTree::nearest_where(const Eigen::Vector3f& q, std::span<const char> keep, std::uint32_t* index, double* sq_dist) const {
  if (keep.size() != size()) throw ParameterError("KdTree::nearest_where: the mask has " + std::to_string(keep.size()) + " entries for " + std::to_string(size()) + " points");
  if (size() == 0) return false;
  MaskedNearestSet set(keep, q.cast<double>(), impl_->data.pts);
  impl_->find(set, q);
  if (!set.full()) return false;
  *index = set.index();
  *sq_dist = set.dist();
  return true;
}

void KdTree::radius(const Eigen::Vector3f& q, double r, std::vector<std::uint32_t>& indices, std::vector<double>& sq_dists) const {
  check_radius(r);
  indices.clear();
  sq_dists.clear();
  if (size() == 0) return;
  RadiusSet set(r * r, indices, sq_dists, q.cast<double>(), impl_->data.pts);
  impl_->find(set, q);
  sort_pairs(indices, sq_dists);
}

std::size_t KdTree::radius_count(const Eigen::Vector3f& q, double r, std::size_t stop_at) const {
  check_radius(r);
  if (size() == 0 || stop_at == 0) return 0;
  CountSet set(r * r, stop_at, q.cast<double>(), impl_->data.pts);
  impl_->find(set, q);
  return set.size();
}

namespace {

KnnResult knn_impl(const KdTree& tree, std::span<const Eigen::Vector3f> queries, std::size_t k, bool exclude_self, const Parallel& par) {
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

RadiusResult radius_impl(const KdTree& tree, std::span<const Eigen::Vector3f> queries, double radius, bool exclude_self, const Parallel& par) {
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
      std::copy(idx[i].begin(), idx[i].end(), r.indices.begin() + static_cast<std::ptrdiff_t>(r.offsets[i]));
      std::copy(dist[i].begin(), dist[i].end(), r.sq_dists.begin() + static_cast<std::ptrdiff_t>(r.offsets[i]));
    }
  });
  return r;
}

}  // namespace

KnnResult knn_batch(const KdTree& tree, std::span<const Eigen::Vector3f> queries, std::size_t k, const Parallel& parallel) {
  return knn_impl(tree, queries, k, false, parallel);
}
KnnResult knn_self(const KdTree& tree, std::size_t k, const SelfQueryParams& params) {
  return knn_impl(tree, tree.points(), k, params.exclude_self, params.parallel);
}
RadiusResult radius_batch(const KdTree& tree, std::span<const Eigen::Vector3f> queries, double radius, const Parallel& parallel) {
  return radius_impl(tree, queries, radius, false, parallel);
}
RadiusResult radius_self(const KdTree& tree, double radius, const SelfQueryParams& params) {
  return radius_impl(tree, tree.points(), radius, params.exclude_self, params.parallel);
}

}  // namespace slampost::search
