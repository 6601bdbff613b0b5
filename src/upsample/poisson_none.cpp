// A build without Open3D: the surface upsampler says so instead of running.
#include "poisson.hpp"
#include "slampost/core/error.hpp"

namespace slampost::upsample::detail {

bool poisson_available() {
  return false;
}

PoissonMesh poisson(const std::vector<Eigen::Vector3d>&, std::span<const Eigen::Vector3d>, int, int,
                    double) {
  throw ParameterError(
      "the surface upsampler needs Open3D's Poisson reconstruction: this build was configured "
      "without Open3D (apt-get install libopen3d-dev, then re-run cmake)");
}

}  // namespace slampost::upsample::detail
