#include "dilation_bound.hpp"

#include <algorithm>
#include <array>
#include <iterator>
#include <map>
#include <utility>

namespace slampost::upsample::detail {
namespace {

/// The area of the union of the squares of side w = 2I + 1 centred on the points (u, v): a sweep
/// along u keeps the v of the points within I of the column and the length of the union of
/// their intervals, (w + the sum over neighbouring v of min(gap, w)).
double dilated_area(std::vector<std::pair<std::int64_t, std::int64_t>>& uv, std::int64_t I) {
  std::sort(uv.begin(), uv.end());
  uv.erase(std::unique(uv.begin(), uv.end()), uv.end());
  const std::int64_t w = 2 * I + 1;
  // (column, +1 insert / -1 erase, v): a point enters at u - I and leaves after u + I.
  std::vector<std::array<std::int64_t, 3>> events;
  events.reserve(2 * uv.size());
  for (const auto& [u, v] : uv) {
    events.push_back({u - I, 1, v});
    events.push_back({u + I + 1, -1, v});
  }
  std::sort(events.begin(), events.end());
  std::map<std::int64_t, int> active;  // v -> how many active points have it
  std::int64_t gaps = 0;               // sum of min(gap, w) over neighbouring active v
  const auto gap = [w](std::int64_t a, std::int64_t b) { return std::min(b - a, w); };
  double area = 0;
  for (std::size_t e = 0; e < events.size();) {
    const std::int64_t col = events[e][0];
    for (; e < events.size() && events[e][0] == col; ++e) {
      const std::int64_t v = events[e][2];
      if (events[e][1] > 0) {
        const auto [it, fresh] = active.emplace(v, 1);
        if (!fresh) {
          ++it->second;
          continue;
        }
        const bool has_prev = it != active.begin(), has_next = std::next(it) != active.end();
        if (has_prev && has_next) gaps -= gap(std::prev(it)->first, std::next(it)->first);
        if (has_prev) gaps += gap(std::prev(it)->first, v);
        if (has_next) gaps += gap(v, std::next(it)->first);
      } else {
        auto it = active.find(v);
        if (--it->second > 0) continue;
        const bool has_prev = it != active.begin(), has_next = std::next(it) != active.end();
        if (has_prev) gaps -= gap(std::prev(it)->first, v);
        if (has_next) gaps -= gap(v, std::next(it)->first);
        if (has_prev && has_next) gaps += gap(std::prev(it)->first, std::next(it)->first);
        active.erase(it);
      }
    }
    if (e < events.size() && !active.empty())
      area += static_cast<double>(w + gaps) * static_cast<double>(events[e][0] - col);
  }
  return area;
}

}  // namespace

double dilated_voxels_lower_bound(const std::vector<std::uint64_t>& keys, std::uint64_t D,
                                  int passes) {
  if (keys.empty() || passes <= 0) return static_cast<double>(keys.size());
  constexpr std::array<std::pair<int, int>, 3> planes{{{0, 1}, {0, 2}, {1, 2}}};
  std::vector<std::pair<std::int64_t, std::int64_t>> uv(keys.size());
  double best = 0;
  for (const auto& [a, b] : planes) {
    for (std::size_t i = 0; i < keys.size(); ++i) {
      const std::array<std::uint64_t, 3> c{keys[i] / (D * D), keys[i] / D % D, keys[i] % D};
      uv[i] = {static_cast<std::int64_t>(c[static_cast<std::size_t>(a)]),
               static_cast<std::int64_t>(c[static_cast<std::size_t>(b)])};
    }
    best = std::max(best, dilated_area(uv, passes));
    uv.resize(keys.size());
  }
  return best * (2.0 * passes + 1.0);
}

}  // namespace slampost::upsample::detail
