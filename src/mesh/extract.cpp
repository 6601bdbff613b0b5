// The surface between free and solid cells, and its clean-up.
#include <algorithm>
#include <numeric>

#include "detail.hpp"

namespace slampost::mesh::detail {
namespace {

std::uint32_t find(std::vector<std::uint32_t>& parent, std::uint32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

/// Face i of t, its normal turned towards t's vertex i when `inwards`, else away from it.
std::array<std::uint32_t, 3> oriented(const Tetrahedra& d, std::size_t t, std::size_t i,
                                      bool inwards) {
  std::array<std::uint32_t, 3> f{};
  std::size_t k = 0;
  for (std::size_t j = 0; j < 4; ++j)
    if (j != i) f[k++] = d.vertex[t][j];
  const Eigen::Vector3d& a = d.points[f[0]];
  const Eigen::Vector3d nrm = (d.points[f[1]] - a).cross(d.points[f[2]] - a);
  const bool towards = nrm.dot(d.points[d.vertex[t][i]] - a) > 0;
  if (towards != inwards) std::swap(f[1], f[2]);
  return f;
}

}  // namespace

void extract_surface(const Tetrahedra& d, const std::vector<std::uint8_t>& free,
                     const std::vector<Eigen::Vector3f>& positions, std::size_t min_component_faces,
                     RayMeshResult& r) {
  std::vector<std::array<std::uint32_t, 3>> faces;
  for (std::size_t t = 0; t < d.tets(); ++t)
    for (std::size_t i = 0; i < 4; ++i) {
      const std::uint32_t u = d.neighbor[t][i];
      if (free[t] && !free[u])
        faces.push_back(oriented(d, t, i, true));
      else if (!free[t] && free[u] && d.is_outside(u))
        faces.push_back(oriented(d, t, i, false));
    }
  r.counts.faces_cut = faces.size();
  // Over-long triangles (squared lengths against max_edge^2).
  if (r.max_edge > 0) {
    const double m2 = r.max_edge * r.max_edge;
    const auto keep =
        std::remove_if(faces.begin(), faces.end(), [&](const std::array<std::uint32_t, 3>& f) {
          for (std::size_t k = 0; k < 3; ++k)
            if ((positions[f[k]] - positions[f[(k + 1) % 3]]).cast<double>().squaredNorm() > m2)
              return true;
          return false;
        });
    r.counts.removed_long = static_cast<std::size_t>(faces.end() - keep);
    faces.erase(keep, faces.end());
  }
  // Components sharing vertices; the small ones removed.
  std::vector<std::uint32_t> parent(positions.size());
  std::iota(parent.begin(), parent.end(), 0u);
  for (const auto& f : faces) {
    const std::uint32_t a = find(parent, f[0]);
    for (std::size_t k = 1; k < 3; ++k) {
      const std::uint32_t b = find(parent, f[k]);
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  std::vector<std::uint32_t> size(positions.size(), 0);
  for (const auto& f : faces) ++size[find(parent, f[0])];
  const auto small =
      std::remove_if(faces.begin(), faces.end(), [&](const std::array<std::uint32_t, 3>& f) {
        return size[find(parent, f[0])] < min_component_faces;
      });
  r.counts.removed_small = static_cast<std::size_t>(faces.end() - small);
  faces.erase(small, faces.end());
  for (std::size_t i = 0; i < positions.size(); ++i)
    r.counts.components += find(parent, static_cast<std::uint32_t>(i)) == i &&
                           size[i] >= std::max<std::size_t>(min_component_faces, 1);
  // The used vertices, in index order.
  std::vector<std::uint32_t> index(positions.size(), UINT32_MAX);
  for (const auto& f : faces)
    for (const std::uint32_t v : f) index[v] = 0;
  for (std::size_t i = 0; i < positions.size(); ++i)
    if (index[i] == 0) {
      index[i] = static_cast<std::uint32_t>(r.vertices.size());
      r.vertices.push_back(positions[i]);
    }
  for (auto& f : faces)
    for (auto& v : f) v = index[v];
  r.faces = std::move(faces);
}

}  // namespace slampost::mesh::detail
