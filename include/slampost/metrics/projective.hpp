#pragma once
/// @file projective.hpp
/// The study's own deviation (its Algorithm 1): projective correspondences between the map and
/// the ground truth, image by image, beside the nearest-neighbour metrics of metrics.hpp.
///
/// For every keyframe (a camera -> world pose in the reference's frame, core/camera.hpp's pinhole
/// model):
///  1. the reference's visible surface per pixel: a depth image of the reference points, each a
///     disc of radius `splat_radius` x the reference spacing on its tangent plane (the plane of
///     least variance of it and its 11 nearest other points); a pixel whose centre's ray meets a
///     disc gets the depth where it does, the nearest winning (the pixel a point falls in gets
///     its own depth when the ray misses its disc);
///  2. the map points that project into the image in front of the camera and are not hidden
///     behind that surface: depth <= reference depth x (1 + depth_tolerance);
///  3. per pixel with both, one correspondence: the visible map point nearest in depth (ties: the
///     lower index; or every visible map point, PixelMatch::Every) and the ground-truth point of
///     the pixel, its centre's ray at the reference's depth (as a ground-truth depth image gives
///     it);
///  4. D = ground truth - map point, per coordinate (x, y, z of the reference frame).
/// A map point seen by several keyframes gives one correspondence in each; all are pooled.
/// Reported: |Dx|, |Dy|, |Dz| and |D| (mean, median, RMSE), the deviation % of each (100 x the
/// mean / the diagonal of the reference points' bounding box, as EvalResult::deviation_pct
/// without a crop), and the share of map points that found at least one correspondence.
/// Distances are plain (not squared), in the reference's units. Definitions: docs/METRICS.md.
/// Deterministic: keyframes are processed independently and pooled in keyframe order.
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "slampost/core/camera.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"

namespace slampost::metrics {

/// Which visible map points of a pixel are matched with its ground-truth point.
enum class PixelMatch {
  /// The nearest in depth (what a depth image of the map shows; the study's "the map point that
  /// projects there"). In a dense noisy map the nearest of several points lies in front of the
  /// surface: the deviation grows with the points per pixel at equal noise (docs/METRICS.md).
  Nearest,
  Every,  ///< every one (no choice among them, so no bias with density)
};
/// "nearest", "every"; ParameterError otherwise.
PixelMatch pixel_match_from_string(const std::string& s);
const char* to_string(PixelMatch m);

struct ProjectiveParams {
  PinholeCamera camera;
  PixelMatch match = PixelMatch::Nearest;
  /// A map point is hidden in a pixel (no correspondence there) when its depth exceeds the
  /// reference's depth by more than this fraction of it. Relative, so it holds at any scale.
  double depth_tolerance = 0.05;
  /// Radius of a reference point's disc, in reference spacings (> 0). Measured on fr2-desk's
  /// area-uniform reference against its exact mesh (docs/METRICS.md): 2.5 leaves 0.6 % of the
  /// pixels uncovered and 0.6 % seeing through to a surface behind, and gives 94 % of them
  /// within 5 % of the mesh's depth; the splatting time grows with its square.
  double splat_radius = 2.5;
  /// The reference spacing (reference units); 0 = the median distance from a reference point to
  /// its nearest other point.
  double reference_spacing = 0.0;
  /// Depth images are kept for all keyframes (4 bytes a pixel) when they fit in this many bytes,
  /// else made again for every evaluation.
  std::size_t max_cache_bytes = std::size_t{1} << 30;
  /// False: the medians are left 0 and no correspondence is kept (the sums are taken as they
  /// come), which saves memory and time where only the means are used (the sweep's rows).
  bool medians = true;
  Parallel parallel;
};

/// Per coordinate: index 0, 1, 2 = x, y, z of the reference frame; 3 = the norm |D|.
using AxisFigures = std::array<double, 4>;

struct ProjectiveResult {
  PixelMatch match = PixelMatch::Nearest;  ///< as asked for
  std::size_t keyframes = 0;
  std::size_t map_points = 0;
  std::size_t correspondences = 0;
  std::size_t matched_map_points = 0;  ///< map points with at least one correspondence
  double matched_share = 0;            ///< matched_map_points / map_points
  double reference_diagonal = 0;       ///< the deviation's denominator (see evaluate_projective)
  AxisFigures mean_abs{}, median_abs{}, rmse{}, deviation_pct{};
  double seconds = 0;
};

/// {"match", "keyframes", "correspondences", "matched_map_points", "matched_share", "mean_abs": [x,
/// y, z, norm], "median_abs", "rmse", "deviation_pct", "seconds"}: the one serialisation (eval
/// --json, process' summary).
void to_json(nlohmann::ordered_json& j, const ProjectiveResult& r);

/// The reference seen from the keyframes, prepared once for many maps: the depth images (kept
/// when they fit ProjectiveParams::max_cache_bytes). Throws ParameterError for a bad camera or
/// parameters, InputError for an empty reference or no keyframes.
class ProjectiveReference {
 public:
  ProjectiveReference(const std::vector<Eigen::Vector3f>& reference, const Trajectory& keyframes,
                      const ProjectiveParams& params);
  ~ProjectiveReference();
  ProjectiveReference(ProjectiveReference&&) noexcept;
  ProjectiveReference& operator=(ProjectiveReference&&) noexcept;
  double spacing() const;  ///< the reference spacing used
  bool cached() const;     ///< whether the depth images are kept
  /// Keyframe k's depth image (row-major, `camera.width` per row; +inf where no reference point
  /// is seen), made now when not cached.
  std::vector<float> depth_image(std::size_t k) const;
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  friend ProjectiveResult evaluate_projective(const PointCloud&, const ProjectiveReference&,
                                              double);
};

/// The correspondences of `map` (in the reference's frame) with the prepared reference. The
/// parameters are the reference's. An empty map gives zero correspondences. `diagonal` > 0
/// replaces the reference's bounding-box diagonal in the deviation % (to share the denominator
/// of a cropped EvalResult::deviation_pct).
ProjectiveResult evaluate_projective(const PointCloud& map, const ProjectiveReference& reference,
                                     double diagonal = 0);

}  // namespace slampost::metrics
