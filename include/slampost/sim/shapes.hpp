#pragma once
/// @file shapes.hpp
/// Deterministic samples of analytic surfaces (for tests, benchmarks and the demo).
/// The random generator is SplitMix64/xoshiro-style and fully specified here, so the same seed
/// gives the same cloud on every platform and standard library.
#include <cstdint>

#include "slampost/core/point_cloud.hpp"

namespace slampost::sim {

enum class Shape { Sphere, Plane, Cube, Planes };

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

/// A small counter-based RNG (SplitMix64) with uniform and normal draws.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : s_(seed) {}
  std::uint64_t next() {
    std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  /// Standard normal (Box-Muller, one value per call).
  double normal();

 private:
  std::uint64_t s_;
};

}  // namespace slampost::sim
