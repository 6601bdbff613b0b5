#pragma once
// Internal to src/metrics: the median by selection.
#include <algorithm>
#include <cstddef>
#include <vector>

namespace slampost::metrics::detail {

/// The median (the mean of the two middle values, in double, for an even count; 0 for none), by
/// selection: the same value a full sort gives.
template <class T>
double median_of(std::vector<T> v) {
  if (v.empty()) return 0;
  const std::size_t n = v.size();
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (n % 2) return *mid;
  const double upper = *mid;
  const double lower = *std::max_element(v.begin(), mid);
  return 0.5 * (lower + upper);
}

}  // namespace slampost::metrics::detail
