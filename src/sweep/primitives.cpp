// The sweep's shared-computation primitives: one k-NN pass for every h of the statistical
// filter and one radius pass for every (r, b) of the radius filter (both from filters), and the
// hashes that group equal index sets and clouds.
#include <vector>

#include "common.hpp"
#include "slampost/filters/outlier.hpp"
#include "slampost/sweep/sweep.hpp"

namespace slampost::pipeline {

using detail::Clock;
using detail::fnv;
using detail::kFnvBasis;
using detail::since;

StatisticalSweep statistical_sweep(const PointCloud& cloud, const StatisticalSweepParams& p) {
  const auto t0 = Clock::now();
  filters::StatisticalScoreParams sp;
  sp.k = p.k;
  sp.parallel = p.parallel;
  // One k-NN pass: the mean distances, their mean and standard deviation do not depend on h.
  StatisticalSweep s;
  static_cast<filters::StatisticalScores&>(s) = filters::statistical_scores(cloud, sp);
  s.k = p.k;
  s.seconds = since(t0);
  return s;
}

RadiusSweep radius_sweep(const PointCloud& cloud, const RadiusSweepParams& p) {
  const auto t0 = Clock::now();
  filters::RadiusNeighborParams rp;
  rp.max_radius = p.max_radius;
  rp.max_neighbors = p.max_neighbors;
  rp.parallel = p.parallel;
  RadiusSweep s;
  static_cast<filters::RadiusNeighbors&>(s) = filters::radius_neighbors(cloud, rp);
  s.seconds = since(t0);
  return s;
}

std::uint64_t index_set_hash(const std::vector<std::uint32_t>& kept) {
  const std::uint64_t n = kept.size();
  std::uint64_t h = fnv(kFnvBasis, &n, sizeof n);
  return fnv(h, kept.data(), kept.size() * sizeof(std::uint32_t));
}

std::uint64_t cloud_hash(const PointCloud& cloud) {
  const std::uint64_t n = cloud.size();
  std::uint64_t h = fnv(kFnvBasis, &n, sizeof n);
  return fnv(h, cloud.positions.data(), cloud.positions.size() * sizeof(Eigen::Vector3f));
}

}  // namespace slampost::pipeline
