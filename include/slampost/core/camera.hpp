#pragma once
/// @file camera.hpp
/// A pinhole camera in pixels, without distortion. Pixel (i, j) covers u in [i, i + 1) and v in
/// [j, j + 1), so its centre is (i + 0.5, j + 0.5); a point x in the camera frame (x right,
/// y down, z forward, as in ORB-SLAM and OpenCV) projects to u = fx x / z + cx, v = fy y / z + cy.
/// Poses are camera -> world, as in TUM trajectory files.
#include <string>

namespace slampost {

struct PinholeCamera {
  int width = 640, height = 480;                          ///< pixels
  double fx = 520.9, fy = 521.0, cx = 325.1, cy = 249.7;  ///< pixels (TUM freiburg2 defaults)
  bool operator==(const PinholeCamera&) const = default;
};

/// An empty string when the camera is usable (16..10000 pixels either way, finite focal lengths
/// > 0, a finite principal point), else what is wrong, in words.
std::string camera_problem(const PinholeCamera& c);

}  // namespace slampost
