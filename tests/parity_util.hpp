#pragma once
// The PCL parity tests' real scans at test size (issue 50): the two large scans (office1, the mug
// scene: 200,000+ points) are cut to a contiguous tenth; bench/pcl_parity_full runs the same
// tests on the whole scans (SLAMPOST_PARITY_FULL_SCANS).
#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "slampost/core/point_cloud.hpp"
#include "slampost/io/cloud_io.hpp"
#include "test_util.hpp"

namespace slampost::test {

/// The n points nearest the scan's most central point (the point nearest its centroid): a piece
/// of the real surface with the scan's density, noise and edges, rather than a thinned scan.
inline PointCloud central_part(const PointCloud& c, std::size_t n) {
  if (c.size() <= n) return c;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : c.positions) mean += p.cast<double>();
  mean /= static_cast<double>(c.size());
  const auto d2 = [&](const Eigen::Vector3d& q, std::size_t i) {
    return (c.positions[i].cast<double>() - q).squaredNorm();
  };
  std::size_t centre = 0;
  for (std::size_t i = 1; i < c.size(); ++i)
    if (d2(mean, i) < d2(mean, centre)) centre = i;
  const Eigen::Vector3d q = c.positions[centre].cast<double>();
  std::vector<std::pair<double, std::uint32_t>> by_distance(c.size());
  for (std::size_t i = 0; i < c.size(); ++i)
    by_distance[i] = {d2(q, i), static_cast<std::uint32_t>(i)};
  std::nth_element(by_distance.begin(), by_distance.begin() + static_cast<std::ptrdiff_t>(n),
                   by_distance.end());
  std::vector<std::uint32_t> keep;
  for (std::size_t i = 0; i < n; ++i) keep.push_back(by_distance[i].second);
  std::sort(keep.begin(), keep.end());
  return c.select(keep);
}

/// A shared real scan at test size: a tenth of the scans above 100,000 points (all of it in
/// bench/pcl_parity_full).
inline PointCloud parity_scan(const std::string& file) {
  PointCloud c = io::read_cloud(data_file(file)).cloud;
#ifndef SLAMPOST_PARITY_FULL_SCANS
  if (c.size() > 100000) c = central_part(c, c.size() / 10);
#endif
  return c;
}

}  // namespace slampost::test
