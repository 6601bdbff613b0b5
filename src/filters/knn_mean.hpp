#pragma once
// Internal to src/filters: the statistical filter's k-NN pass (knn_mean.cpp).
#include <cstddef>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::filters::detail {

/// Per point, the mean distance to its k nearest other points (the point itself excluded; exact
/// duplicates count at distance 0), exactly as a kd-tree k-NN would give it: a grid pass where
/// the cell's block proves the neighbours, a kd-tree for the rest. The same values for any
/// thread count.
std::vector<double> mean_knn_distances(const PointCloud& cloud, std::size_t k,
                                       const Parallel& par);

}  // namespace slampost::filters::detail
