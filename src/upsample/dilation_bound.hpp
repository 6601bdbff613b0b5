#pragma once
// A lower bound on what voxel-grid dilation will make, known before its first pass (issue 48).
#include <cstdint>
#include <vector>

namespace slampost::upsample::detail {

/// The fewest voxels that `passes` dilations of the voxel set `keys` (26-neighbourhood; a key is
/// x * D^2 + y * D + z, sorted and unique) can give. Every voxel of the set's projection onto a
/// plane of two axes, dilated in that plane, has at least 2 * passes + 1 dilated voxels above
/// it along the third axis; the largest of the three planes' counts times that is the bound.
/// Exact for a one-voxel-thick layer parallel to an axis plane. O(n log n) in the keys.
double dilated_voxels_lower_bound(const std::vector<std::uint64_t>& keys, std::uint64_t D,
                                  int passes);

}  // namespace slampost::upsample::detail
