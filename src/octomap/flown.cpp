// The cells of a robot's body along its flown path (occupancy.hpp, flown_body_cells).
#include <algorithm>
#include <cmath>

#include "slampost/octomap/occupancy.hpp"

namespace slampost::octo {

CellKeys flown_body_cells(const Trajectory& path, const RobotModel& robot, double res) {
  CellKeys out;
  if (path.empty() || !(res > 0)) return out;
  const double r = robot.radius, r2 = r * r;
  const bool ground = robot.type == RobotType::Ground;
  const std::array<int, 2> axes = plane_axes(robot.up);
  const int u = axes[0], v = axes[1];  // not a structured binding: clang 14 cannot capture one
  // liboctomap: key k holds [(k - 2^15) res, (k - 2^15 + 1) res).
  auto key_of = [res](double x) { return static_cast<long>(std::floor(x / res)) + 32768; };
  auto centre = [res](long k) { return (static_cast<double>(k) - 32768.0 + 0.5) * res; };
  auto add = [&](long x, long y, long z) {
    if (x < 0 || y < 0 || z < 0 || x > 65535 || y > 65535 || z > 65535) return;
    out.push_back({static_cast<std::uint16_t>(x), static_cast<std::uint16_t>(y),
                   static_cast<std::uint16_t>(z)});
  };
  const double step = std::max(res / 2, r / 4);
  for_each_path_sample(path, record_gap(path), step, [&](const Eigen::Vector3d& p) {
    Eigen::Vector3d lo, hi;
    body_box(p, robot, lo, hi);
    long klo[3], khi[3];
    // One key wider: a cell whose cube only touches the body's closed top is in its band.
    for (int a = 0; a < 3; ++a) klo[a] = key_of(lo[a]) - 1, khi[a] = key_of(hi[a]) + 1;
    const double ground_h = height_of(p, robot.up) - robot.camera_height;
    const double eps = 1e-6 * res;
    if (!ground) add(key_of(p[0]), key_of(p[1]), key_of(p[2]));
    for (long x = klo[0]; x <= khi[0]; ++x)
      for (long y = klo[1]; y <= khi[1]; ++y)
        for (long z = klo[2]; z <= khi[2]; ++z) {
          const Eigen::Vector3d c(centre(x), centre(y), centre(z));
          if (ground) {
            const double du = c[u] - p[u], dv = c[v] - p[v], h = height_of(c, robot.up);
            if (du * du + dv * dv > r2) continue;
            if (!(h + res / 2 > ground_h + robot.step + eps &&
                  h - res / 2 <= ground_h + robot.height + eps))
              continue;
          } else if ((c - p).squaredNorm() > r2) {
            continue;
          }
          add(x, y, z);
        }
  });
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace slampost::octo
