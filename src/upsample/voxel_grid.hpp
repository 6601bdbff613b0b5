#pragma once
// Internal to src/upsample: PCL's MLSVoxelGrid for voxel-grid dilation (the voxel set of the
// input, dilated pass by pass under the output limit), the nearest input point of a voxel
// corner, and the output limit every MLS method checks (voxel_grid.cpp).
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "slampost/core/point_cloud.hpp"
#include "slampost/search/cell_grid.hpp"
#include "slampost/upsample/mls.hpp"

namespace slampost::upsample::detail {

/// `total` outputs under p.max_output_points: `total`, or with OutputLimit::Cap the limit;
/// OutputLimit::Fail throws ParameterError naming `what`.
std::size_t checked_limit(std::size_t total, const MlsParams& p, const char* what);

/// The voxel set of PCL's MLSVoxelGrid, as sorted keys x*D*D + y*D + z; voxels of `size`
/// metres from `min` (metres).
struct VoxelGrid {
  Eigen::Vector3f min;
  float size;
  std::uint64_t D;
  std::vector<std::uint64_t> keys;

  /// The voxel's minimum corner (metres).
  Eigen::Vector3f corner(std::uint64_t key) const {
    const auto x = static_cast<int>(key / (D * D)), y = static_cast<int>((key % (D * D)) / D),
               z = static_cast<int>(key % D);
    return {static_cast<float>(x) * size + min.x(), static_cast<float>(y) * size + min.y(),
            static_cast<float>(z) * size + min.z()};
  }
};

/// PCL's MLSVoxelGrid of the input, in float as PCL computes it, dilated (r: voxels, iterations
/// done).
void dilated_voxels(const PointCloud& cloud, const MlsParams& p, VoxelGrid& vg, MlsResult& r);

/// Nearest input point to q from the grid's 27-cell block (ties: smaller index); false when the
/// block cannot prove it (the caller then asks the kd-tree).
bool grid_nearest(const search::CellGrid& grid, const Eigen::Vector3f& q, std::uint32_t& best);

}  // namespace slampost::upsample::detail
