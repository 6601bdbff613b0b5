#pragma once
/// @file mls.hpp
/// Moving least squares (MLS) smoothing and upsampling with the semantics of PCL's
/// pcl::MovingLeastSquares (1.13), made deterministic and guarded.
///
/// Per input point p (docs/UPSAMPLING.md has the details and every difference from PCL):
///  - neighbours: every point within `search_radius` of p, p itself INCLUDED, distances
///    compared exactly (|q - p| <= R, in double);
///  - fewer than 3 neighbours: no fit ("unfitted"); PCL drops the point, see MlsParams::unfitted;
///  - plane: centroid of the neighbours and the eigenvector of the smallest eigenvalue of their
///    covariance; curvature = lambda_min / (lambda_0 + lambda_1 + lambda_2) (no unit);
///    the fit origin ("mean") is p projected onto that plane;
///  - order > 1 and at least (order+1)(order+2)/2 neighbours: a height polynomial over the
///    plane's (u, v) frame, weighted least squares with weights exp(-d^2 / R^2), d = distance
///    of the neighbour from the fit origin;
///  - projection of a point onto the fit: None (onto the plane), Simple (the polynomial's
///    height at the point's (u, v)), Orthogonal (Newton iteration to the closest point).
/// Normals are unoriented (their sign is arbitrary, as in PCL) and of unit length.
///
/// Output order: the outputs of input point 0, then those of point 1, ... (voxel-grid dilation:
/// voxels in (x, y, z) lexicographic order). The result is identical for any thread count; the
/// random-uniform-density samples come from a generator seeded per input point from `seed`.
#include <cstddef>
#include <cstdint>
#include <limits>
#include <nlohmann/json_fwd.hpp>
#include <string_view>
#include <vector>

#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"

namespace slampost::upsample {

enum class Projection { None, Simple, Orthogonal };
enum class Method { None, SampleLocalPlane, RandomUniformDensity, VoxelGridDilation };
/// What happens to an input point that has no fit (fewer than 3 neighbours, or a degenerate
/// neighbourhood such as coincident points): Drop it (PCL) or Keep it once, unchanged
/// (zero normal, curvature 0).
enum class Unfitted { Drop, Keep };
/// When the output would exceed max_output_points: Fail (throw ParameterError before the
/// output is allocated) or Cap (thin the output evenly to exactly max_output_points points;
/// voxel-grid dilation also stops dilating before the voxel set exceeds the limit).
enum class OutputLimit { Fail, Cap };

std::string_view to_string(Projection p);
std::string_view to_string(Method m);
/// "none", "simple", "orthogonal"; throws ParameterError listing the allowed values.
Projection projection_from_string(std::string_view s);
/// "none", "sample-local-plane", "random-uniform-density", "voxel-grid-dilation".
Method method_from_string(std::string_view s);

/// Which points are neighbours: Exact (|q - p| <= R, in double from the float coordinates: the
/// slampost convention) or PclFloat (PCL/FLANN: the squared distance accumulated in float,
/// strictly below float(R^2)). They differ only for points at the radius to within float
/// rounding, which quantised depth scans do contain.
enum class RadiusRule { Exact, PclFloat };

/// Marks a guard-rail length as "use the default" (the search radius).
inline constexpr double kAuto = -1.0;

struct MlsParams {
  double search_radius = 0.0;  ///< R (units), > 0: neighbourhood and Gaussian weight scale
  RadiusRule radius_rule = RadiusRule::Exact;
  int order = 2;  ///< polynomial order, 0..3 (0 and 1: plane only)
  /// A fit needs at least this many points within R, the point itself included (>= 3; PCL: 3).
  /// Fewer: the point is unfitted (no outputs; voxel-grid dilation skips the voxels nearest to
  /// it). Raising it keeps an isolated point, often a false match, from growing a blob on the
  /// plane through itself and two or three others.
  std::size_t min_neighbors = 3;
  Projection projection = Projection::Simple;
  Method method = Method::None;

  double upsampling_radius = 0.0;  ///< SampleLocalPlane: disc radius a (units), > 0
  double upsampling_step = 0.0;    ///< SampleLocalPlane: grid step s (units), > 0
  int point_density = 0;           ///< RandomUniformDensity: desired points within R, > 0
  double voxel_size = 0.0;         ///< VoxelGridDilation: voxel edge (units), > 0
  int dilation_iterations = 0;     ///< VoxelGridDilation: dilation passes, >= 0
  std::uint64_t seed = 0;          ///< RandomUniformDensity samples

  bool compute_normals = false;  ///< output normals and a "curvature" attribute (float)
  Unfitted unfitted = Unfitted::Drop;

  // Guard rails (PCL has none). Each one's effect is counted in MlsResult.
  std::size_t max_output_points = 20'000'000;  ///< the upsampler stages' max_points
  OutputLimit output_limit = OutputLimit::Fail;
  /// Outputs outside the input's bounding box grown by this margin (units) are dropped.
  /// kAuto = search_radius; +infinity disables.
  double bounds_margin = kAuto;
  /// A polynomial projection whose height above the fit plane exceeds this (units) is replaced
  /// by the projection onto the plane (a runaway extrapolation). kAuto = search_radius;
  /// +infinity disables.
  double max_height = kAuto;

  Parallel parallel;
};

/// Guard rails off, PCL's radius rule, PCL's behaviour everywhere (parity tests, comparisons).
MlsParams pcl_compatible(MlsParams p);

struct MlsResult {
  /// The output: positions; colours and attributes copied from each output's source input
  /// point; normals and the "curvature" attribute when compute_normals. Input normals are not
  /// carried over (they do not hold for moved or new points).
  PointCloud cloud;
  std::vector<std::uint32_t> source;  ///< per output point: the input point whose fit made it

  std::size_t input_points = 0;
  std::size_t fitted = 0;              ///< inputs with a plane fit
  std::size_t polynomial_fits = 0;     ///< ... of which with a height polynomial
  std::size_t unfitted = 0;            ///< inputs with fewer than 3 neighbours
  std::size_t degenerate = 0;          ///< inputs with >= 3 neighbours but no plane (coincident)
  std::size_t failed_polynomials = 0;  ///< polynomial systems that were singular (plane used)
  std::size_t kept_unfitted = 0;       ///< unfitted/degenerate inputs output unchanged (Keep)
  std::size_t voxels = 0;              ///< VoxelGridDilation: voxels after dilation
  int dilation_iterations_done = 0;    ///< VoxelGridDilation: < requested when capped
  std::size_t dropped_outside_bounds = 0;
  std::size_t height_limited = 0;  ///< projections replaced by the plane projection
  std::size_t capped = 0;          ///< outputs removed by OutputLimit::Cap
  double bounds_margin = 0.0;      ///< the margins actually used (units)
  double max_height = 0.0;

  struct Seconds {
    double fit = 0.0;       ///< neighbour search and surface fits
    double upsample = 0.0;  ///< sample generation and projection
    double total = 0.0;
  } seconds;
};

/// Runs MLS on `cloud` (non-finite points must have been removed; the readers do). Throws
/// ParameterError for invalid parameters (with the parameter's name and the allowed range) or
/// when the output would exceed max_output_points with OutputLimit::Fail.
MlsResult mls(const PointCloud& cloud, const MlsParams& params);

/// What an MLS run did, as JSON (the figures `slampost upsample --json` prints): input_points,
/// output_points, unfitted_points; "fits" (fitted, polynomial, unfitted, degenerate,
/// failed_polynomials, kept_unfitted); "guard_rails" (capped, bounds_margin and max_height in
/// units or "off", dropped_outside_bounds, height_limited; voxels and iterations_done after a
/// voxel-grid dilation); "seconds" (fit, upsample, total). The cloud is left out.
void to_json(nlohmann::ordered_json& j, const MlsResult& r);

/// The number of (u, v) samples SampleLocalPlane makes per fitted point, exactly as PCL's loop
/// `for (float u = -a; u <= a; u += s)` (float accumulation) with u^2 + v^2 < a^2.
std::size_t sample_local_plane_count(double upsampling_radius, double step);

}  // namespace slampost::upsample
