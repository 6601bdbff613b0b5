#include "slampost/core/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "slampost/core/error.hpp"

namespace slampost {

void Trajectory::push_back(double stamp, const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  stamps.push_back(stamp);
  push_back(p, q);
}

void Trajectory::push_back(const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  positions.push_back(p);
  orientations.push_back(q.normalized());
}

void Trajectory::validate() const {
  if (orientations.size() != positions.size())
    throw InputError("trajectory: " + std::to_string(orientations.size()) + " orientations for " +
                     std::to_string(positions.size()) + " positions");
  if (!stamps.empty() && stamps.size() != positions.size())
    throw InputError("trajectory: " + std::to_string(stamps.size()) + " stamps for " +
                     std::to_string(positions.size()) + " positions");
}

double Trajectory::path_length() const {
  double len = 0.0;
  for (std::size_t i = 1; i < positions.size(); ++i)
    len += (positions[i] - positions[i - 1]).norm();
  return len;
}

double record_gap(const Trajectory& path) {
  if (!path.has_stamps() || path.size() < 3) return std::numeric_limits<double>::infinity();
  std::vector<double> dt(path.size() - 1);
  for (std::size_t i = 0; i + 1 < path.size(); ++i) dt[i] = path.stamps[i + 1] - path.stamps[i];
  std::nth_element(dt.begin(), dt.begin() + static_cast<std::ptrdiff_t>(dt.size() / 2), dt.end());
  const double median = dt[dt.size() / 2];
  return median > 0 ? 10.0 * median : std::numeric_limits<double>::infinity();
}

void for_each_path_sample(const Trajectory& path, double max_gap, double step,
                          const std::function<void(const Eigen::Vector3d&)>& f) {
  for (std::size_t i = 0; i < path.size(); ++i) {
    f(path.positions[i]);
    if (i + 1 == path.size()) break;
    if (path.has_stamps() && path.stamps[i + 1] - path.stamps[i] > max_gap) continue;
    const Eigen::Vector3d d = path.positions[i + 1] - path.positions[i];
    const auto m = static_cast<std::size_t>(std::ceil(d.norm() / step));
    for (std::size_t s = 1; s < m; ++s)
      f(path.positions[i] + d * (static_cast<double>(s) / static_cast<double>(m)));
  }
}

}  // namespace slampost
