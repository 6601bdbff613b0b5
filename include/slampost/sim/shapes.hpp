#pragma once
/// @file shapes.hpp
/// Deterministic samples of analytic surfaces (for tests, benchmarks and the demo).
/// The random generator is core/random.hpp's SplitMix64, so the same seed gives the same cloud
/// on every platform and standard library.
#include <cstdint>

#include "slampost/core/point_cloud.hpp"
#include "slampost/core/random.hpp"

namespace slampost::sim {

enum class Shape { Sphere, Plane, Cube, Planes };

/// The most points (surface points and outliers together) sample_shape makes: 1.2 GB of
/// positions, far above any test or benchmark cloud.
inline constexpr std::size_t kMaxShapePoints = 100'000'000;

struct ShapeParams {
  Shape shape = Shape::Sphere;
  std::size_t points = 10000;     ///< surface (inlier) points
  double size = 1.0;              ///< sphere radius, plane/cube edge length (units)
  double noise = 0.0;             ///< Gaussian noise std along the normal (units)
  double outlier_fraction = 0.0;  ///< extra points uniform in the box grown by 20 %, as a
                                  ///< fraction of `points`
  std::uint64_t seed = 1;
};

/// Returns the cloud; attribute "is_outlier" (uint8) marks the uniform outliers. Cube: points
/// uniform INSIDE the unit cube scaled by size (a volume sample, as in the benchmarks).
/// Planes: three mutually orthogonal walls and a floor, like a room corner.
PointCloud sample_shape(const ShapeParams& params);

}  // namespace slampost::sim
