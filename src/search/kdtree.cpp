#include "slampost/search/kdtree.hpp"

#include <nanoflann.hpp>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "float_bound.hpp"
#include "kdtree_detail.hpp"
#include "slampost/core/error.hpp"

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
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

using Tree =
    nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, Dataset, float>,
                                        Dataset, 3, std::uint32_t>;

using detail::widen_float_bound;

inline double exact_d2(const Eigen::Vector3d& q, const Eigen::Vector3f& p) {
  const double dx = q.x() - static_cast<double>(p.x()), dy = q.y() - static_cast<double>(p.y()),
               dz = q.z() - static_cast<double>(p.z());
  return dx * dx + dy * dy + dz * dz;
}

inline bool before(double d1, std::uint32_t i1, double d2, std::uint32_t i2) {
  return d1 < d2 || (d1 == d2 && i1 < i2);
}

/// k best by (exact distance, index), insertion-sorted.
class KnnSet {
 public:
  KnnSet(std::size_t k, std::uint32_t* idx, double* dist, const Eigen::Vector3d& q,
         std::span<const Eigen::Vector3f> pts)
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

/// The best (exact distance, index) offered so far and the float pruning bound it gives: the
/// state of the nearest-point result sets below.
class NearestBest {
 public:
  std::size_t size() const { return found_ ? 1 : 0; }
  bool full() const { return found_; }
  float worstDist() const { return worst_; }
  std::uint32_t index() const { return idx_; }
  double dist() const { return dist_; }

 protected:
  /// Keeps (d, i) where it comes before the best so far.
  void offer(double d, std::uint32_t i) {
    if (found_ && !before(d, i, dist_, idx_)) return;
    found_ = true;
    dist_ = d;
    idx_ = i;
    worst_ = widen_float_bound(d);
  }

 private:
  bool found_ = false;
  std::uint32_t idx_ = 0;
  double dist_ = 0;
  float worst_ = std::numeric_limits<float>::infinity();
};

/// The nearest point by (exact distance, index): KnnSet for k = 1 without its insertion loop.
/// Masked: only points with keep[i] != 0 count, so the pruning bound is always that of a kept
/// point and the search stays exact.
template <bool Masked>
class NearestSetOf : public NearestBest {
 public:
  NearestSetOf(std::span<const char> keep, const Eigen::Vector3d& q,
               std::span<const Eigen::Vector3f> pts)
      : keep_(keep), q_(q), pts_(pts) {}
  bool addPoint(float, std::uint32_t i) {
    if constexpr (Masked)
      if (!keep_[i]) return true;
    offer(exact_d2(q_, pts_[i]), i);
    return true;
  }

 private:
  std::span<const char> keep_;
  Eigen::Vector3d q_;
  std::span<const Eigen::Vector3f> pts_;
};

using NearestSet = NearestSetOf<false>;
using MaskedNearestSet = NearestSetOf<true>;

/// The state of the radius result sets: the exact squared radius and its float pruning bound,
/// the query, and the outputs.
class RadiusCollect {
 public:
  RadiusCollect(double r2, std::vector<std::uint32_t>& idx, std::vector<double>& dist,
                const Eigen::Vector3d& q)
      : r2_(r2), w_(widen_float_bound(r2)), idx_(idx), dist_(dist), q_(q) {}
  std::size_t size() const { return idx_.size(); }
  bool full() const { return true; }
  float worstDist() const { return w_; }

 protected:
  /// Within the radius of the query, p's members are output with its exact squared distance.
  void offer(const Eigen::Vector3f& p, std::span<const std::uint32_t> members) {
    const double d = exact_d2(q_, p);
    if (d <= r2_)
      for (std::uint32_t m : members) {
        idx_.push_back(m);
        dist_.push_back(d);
      }
  }

 private:
  double r2_;
  float w_;
  std::vector<std::uint32_t>& idx_;
  std::vector<double>& dist_;
  Eigen::Vector3d q_;
};

class RadiusSet : public RadiusCollect {
 public:
  RadiusSet(double r2, std::vector<std::uint32_t>& idx, std::vector<double>& dist,
            const Eigen::Vector3d& q, std::span<const Eigen::Vector3f> pts)
      : RadiusCollect(r2, idx, dist, q), pts_(pts) {}
  bool addPoint(float, std::uint32_t i) {
    offer(pts_[i], {&i, 1});
    return true;
  }

 private:
  std::span<const Eigen::Vector3f> pts_;
};

/// The state of the radius count sets: the exact squared radius and its float pruning bound, the
/// query, and the count, which stops the search once it reaches `stop`.
class CountCollect {
 public:
  CountCollect(double r2, std::size_t stop, const Eigen::Vector3d& q)
      : r2_(r2), w_(widen_float_bound(r2)), stop_(stop), q_(q) {}
  bool full() const { return true; }
  float worstDist() const { return w_; }

 protected:
  /// Within the radius of the query, p counts `members` points. False: stop the search.
  bool offer(const Eigen::Vector3f& p, std::size_t members) {
    return !(exact_d2(q_, p) <= r2_ && (n_ += members) >= stop_);
  }
  std::size_t count() const { return n_; }
  std::size_t stop() const { return stop_; }

 private:
  double r2_;
  float w_;
  std::size_t stop_;
  std::size_t n_ = 0;
  Eigen::Vector3d q_;
};

class CountSet : public CountCollect {
 public:
  CountSet(double r2, std::size_t stop, const Eigen::Vector3d& q,
           std::span<const Eigen::Vector3f> pts)
      : CountCollect(r2, stop, q), pts_(pts) {}
  std::size_t size() const { return count(); }
  bool addPoint(float, std::uint32_t i) { return offer(pts_[i], 1); }

 private:
  std::span<const Eigen::Vector3f> pts_;
};

/// Identical positions indexed once (KdTree's grouped mode): unique point u stands for the
/// points members(u), ascending. Empty (`active` false) for clouds without large duplicates.
struct Groups {
  bool active = false;
  std::vector<Eigen::Vector3f> unique;
  std::vector<std::uint32_t> offsets;  ///< unique.size() + 1
  std::vector<std::uint32_t> members;
  std::span<const std::uint32_t> of(std::uint32_t u) const {
    return {members.data() + offsets[u], offsets[u + 1] - offsets[u]};
  }
};

/// knn over groups: the k nearest *points* by (exact distance, index). Candidate groups are kept
/// by distance while fewer than k points lie strictly before them; the k points are then taken
/// group by group, the groups at one distance merged by index.
class GroupKnnSet {
 public:
  GroupKnnSet(std::size_t k, const Eigen::Vector3d& q, const Groups& g) : k_(k), q_(q), g_(g) {}
  std::size_t size() const { return std::min(k_, count_); }
  bool full() const { return count_ >= k_; }
  float worstDist() const { return worst_; }
  bool addPoint(float, std::uint32_t u) {
    const double d = exact_d2(q_, g_.unique[u]);
    if (count_ >= k_ && d > dk_) return true;
    auto at = std::upper_bound(cand_.begin(), cand_.end(), d,
                               [](double x, const Cand& c) { return x < c.d; });
    cand_.insert(at, Cand{d, u});
    // The distance of the k-th point; groups beyond it are dropped (groups at it are kept:
    // their members may have smaller indices).
    std::size_t c = 0, j = 0;
    for (; j < cand_.size(); ++j) {
      c += g_.of(cand_[j].u).size();
      if (c >= k_) break;
    }
    if (j < cand_.size()) {
      dk_ = cand_[j].d;
      std::size_t e = j + 1;
      while (e < cand_.size() && cand_[e].d == dk_) c += g_.of(cand_[e++].u).size();
      cand_.resize(e);
      worst_ = widen_float_bound(dk_);
    }
    count_ = c;
    return true;
  }
  /// Writes the min(k, points) nearest points, sorted by (distance, index); returns the count.
  std::size_t write(std::uint32_t* idx, double* dist) const {
    std::size_t w = 0;
    std::vector<std::uint32_t> tie;
    for (std::size_t j = 0; j < cand_.size() && w < k_;) {
      std::size_t e = j;
      tie.clear();
      const std::size_t need = k_ - w;
      for (; e < cand_.size() && cand_[e].d == cand_[j].d; ++e) {
        const auto m = g_.of(cand_[e].u);
        tie.insert(tie.end(), m.begin(),
                   m.begin() + static_cast<std::ptrdiff_t>(std::min(need, m.size())));
      }
      if (e - j > 1) std::sort(tie.begin(), tie.end());
      for (std::size_t t = 0; t < tie.size() && w < k_; ++t) {
        idx[w] = tie[t];
        dist[w++] = cand_[j].d;
      }
      j = e;
    }
    return w;
  }

 private:
  struct Cand {
    double d;
    std::uint32_t u;
  };
  std::size_t k_;
  Eigen::Vector3d q_;
  const Groups& g_;
  std::vector<Cand> cand_;
  std::size_t count_ = 0;
  double dk_ = std::numeric_limits<double>::infinity();
  float worst_ = std::numeric_limits<float>::infinity();
};

/// The nearest kept point over groups: a group's first kept member (the members are ascending).
class GroupMaskedNearestSet : public NearestBest {
 public:
  GroupMaskedNearestSet(std::span<const char> keep, const Eigen::Vector3d& q, const Groups& g)
      : keep_(keep), q_(q), g_(g) {}
  bool addPoint(float, std::uint32_t u) {
    for (std::uint32_t m : g_.of(u))
      if (keep_[m]) {
        offer(exact_d2(q_, g_.unique[u]), m);
        break;
      }
    return true;
  }

 private:
  std::span<const char> keep_;
  Eigen::Vector3d q_;
  const Groups& g_;
};

/// Radius search over groups: every member of a group within the radius.
class GroupRadiusSet : public RadiusCollect {
 public:
  GroupRadiusSet(double r2, std::vector<std::uint32_t>& idx, std::vector<double>& dist,
                 const Eigen::Vector3d& q, const Groups& g)
      : RadiusCollect(r2, idx, dist, q), g_(g) {}
  bool addPoint(float, std::uint32_t u) {
    offer(g_.unique[u], g_.of(u));
    return true;
  }

 private:
  const Groups& g_;
};

/// Radius count over groups: a group counts all its members.
class GroupCountSet : public CountCollect {
 public:
  GroupCountSet(double r2, std::size_t stop, const Eigen::Vector3d& q, const Groups& g)
      : CountCollect(r2, stop, q), g_(g) {}
  std::size_t size() const { return std::min(count(), stop()); }
  bool addPoint(float, std::uint32_t u) { return offer(g_.unique[u], g_.of(u).size()); }

 private:
  const Groups& g_;
};

void sort_pairs(std::vector<std::uint32_t>& idx, std::vector<double>& dist) {
  const std::size_t n = idx.size();
  bool sorted = true;
  for (std::size_t i = 1; i < n && sorted; ++i)
    sorted = before(dist[i - 1], idx[i - 1], dist[i], idx[i]);
  if (sorted) return;
  std::vector<std::pair<double, std::uint32_t>> tmp(n);
  for (std::size_t i = 0; i < n; ++i) tmp[i] = {dist[i], idx[i]};
  std::sort(tmp.begin(), tmp.end());
  for (std::size_t i = 0; i < n; ++i) {
    dist[i] = tmp[i].first;
    idx[i] = tmp[i].second;
  }
}

using detail::check_radius;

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
  std::span<const Eigen::Vector3f> input;  ///< the caller's points
  Dataset data;                            ///< what the tree indexes: input, or groups.unique
  bool exhaustive;
  Groups groups;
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
      : input(pts),
        data{pts},
        exhaustive(has_huge(pts)),
        tree(3, data,
             nanoflann::KDTreeSingleIndexAdaptorParams(
                 static_cast<std::size_t>(std::max(1, leaf)),
                 nanoflann::KDTreeSingleIndexAdaptorFlags::SkipInitialBuildIndex)) {
    // nanoflann's constructor would build the index itself: build it once, and only when there
    // is something to index.
    if (pts.empty() || exhaustive) return;
    tree.buildIndex();
    if (has_identical_leaf()) group();
  }

  /// A leaf of four or more points (two with leaves of two or three) all at one position: the
  /// cloud has a cluster of identical points (any cluster larger than two leaves fills one;
  /// a stray duplicate pair does not switch the mode). Searches would visit every point of
  /// such a cluster (all tie at one distance), quadratic in its size.
  bool has_identical_leaf() const {
    std::vector<const Tree::Node*> stack{tree.root_node};
    while (!stack.empty()) {
      const Tree::Node* n = stack.back();
      stack.pop_back();
      if (n->child1 || n->child2) {
        stack.push_back(n->child1);
        stack.push_back(n->child2);
        continue;
      }
      const auto l = n->node_type.lr.left, r = n->node_type.lr.right;
      if (r - l < std::min<std::size_t>(4, std::max<std::size_t>(2, tree.m_leaf_max_size)))
        continue;
      bool same = true;
      for (auto i = l + 1; i < r && same; ++i)
        same = data.pts[tree.vAcc[i]] == data.pts[tree.vAcc[l]];
      if (same) return true;
    }
    return false;
  }

  /// Grouped mode: one tree entry per distinct position, the searches expand the members.
  void group() {
    std::vector<std::uint32_t> of(input.size());
    {
      std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> by_hash;  // hash -> unique ids
      by_hash.reserve(input.size());
      for (std::uint32_t i = 0; i < input.size(); ++i) {
        const Eigen::Vector3f& p = input[i];
        std::uint64_t h = 1469598103934665603ull;
        for (int k = 0; k < 3; ++k) h = (h ^ std::bit_cast<std::uint32_t>(p[k])) * 1099511628211ull;
        auto& ids = by_hash[h];
        std::uint32_t u = UINT32_MAX;
        for (std::uint32_t c : ids)
          if (groups.unique[c] == p) u = c;  // == on floats: -0 and 0 are one position
        if (u == UINT32_MAX) {
          u = static_cast<std::uint32_t>(groups.unique.size());
          groups.unique.push_back(p);
          ids.push_back(u);
        }
        of[i] = u;
      }
    }
    const std::size_t nu = groups.unique.size();
    groups.offsets.assign(nu + 1, 0);
    for (std::uint32_t u : of) ++groups.offsets[u + 1];
    for (std::size_t u = 0; u < nu; ++u) groups.offsets[u + 1] += groups.offsets[u];
    groups.members.resize(input.size());
    std::vector<std::uint32_t> fill(groups.offsets.begin(), groups.offsets.end() - 1);
    for (std::uint32_t i = 0; i < input.size(); ++i)
      groups.members[fill[of[i]]++] = i;  // ascending
    groups.active = true;
    data.pts = groups.unique;
    tree.buildIndex();
  }
};

KdTree::KdTree(std::span<const Eigen::Vector3f> points, const KdTreeParams& params) {
  if (points.size() > UINT32_MAX) throw ParameterError("KdTree: more than 2^32-1 points");
  impl_ = std::make_unique<Impl>(points, params.leaf_size);
}
KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

std::size_t KdTree::size() const {
  return impl_->input.size();
}
std::span<const Eigen::Vector3f> KdTree::points() const {
  return impl_->input;
}

std::size_t KdTree::knn(const Eigen::Vector3f& q, std::size_t k, std::uint32_t* indices,
                        double* sq_dists) const {
  k = std::min(k, size());
  if (k == 0) return 0;
  if (impl_->groups.active) {
    GroupKnnSet set(k, q.cast<double>(), impl_->groups);
    impl_->find(set, q);
    return set.write(indices, sq_dists);
  }
  KnnSet set(k, indices, sq_dists, q.cast<double>(), impl_->data.pts);
  impl_->find(set, q);
  return set.size();
}

bool KdTree::nearest(const Eigen::Vector3f& q, std::uint32_t* index, double* sq_dist) const {
  if (size() == 0) return false;
  if (impl_->groups.active) return knn(q, 1, index, sq_dist) == 1;
  NearestSet set({}, q.cast<double>(), impl_->data.pts);
  impl_->find(set, q);
  *index = set.index();
  *sq_dist = set.dist();
  return true;
}

bool KdTree::nearest_where(const Eigen::Vector3f& q, std::span<const char> keep,
                           std::uint32_t* index, double* sq_dist) const {
  if (keep.size() != size())
    throw ParameterError("KdTree::nearest_where: the mask has " + std::to_string(keep.size()) +
                         " entries for " + std::to_string(size()) + " points");
  if (size() == 0) return false;
  auto search = [&](auto& set) {
    impl_->find(set, q);
    if (!set.full()) return false;
    *index = set.index();
    *sq_dist = set.dist();
    return true;
  };
  if (impl_->groups.active) {
    GroupMaskedNearestSet set(keep, q.cast<double>(), impl_->groups);
    return search(set);
  }
  MaskedNearestSet set(keep, q.cast<double>(), impl_->data.pts);
  return search(set);
}

void KdTree::radius(const Eigen::Vector3f& q, double r, std::vector<std::uint32_t>& indices,
                    std::vector<double>& sq_dists) const {
  check_radius(r);
  indices.clear();
  sq_dists.clear();
  if (size() == 0) return;
  if (impl_->groups.active) {
    GroupRadiusSet set(r * r, indices, sq_dists, q.cast<double>(), impl_->groups);
    impl_->find(set, q);
  } else {
    RadiusSet set(r * r, indices, sq_dists, q.cast<double>(), impl_->data.pts);
    impl_->find(set, q);
  }
  sort_pairs(indices, sq_dists);
}

std::size_t KdTree::radius_count(const Eigen::Vector3f& q, double r, std::size_t stop_at) const {
  check_radius(r);
  if (size() == 0 || stop_at == 0) return 0;
  if (impl_->groups.active) {
    GroupCountSet set(r * r, stop_at, q.cast<double>(), impl_->groups);
    impl_->find(set, q);
    return set.size();
  }
  CountSet set(r * r, stop_at, q.cast<double>(), impl_->data.pts);
  impl_->find(set, q);
  return set.size();
}

}  // namespace slampost::search
