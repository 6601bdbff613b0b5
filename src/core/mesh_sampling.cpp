// Area-uniform samples of a triangle mesh's surface (the evaluation's mesh references, the
// surface upsampler's output).
#include "slampost/core/mesh_sampling.hpp"

#include <Eigen/Geometry>

#include "slampost/core/random.hpp"

namespace slampost {

std::vector<Eigen::Vector3f> sample_mesh_surface(const TriangleMesh& m, double spacing,
                                                 std::size_t max_samples) {
  double area = 0;
  std::vector<double> areas(m.triangles.size());
  for (std::size_t i = 0; i < m.triangles.size(); ++i) {
    const auto& t = m.triangles[i];
    const Eigen::Vector3d a = m.vertices.positions[t[0]].cast<double>(),
                          b = m.vertices.positions[t[1]].cast<double>(),
                          c = m.vertices.positions[t[2]].cast<double>();
    areas[i] = 0.5 * (b - a).cross(c - a).norm();
    area += areas[i];
  }
  double per_area = 1.0 / (spacing * spacing);
  if (area * per_area > static_cast<double>(max_samples))
    per_area = static_cast<double>(max_samples) / area;
  Rng rng(12345);
  std::vector<Eigen::Vector3f> out;
  double carry = 0;
  for (std::size_t i = 0; i < m.triangles.size(); ++i) {
    carry += areas[i] * per_area;
    const auto k = static_cast<std::size_t>(carry);
    carry -= static_cast<double>(k);
    const auto& t = m.triangles[i];
    const Eigen::Vector3d a = m.vertices.positions[t[0]].cast<double>(),
                          b = m.vertices.positions[t[1]].cast<double>(),
                          c = m.vertices.positions[t[2]].cast<double>();
    for (std::size_t j = 0; j < k; ++j) {
      double u = rng.uniform(), w = rng.uniform();
      if (u + w > 1) {
        u = 1 - u;
        w = 1 - w;
      }
      out.push_back((a + u * (b - a) + w * (c - a)).cast<float>());
    }
  }
  for (const auto& p : m.vertices.positions) out.push_back(p);  // vertices too: corners count
  return out;
}

}  // namespace slampost
