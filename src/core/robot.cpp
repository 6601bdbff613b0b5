#include "slampost/core/robot.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "slampost/core/error.hpp"

namespace slampost {

namespace {
constexpr std::array<std::string_view, 6> kAxisNames = {"+x", "-x", "+y", "-y", "+z", "-z"};
}

std::string_view to_string(UpAxis a) {
  return kAxisNames[static_cast<int>(a)];
}

UpAxis up_axis_from_string(std::string_view s) {
  for (std::size_t i = 0; i < kAxisNames.size(); ++i)
    if (s == kAxisNames[i] || (i % 2 == 0 && s == kAxisNames[i].substr(1)))
      return static_cast<UpAxis>(i);
  throw ParameterError("unknown up axis '" + std::string(s) +
                       "' (allowed: +x, -x, +y, -y, +z, -z)");
}

int up_index(UpAxis a) {
  return static_cast<int>(a) / 2;
}

double up_sign(UpAxis a) {
  return static_cast<int>(a) % 2 ? -1.0 : 1.0;
}

double height_of(const Eigen::Vector3d& p, UpAxis a) {
  return up_sign(a) * p[up_index(a)];
}

std::array<int, 2> plane_axes(UpAxis a) {
  switch (a) {
    case UpAxis::PosX:
      return {1, 2};
    case UpAxis::NegX:
      return {2, 1};
    case UpAxis::PosY:
      return {2, 0};
    case UpAxis::NegY:
      return {0, 2};
    case UpAxis::PosZ:
      return {0, 1};
    case UpAxis::NegZ:
      return {1, 0};
  }
  return {0, 1};
}

std::string_view to_string(RobotType t) {
  return t == RobotType::Aerial ? "aerial" : "ground";
}

RobotType robot_type_from_string(std::string_view s) {
  if (s == "aerial") return RobotType::Aerial;
  if (s == "ground") return RobotType::Ground;
  throw ParameterError("unknown robot type '" + std::string(s) + "' (allowed: aerial, ground)");
}

void validate(const RobotModel& r) {
  auto length = [](double v, const char* name) {
    if (!(v >= 0) || !std::isfinite(v))
      throw ParameterError(std::string("robot ") + name + " must be a finite length >= 0 (got " +
                           std::to_string(v) + ")");
  };
  length(r.radius, "radius");
  if (r.type == RobotType::Aerial) return;
  length(r.height, "height");
  length(r.camera_height, "camera height");
  length(r.step, "step");
  if (!(r.camera_height > 0))
    throw ParameterError(
        "a ground robot needs its camera height above the ground (--camera-height, "
        "robot.camera_height; e.g. --camera-height 1.65 for KITTI's cameras): the ground under "
        "the trajectory is found from it");
  if (!(r.height > r.step))
    throw ParameterError("a ground robot's height (" + std::to_string(r.height) +
                         ") must be above its step height (" + std::to_string(r.step) +
                         "): give --robot-height " + std::to_string(2 * r.step) +
                         " (robot.height) or a lower --step");
}

bool cube_touches_body(const Eigen::Vector3d& c, double size, const Eigen::Vector3d& p,
                       const RobotModel& r) {
  const double h = size / 2.0;
  auto gap = [&](int a) { return std::max(0.0, std::abs(p[a] - c[a]) - h); };
  if (r.type == RobotType::Aerial) {
    const double d2 = gap(0) * gap(0) + gap(1) * gap(1) + gap(2) * gap(2);
    return d2 <= r.radius * r.radius;
  }
  const double ground = height_of(p, r.up) - r.camera_height;
  const double ch = height_of(c, r.up), eps = 1e-6 * size;
  if (!(ch + h > ground + r.step + eps && ch - h <= ground + r.height + eps)) return false;
  const auto [u, v] = plane_axes(r.up);
  return gap(u) * gap(u) + gap(v) * gap(v) <= r.radius * r.radius;
}

void body_box(const Eigen::Vector3d& p, const RobotModel& r, Eigen::Vector3d& lo,
              Eigen::Vector3d& hi) {
  lo = p - Eigen::Vector3d::Constant(r.radius);
  hi = p + Eigen::Vector3d::Constant(r.radius);
  if (r.type == RobotType::Ground) {
    const int k = up_index(r.up);
    const double s = up_sign(r.up);
    const double ground = height_of(p, r.up) - r.camera_height;
    const double a = s * (ground + r.step), b = s * (ground + r.height);
    lo[k] = std::min(a, b);
    hi[k] = std::max(a, b);
  }
}

}  // namespace slampost
