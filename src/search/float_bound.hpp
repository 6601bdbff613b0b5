#pragma once
/// @file float_bound.hpp
/// Internal: the float pruning bound of the exact k-NN searches over nanoflann (search::KdTree
/// and the statistical filter's fallback), which prune and pre-filter in float but accept on
/// exact double distances.
#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <limits>

namespace slampost::search::detail {

/// A float bound that no float squared distance of a point at exact squared distance <= d2
/// exceeds. A float distance computed by nanoflann is within a relative 5 * 2^-24 of the exact
/// one (all terms are positive), and its pruning bounds within a few ulps more: 1e-5 relative
/// covers both. Below float's normal range (squared distances under 1e-38, coordinates
/// differing by under 1e-19) float rounding is absolute, not relative: the bound never drops
/// below 1e-38, so there every candidate goes to the exact test. Infinity stays infinity.
inline float widen_float_bound(double d2) {
  // The next float up: for a float >= 0 (never NaN here), its bit pattern plus one (the
  // largest finite float becomes infinity; infinity stays). Equal to std::nextafter toward
  // infinity, without the library call.
  const float f = static_cast<float>(d2 * (1.0 + 1e-5));
  const float up = f == std::numeric_limits<float>::infinity() ? f : std::bit_cast<float>(std::bit_cast<std::uint32_t>(f) + 1u);
  return std::max(up, 1e-38f);
}

}  // namespace slampost::search::detail
