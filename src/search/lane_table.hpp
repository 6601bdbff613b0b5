#pragma once
/// @file lane_table.hpp
/// Internal: SIMD stream compaction for the grid kernels (statistical filter, MLS gather).
/// After a 4-lane SSE2 comparison, the movemask indexes this table: the passing lanes' offsets
/// packed first, and how many there are. A kernel then stores base + lane[mask] (4 indices, the
/// unused ones past the count) and advances by count[mask], without a branch.
#include <cstddef>
#include <cstdint>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace slampost::search::detail {

struct LaneTable {
  alignas(16) std::uint32_t lane[16][4];
  std::uint8_t count[16];
};

inline constexpr LaneTable kLanes = [] {
  LaneTable t{};
  for (int mask = 0; mask < 16; ++mask) {
    int c = 0;
    for (int b = 0; b < 4; ++b)
      if (mask & (1 << b)) t.lane[mask][c++] = static_cast<std::uint32_t>(b);
    t.count[mask] = static_cast<std::uint8_t>(c);
  }
  return t;
}();

#if defined(__SSE2__)
/// Appends base + (the lanes set in mask) to out + count, ascending; returns the new count.
/// Writes 4 slots: out must have room for count + 4.
inline std::size_t append_lanes(std::uint32_t* out, std::size_t count, std::uint32_t base,
                                int mask) {
  const __m128i idx =
      _mm_add_epi32(_mm_set1_epi32(static_cast<int>(base)),
                    _mm_load_si128(reinterpret_cast<const __m128i*>(kLanes.lane[mask])));
  _mm_storeu_si128(reinterpret_cast<__m128i*>(out + count), idx);
  return count + kLanes.count[mask];
}
#endif

}  // namespace slampost::search::detail
