// The lower bound on voxel-grid dilation's voxels that refuses a hopeless run before its first
// pass (issue 48): never above the brute-force dilation, and equal to it for a flat layer.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <set>
#include <tuple>
#include <vector>

#include "../src/upsample/dilation_bound.hpp"

namespace {

using Voxel = std::tuple<std::int64_t, std::int64_t, std::int64_t>;

/// The oracle: every voxel within Chebyshev distance I of a voxel of the set.
std::size_t brute_dilation(const std::vector<Voxel>& set, int I) {
  std::set<Voxel> out;
  for (const auto& [x, y, z] : set)
    for (int dx = -I; dx <= I; ++dx)
      for (int dy = -I; dy <= I; ++dy)
        for (int dz = -I; dz <= I; ++dz) out.insert({x + dx, y + dy, z + dz});
  return out.size();
}

std::vector<std::uint64_t> keys_of(const std::vector<Voxel>& set, std::uint64_t D) {
  std::vector<std::uint64_t> keys;
  for (const auto& [x, y, z] : set)
    keys.push_back(static_cast<std::uint64_t>(x) * D * D + static_cast<std::uint64_t>(y) * D +
                   static_cast<std::uint64_t>(z));
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  return keys;
}

}  // namespace

TEST(DilationBound, NeverAboveTheDilationAndExactForAFlatLayer) {
  using slampost::upsample::detail::dilated_voxels_lower_bound;
  const std::uint64_t D = 64;
  std::mt19937 rng(7);
  for (int trial = 0; trial < 40; ++trial) {
    std::uniform_int_distribution<int> at(10, 10 + 2 + trial % 12), count(1, 30);
    std::vector<Voxel> set;
    const int n = count(rng);
    for (int i = 0; i < n; ++i) set.emplace_back(at(rng), at(rng), at(rng));
    const auto keys = keys_of(set, D);
    for (int I : {0, 1, 2, 4}) {
      const double bound = dilated_voxels_lower_bound(keys, D, I);
      const auto truth = static_cast<double>(brute_dilation(set, I));
      EXPECT_LE(bound, truth) << "trial " << trial << ", I " << I;
      EXPECT_GE(bound, (2.0 * I + 1) * (2.0 * I + 1) * (2.0 * I + 1)) << trial;
    }
  }
  // A layer z = 20 with holes: its dilation is the layer's 2D dilation times 2I + 1.
  std::vector<Voxel> layer;
  for (int x = 10; x < 30; ++x)
    for (int y = 12; y < 25; ++y)
      if ((x * 7 + y * 3) % 5 != 0) layer.emplace_back(x, y, 20);
  const auto keys = keys_of(layer, D);
  for (int I : {1, 3, 6})
    EXPECT_EQ(dilated_voxels_lower_bound(keys, D, I), static_cast<double>(brute_dilation(layer, I)))
        << I;
}
