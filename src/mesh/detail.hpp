#pragma once
// Internals of the ray-cut mesh (include/slampost/mesh/mesh.hpp): the tetrahedralisation, the
// rays' votes and the cut.
#include <Eigen/Core>
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/mesh/mesh.hpp"

namespace slampost::mesh::detail {

/// Delaunay tetrahedra of `points`. Cells 0..tets()-1 are the tetrahedra; cells tets() ..
/// tets() + outside.size() - 1 are outside cells, one behind each convex-hull facet (the
/// "infinite" cells of CGAL, each adjacent to its one tetrahedron only).
struct Tetrahedra {
  std::vector<Eigen::Vector3d> points;               ///< the input, centred (double)
  std::vector<std::array<std::uint32_t, 4>> vertex;  ///< point indices
  /// Cell across the face opposite vertex i (a tetrahedron or an outside cell).
  std::vector<std::array<std::uint32_t, 4>> neighbor;
  /// The face index in that neighbour's list that leads back (0 for outside cells).
  std::vector<std::array<std::uint8_t, 4>> back;
  /// Per outside cell: tetrahedron * 4 + face it is behind.
  std::vector<std::uint32_t> outside;
  /// Tetrahedra incident to each point (CSR).
  std::vector<std::uint32_t> incident_offsets, incident;

  std::size_t tets() const { return vertex.size(); }
  std::size_t cells() const { return vertex.size() + outside.size(); }
  bool is_outside(std::uint32_t cell) const { return cell >= vertex.size(); }
};

/// Qhull's Delaunay ('d Qbb Qt Qz', reentrant libqhull_r) of the points. Throws InputError
/// ("mesh: ...") when Qhull fails (coplanar points, precision).
Tetrahedra delaunay(std::vector<Eigen::Vector3d> points);

/// The rays' votes, as integer counts (the same for any order of the rays).
struct Votes {
  /// Rays that crossed from tetrahedron t through its face i (index t * 4 + i).
  std::vector<std::atomic<std::uint32_t>> facet;
  /// Rays that crossed from each outside cell into its tetrahedron.
  std::vector<std::atomic<std::uint32_t>> outside;
  /// Rays that started in each cell (the camera's cell) / whose behind-point walk ended in it.
  std::vector<std::atomic<std::uint32_t>> source, sink;
  std::atomic<std::size_t> lost{0};
  explicit Votes(const Tetrahedra& d);
};

/// One ray: from point `point` (an index into d.points) to camera position `camera`, its solid
/// vote `behind` (map units) beyond the point.
void cast_ray(const Tetrahedra& d, std::uint32_t point, const Eigen::Vector3d& camera,
              double behind, Votes& v);

/// Per cell: free (1) or solid (0), by the minimum s-t cut of Labatut's graph.
std::vector<std::uint8_t> cut(const Tetrahedra& d, const Votes& v, double quality_weight,
                              double unseen_weight);

/// The triangles between free and solid cells, oriented out of the solid side, then those with
/// an edge over r.max_edge and the components under min_component_faces removed; fills
/// r.vertices (the used `positions`, in index order), r.faces and their counts.
void extract_surface(const Tetrahedra& d, const std::vector<std::uint8_t>& free,
                     const std::vector<Eigen::Vector3f>& positions, std::size_t min_component_faces,
                     RayMeshResult& r);

}  // namespace slampost::mesh::detail
