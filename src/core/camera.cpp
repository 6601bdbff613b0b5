#include "slampost/core/camera.hpp"

#include <cmath>

namespace slampost {

std::string camera_problem(const PinholeCamera& c) {
  if (!(c.width >= 16 && c.height >= 16 && c.width <= 10000 && c.height <= 10000))
    return "camera size must be 16..10000 pixels";
  if (!(c.fx > 0 && c.fy > 0 && std::isfinite(c.fx) && std::isfinite(c.fy)))
    return "focal lengths must be > 0";
  if (!(std::isfinite(c.cx) && std::isfinite(c.cy))) return "principal point must be finite";
  return {};
}

}  // namespace slampost
