#pragma once
/// @file mesh.hpp
/// A surface mesh cut from the map's Delaunay tetrahedra by the cameras' rays (Labatut, Pons and
/// Keriven 2009): the points are tetrahedralised (Qhull), every keyframe -> point ray votes the
/// tetrahedra it crosses free and the one just behind the point solid, a minimum s-t cut
/// (Boost.Graph's Boykov-Kolmogorov max-flow) labels every tetrahedron free or solid, and the
/// triangles between free and solid tetrahedra are the surface (docs/MESH.md).
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"
#include "slampost/search/spacing.hpp"

namespace slampost::mesh {

/// The keyframes each point was observed from (CSR: point i's are keyframes[offsets[i] ..
/// offsets[i + 1]), indices into the keyframe trajectory). Empty: taken from the cloud, as the
/// visibility filter does (its "keyframes" list, else its "first_keyframe" attribute, else the
/// nearest keyframe position).
struct Observations {
  std::span<const std::uint32_t> offsets;
  std::span<const std::uint32_t> keyframes;
};

/// Parameters. Lengths are search::Length: absolute (map units) or relative ("2x": times the
/// median spacing of the map's distinct points, plain not squared distances). Vote weights are
/// in units of one ray's free-space vote (1).
struct RayMeshParams {
  /// Points closer than this to an earlier kept point are merged into it (its rays go to the
  /// kept point). Must be > 0 when absolute; exact duplicates are always merged.
  search::Length merge_radius{0.1, true};
  /// The solid vote goes to the tetrahedron this far behind each point along each ray (> 0).
  search::Length behind{1.0, true};
  /// Triangles with an edge longer than this are removed (0: none removed).
  search::Length max_edge{20.0, true};
  /// Connected components (sharing vertices) of fewer triangles than this are removed (0: none).
  std::size_t min_component_faces = 20;
  /// Weight of Labatut's surface-quality term per facet (>= 0): cutting a facet between two
  /// well-shaped tetrahedra costs up to 2x this; a facet on a densely sampled surface nearly 0.
  double quality_weight = 0.1;
  /// Solid prior of every tetrahedron no ray entered (>= 0): space no camera looked through is
  /// presumed solid, so a hole that no ray crossed is closed.
  double unseen_weight = 0.05;
  /// Refuse (ParameterError) before tetrahedralising when the estimated peak memory
  /// (kBytesPerPoint per merged point) is above this many bytes.
  std::size_t max_memory_bytes = std::size_t{6} << 30;
  /// Threads for the spacing and the rays; the result is the same for any count.
  Parallel parallel{};
};

/// The estimate of peak memory per merged point that max_memory_bytes is checked against
/// (measured: Qhull's facets for ~6.5 tetrahedra per point, the graph, the votes).
inline constexpr std::size_t kBytesPerPoint = 3000;

struct RayMeshTimings {  ///< seconds
  double merge = 0, delaunay = 0, rays = 0, cut = 0, extract = 0, total = 0;
};

struct RayMeshCounts {
  std::size_t input_points = 0;
  std::size_t merged_points = 0;  ///< distinct points after merging (the Delaunay's input)
  std::size_t not_vertices = 0;   ///< merged points Qhull left out of the triangulation
  std::size_t tetrahedra = 0;
  std::size_t hull_facets = 0;  ///< facets on the convex hull (each has an outside cell)
  std::size_t rays = 0;
  std::size_t rays_lost = 0;  ///< walks that stopped on a numerical degeneracy
  std::size_t rays_from_lists = 0, rays_from_attribute = 0, rays_from_nearest = 0;
  std::size_t free_cells = 0, solid_cells = 0;  ///< tetrahedra and outside cells
  std::size_t faces_cut = 0;                    ///< triangles between free and solid cells
  std::size_t removed_long = 0;                 ///< of those, removed for max_edge
  std::size_t removed_small = 0;                ///< removed for min_component_faces
  std::size_t components = 0;                   ///< connected components kept
};

struct RayMeshResult {
  /// The mesh: vertices are merged points (positions only), triangles oriented with their
  /// normal ((b - a) x (c - a)) pointing out of the solid side, into free space.
  std::vector<Eigen::Vector3f> vertices;
  std::vector<std::array<std::uint32_t, 3>> faces;
  double median_spacing = 0;                          ///< of the distinct points, map units
  double merge_radius = 0, behind = 0, max_edge = 0;  ///< resolved, map units
  RayMeshTimings seconds;
  RayMeshCounts counts;
};

/// The mesh of `points` seen from `keyframes` (positions only are used). Throws InputError
/// ("mesh: ...") for fewer than 4 distinct points, coplanar points, non-finite positions, an
/// empty trajectory (no rays) or bad observer indices, and ParameterError for a bad parameter
/// or an input over max_memory_bytes. Deterministic: the same for any parallel.threads.
RayMeshResult ray_cut_mesh(const PointCloud& points, const Observations& observations,
                           const Trajectory& keyframes, const RayMeshParams& params);

}  // namespace slampost::mesh
