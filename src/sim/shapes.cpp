#include "slampost/sim/shapes.hpp"

#include <cmath>
#include <numbers>

#include "slampost/core/error.hpp"

namespace slampost::sim {

PointCloud sample_shape(const ShapeParams& p) {
  if (!(p.size > 0) || !std::isfinite(p.size)) throw ParameterError("shape size must be > 0");
  if (!(p.noise >= 0) || !std::isfinite(p.noise)) throw ParameterError("noise must be >= 0");
  if (!(p.outlier_fraction >= 0) || p.outlier_fraction > 10)
    throw ParameterError("outlier fraction must be in [0, 10]");
  const double total = static_cast<double>(p.points) * (1.0 + p.outlier_fraction);
  if (total > static_cast<double>(kMaxShapePoints))
    throw ParameterError(
        "the shape would have " + std::to_string(static_cast<unsigned long long>(total)) +
        " points (surface points times 1 + the outlier fraction), more than the limit of " +
        std::to_string(kMaxShapePoints));
  Rng rng(p.seed);
  PointCloud c;
  const auto n_out =
      static_cast<std::size_t>(std::llround(p.outlier_fraction * static_cast<double>(p.points)));
  c.positions.reserve(p.points + n_out);
  Eigen::Vector3d lo, hi;
  for (std::size_t i = 0; i < p.points; ++i) {
    Eigen::Vector3d x = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
    switch (p.shape) {
      case Shape::Sphere: {
        Eigen::Vector3d g(rng.normal(), rng.normal(), rng.normal());
        while (g.norm() < 1e-12) g = {rng.normal(), rng.normal(), rng.normal()};
        n = g.normalized();
        x = n * p.size;
        break;
      }
      case Shape::Plane:
        x = {(rng.uniform() - 0.5) * p.size, (rng.uniform() - 0.5) * p.size, 0.0};
        n = {0, 0, 1};
        break;
      case Shape::Cube:
        x = {rng.uniform() * p.size, rng.uniform() * p.size, rng.uniform() * p.size};
        n = {0, 0, 0};
        break;
      case Shape::Planes: {
        const double u = rng.uniform() * p.size, v = rng.uniform() * p.size;
        const int face = static_cast<int>(rng.uniform() * 3.0);
        if (face == 0) {
          x = {u, v, 0};
          n = {0, 0, 1};
        } else if (face == 1) {
          x = {u, 0, v};
          n = {0, 1, 0};
        } else {
          x = {0, u, v};
          n = {1, 0, 0};
        }
        break;
      }
    }
    if (p.noise > 0) x += n * (rng.normal() * p.noise);
    c.positions.push_back(x.cast<float>());
  }
  switch (p.shape) {
    case Shape::Sphere:
      lo = Eigen::Vector3d::Constant(-p.size);
      hi = Eigen::Vector3d::Constant(p.size);
      break;
    case Shape::Plane:
      lo = {-p.size / 2, -p.size / 2, -p.size / 10};
      hi = {p.size / 2, p.size / 2, p.size / 10};
      break;
    default:
      lo = Eigen::Vector3d::Zero();
      hi = Eigen::Vector3d::Constant(p.size);
      break;
  }
  const Eigen::Vector3d pad = (hi - lo) * 0.1;
  lo -= pad;
  hi += pad;
  for (std::size_t i = 0; i < n_out; ++i) {
    const Eigen::Vector3d u(rng.uniform(), rng.uniform(), rng.uniform());
    c.positions.push_back((lo + u.cwiseProduct(hi - lo)).cast<float>());
  }
  Attribute& a = c.add_attribute("is_outlier", ScalarType::UInt8, 0.0);
  for (std::size_t i = p.points; i < c.size(); ++i) a.values[i] = 1.0;
  return c;
}

}  // namespace slampost::sim
