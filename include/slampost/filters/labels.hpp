#pragma once
/// @file labels.hpp
/// Scoring outlier removal against ground-truth labels: simulated maps mark their false matches
/// and gross outliers with a per-point attribute ("is_outlier", non-zero = outlier). One
/// implementation for the filter commands, `process` and the sweep.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "slampost/core/point_cloud.hpp"

namespace slampost::filters {

inline constexpr std::string_view kOutlierLabel = "is_outlier";

/// Labelled outliers among `indices` of `cloud` (0 when the cloud has no such attribute).
std::size_t count_labelled(const PointCloud& cloud, std::span<const std::uint32_t> indices,
                           std::string_view attribute = kOutlierLabel);
/// Labelled outliers in the whole cloud.
std::size_t count_labelled(const PointCloud& cloud, std::string_view attribute = kOutlierLabel);

struct LabelScores {
  bool labelled = false;     ///< the cloud carries the attribute (else nothing else is set)
  std::size_t outliers = 0;  ///< labelled outliers in the cloud
  std::size_t removed = 0;   ///< points removed
  std::size_t removed_outliers = 0;
  double precision = 1.0;  ///< removed_outliers / removed (1 when nothing was removed)
  double recall = 1.0;     ///< removed_outliers / outliers (1 when there are none)
};

/// How well removing `removed` (indices of `cloud`) removed the labelled outliers.
LabelScores score_removal(const PointCloud& cloud, std::span<const std::uint32_t> removed,
                          std::string_view attribute = kOutlierLabel);

}  // namespace slampost::filters
