#include "slampost/search/spacing.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/search/kdtree.hpp"

namespace slampost::search {

SpacingStats compute_spacing(const PointCloud& cloud, const Parallel& parallel) {
  SpacingStats s;
  if (cloud.size() < 2) return s;
  KdTree tree(cloud);
  const KnnResult nn = knn_self(tree, 1, {true, parallel});
  std::vector<double> d(cloud.size());
  for (std::size_t i = 0; i < d.size(); ++i) d[i] = std::sqrt(nn.sq_dists[i]);
  s.points = d.size();
  double sum = 0.0;
  for (double x : d) {
    sum += x;
    if (x == 0.0) ++s.zero_distance;
  }
  s.mean = sum / static_cast<double>(d.size());
  s.min = *std::min_element(d.begin(), d.end());
  s.max = *std::max_element(d.begin(), d.end());
  auto mid = d.begin() + static_cast<std::ptrdiff_t>((d.size() - 1) / 2);
  std::nth_element(d.begin(), mid, d.end());
  s.median = *mid;
  return s;
}

Length parse_length(const std::string& text, const char* what) {
  Length l;
  std::string t = text;
  if (!t.empty() && (t.back() == 'x' || t.back() == 'X')) {
    l.relative = true;
    t.pop_back();
  }
  const char* b = t.data();
  const char* e = t.data() + t.size();
  auto [p, ec] = std::from_chars(b, e, l.value);
  if (t.empty() || ec != std::errc() || p != e || !std::isfinite(l.value))
    throw ParameterError(std::string(what) + ": expected a length such as 0.05 or a multiple of the median spacing such as 3x, got '" + text + "'");
  if (l.value < 0) throw ParameterError(std::string(what) + " must be >= 0, got '" + text + "'");
  return l;
}

}  // namespace slampost::search
