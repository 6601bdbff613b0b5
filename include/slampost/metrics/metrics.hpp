#pragma once
/// @file metrics.hpp
/// Map quality against a reference (a dense cloud or a triangle mesh): accuracy, deviation %,
/// completeness, precision/recall/F-score at thresholds tau (Tanks and Temples), Chamfer and
/// Hausdorff distances. All distances are plain (not squared), in the map's units, which must
/// be the reference's (align the map first). Definitions: docs/METRICS.md.
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "slampost/core/mesh_sampling.hpp"
#include "slampost/core/parallel.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"

namespace slampost::metrics {

enum class Crop {
  None,
  MapBox,      ///< reference points inside the map's bounding box grown by `crop_margin`
  Trajectory,  ///< reference points within `crop_distance` of a trajectory position
};

struct EvalParams {
  std::vector<double> taus = {0.05};  ///< thresholds for precision/recall/F-score (> 0)
  Crop crop = Crop::None;
  double crop_margin = 0.0;
  double crop_distance = 0.0;
  const Trajectory* trajectory = nullptr;  ///< for Crop::Trajectory
  /// Mesh references are sampled (area-uniform, deterministic) for completeness at this
  /// spacing; 0 = min(taus) / 2. At most max_mesh_samples samples.
  double mesh_sample_spacing = 0.0;
  std::size_t max_mesh_samples = 2'000'000;
  std::string label_attribute = "is_outlier";  ///< ground-truth outlier labels, if present
  Parallel parallel;
};

struct TauScores {
  double tau = 0, precision = 0, recall = 0, fscore = 0;
};
/// {"tau", "precision", "recall", "fscore"}: the one serialisation of TauScores (eval, process'
/// summary, the sweep's rows). A vector of them converts to a JSON array.
void to_json(nlohmann::ordered_json& j, const TauScores& t);
/// The inverse (throws nlohmann::json's exceptions for a missing key or a wrong type).
void from_json(const nlohmann::json& j, TauScores& t);

struct EvalResult {
  std::size_t map_points = 0;
  std::size_t reference_points = 0;     ///< points completeness is measured from (after crop)
  std::size_t reference_triangles = 0;  ///< 0 for a cloud reference
  std::string crop;                     ///< what was cropped, in words
  double reference_diagonal = 0;        ///< of the (cropped) reference bounding box
  double accuracy_mean = 0, accuracy_median = 0, accuracy_rmse = 0, accuracy_max = 0;
  double deviation_pct = 0;  ///< 100 * accuracy_mean / reference_diagonal
  double completeness_mean = 0, completeness_median = 0, completeness_max = 0;
  std::vector<TauScores> per_tau;
  double chamfer = 0;    ///< accuracy_mean + completeness_mean
  double hausdorff = 0;  ///< max(accuracy_max, completeness_max)
  /// Present when the map carries label_attribute: labelled outliers among the map points and
  /// the mean accuracy of each class.
  bool has_labels = false;
  std::size_t labelled_outliers = 0;
  double inlier_accuracy_mean = 0, outlier_accuracy_mean = 0;
  std::vector<double> accuracy;      ///< per map point
  std::vector<double> completeness;  ///< per reference point
  double seconds = 0;
};

/// A reference prepared once for many evaluations (the sweep, the raw and final maps of
/// `process`): its search structure (a kd-tree over the points, or the triangles' bounding-volume
/// hierarchy) and, for a mesh, the surface samples completeness is measured from.
/// evaluate(map, Reference(mesh, params), params) gives exactly evaluate(map, mesh, params):
/// with a crop, a cloud's accuracy searches the full tree for the nearest *kept* point (tested).
/// The mesh must outlive the Reference.
/// The figures of an evaluation as JSON (what `slampost eval --json` prints): counts, the crop,
/// accuracy and completeness (mean, median, max; accuracy RMSE), deviation %, the first tau's
/// precision / recall / F-score and every tau's, Chamfer, Hausdorff, and the labelled-outlier
/// figures when the map has labels. Per-point distances are left out.
void to_json(nlohmann::ordered_json& j, const EvalResult& r);

class Reference {
 public:
  /// `params` sets the mesh sample spacing (mesh_sample_spacing, else min(taus) / 2) and limit;
  /// evaluations must use the same. Throws InputError for an empty reference.
  Reference(const TriangleMesh& mesh, const EvalParams& params);
  ~Reference();
  Reference(Reference&&) noexcept;
  Reference& operator=(Reference&&) noexcept;
  std::size_t points() const;  ///< reference points (cloud points or mesh samples), before crops
  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
  friend EvalResult evaluate(const PointCloud&, const Reference&, const EvalParams&);
};

/// Throws ParameterError for bad taus/crop parameters and InputError for an empty map or
/// reference (also after cropping).
EvalResult evaluate(const PointCloud& map, const TriangleMesh& reference,
                    const EvalParams& params = {});
EvalResult evaluate(const PointCloud& map, const Reference& reference, const EvalParams& params);

/// Deterministic area-uniform samples of a mesh's surface (core/mesh_sampling.hpp).
using slampost::sample_mesh_surface;

}  // namespace slampost::metrics
