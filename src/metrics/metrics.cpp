#include "slampost/metrics/metrics.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "median.hpp"
#include "slampost/core/error.hpp"
#include "slampost/core/random.hpp"
#include "slampost/search/kdtree.hpp"
#include "slampost/search/mesh_distance.hpp"

namespace slampost::metrics {

void to_json(nlohmann::ordered_json& j, const TauScores& t) {
  j = {{"tau", t.tau}, {"precision", t.precision}, {"recall", t.recall}, {"fscore", t.fscore}};
}

void to_json(nlohmann::ordered_json& j, const EvalResult& r) {
  j = nlohmann::ordered_json::object();
  j["map_points"] = r.map_points;
  j["input_points"] = r.map_points;
  j["reference_points"] = r.reference_points;
  j["reference_triangles"] = r.reference_triangles;
  j["crop"] = r.crop;
  j["reference_diagonal"] = r.reference_diagonal;
  j["accuracy_mean"] = r.accuracy_mean;
  j["accuracy_median"] = r.accuracy_median;
  j["accuracy_rmse"] = r.accuracy_rmse;
  j["accuracy_max"] = r.accuracy_max;
  j["deviation_pct"] = r.deviation_pct;
  j["completeness_mean"] = r.completeness_mean;
  j["completeness_median"] = r.completeness_median;
  j["completeness_max"] = r.completeness_max;
  if (!r.per_tau.empty()) {
    j["tau"] = r.per_tau[0].tau;
    j["precision"] = r.per_tau[0].precision;
    j["recall"] = r.per_tau[0].recall;
    j["fscore"] = r.per_tau[0].fscore;
  }
  j["per_tau"] = r.per_tau;
  j["chamfer"] = r.chamfer;
  j["hausdorff"] = r.hausdorff;
  if (r.has_labels)
    j["labels"] = {{"labelled_outliers", r.labelled_outliers},
                   {"inlier_accuracy_mean", r.inlier_accuracy_mean},
                   {"outlier_accuracy_mean", r.outlier_accuracy_mean}};
}

void from_json(const nlohmann::json& j, TauScores& t) {
  t.tau = j.at("tau").get<double>();
  t.precision = j.at("precision").get<double>();
  t.recall = j.at("recall").get<double>();
  t.fscore = j.at("fscore").get<double>();
}

namespace {

using detail::median_of;

double mesh_spacing(const EvalParams& p) {
  return p.mesh_sample_spacing > 0 ? p.mesh_sample_spacing
                                   : *std::min_element(p.taus.begin(), p.taus.end()) / 2;
}

void check_params(const EvalParams& p) {
  if (p.taus.empty()) throw ParameterError("evaluation: give at least one tau");
  for (double t : p.taus)
    if (!(t > 0) || !std::isfinite(t))
      throw ParameterError("evaluation: tau must be a finite number > 0");
  if (!std::isfinite(p.crop_margin) || p.crop_margin < 0)
    throw ParameterError("evaluation: crop margin must be >= 0");
  if (p.crop == Crop::Trajectory && (!p.trajectory || p.trajectory->empty()))
    throw ParameterError("evaluation: trajectory crop needs a trajectory");
  if (p.crop == Crop::Trajectory && (!std::isfinite(p.crop_distance) || p.crop_distance <= 0))
    throw ParameterError("evaluation: crop distance must be > 0");
}

}  // namespace

struct Reference::Impl {
  const TriangleMesh* mesh = nullptr;
  bool is_mesh = false;
  double sample_spacing = 0;
  std::size_t max_samples = 0;
  std::vector<Eigen::Vector3f> points;  ///< completeness is measured from these (before cropping)
  std::optional<search::MeshDistance> triangles;
  std::optional<search::KdTree> tree;  ///< over `points` (a cloud reference)
};

Reference::Reference(const TriangleMesh& mesh, const EvalParams& p)
    : impl_(std::make_unique<Impl>()) {
  mesh.vertices.validate();
  check_params(p);
  if (mesh.vertices.empty()) throw InputError("evaluation: the reference has no points");
  Impl& r = *impl_;
  r.mesh = &mesh;
  r.is_mesh = !mesh.triangles.empty();
  if (r.is_mesh) {
    r.sample_spacing = mesh_spacing(p);
    r.max_samples = p.max_mesh_samples;
    r.points = sample_mesh_surface(mesh, r.sample_spacing, r.max_samples);
    r.triangles.emplace(mesh);
  } else {
    r.points = mesh.vertices.positions;
    r.tree.emplace(std::span<const Eigen::Vector3f>(r.points));
  }
}
Reference::~Reference() = default;
Reference::Reference(Reference&&) noexcept = default;
Reference& Reference::operator=(Reference&&) noexcept = default;
std::size_t Reference::points() const {
  return impl_->points.size();
}

namespace {

/// Which reference points the crop keeps (every one without a crop), in words in r.crop.
std::vector<char> crop_mask(const PointCloud& map, const std::vector<Eigen::Vector3f>& rp,
                            const EvalParams& p, EvalResult& r) {
  std::vector<char> keep(rp.size(), 1);
  if (p.crop == Crop::MapBox) {
    const BoundingBox bb = bounding_box(map);
    const Eigen::Vector3f m = Eigen::Vector3f::Constant(static_cast<float>(p.crop_margin));
    const Eigen::Vector3f lo = bb.min - m, hi = bb.max + m;
    for (std::size_t i = 0; i < rp.size(); ++i)
      keep[i] = !((rp[i].array() < lo.array()).any() || (rp[i].array() > hi.array()).any());
    r.crop =
        "reference cropped to the map's bounding box grown by " + std::to_string(p.crop_margin);
  } else if (p.crop == Crop::Trajectory) {
    std::vector<Eigen::Vector3f> cams;
    for (const auto& c : p.trajectory->positions) cams.push_back(c.cast<float>());
    const search::KdTree t(cams);
    const double d2max = p.crop_distance * p.crop_distance;
    p.parallel.for_range(rp.size(), 1024, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        std::uint32_t idx;
        double d2;
        t.nearest(rp[i], &idx, &d2);
        keep[i] = d2 <= d2max;
      }
    });
    r.crop =
        "reference cropped to within " + std::to_string(p.crop_distance) + " of the trajectory";
  } else {
    r.crop = "none";
  }
  return keep;
}

/// Accuracy (map -> reference) of every map point: the exact point-triangle distance to the
/// whole mesh, or the distance to the nearest *kept* reference point of a cloud (the full tree
/// searched with the crop's mask: the same value as a tree over the cropped points).
void accuracy_phase(const PointCloud& map, const Reference::Impl& ref,
                    const std::vector<char>& keep, bool cropped, const EvalParams& p,
                    EvalResult& r) {
  r.accuracy.assign(map.size(), 0.0);
  if (ref.is_mesh) {
    p.parallel.for_range(map.size(), 256, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i)
        r.accuracy[i] = ref.triangles->distance(map.positions[i].cast<double>());
    });
    return;
  }
  p.parallel.for_range(map.size(), 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t idx;
      double d2 = 0;
      if (cropped)
        ref.tree->nearest_where(map.positions[i], keep, &idx, &d2);
      else
        ref.tree->nearest(map.positions[i], &idx, &d2);
      r.accuracy[i] = std::sqrt(d2);
    }
  });
}

/// The means, medians, maxima, per-tau scores and labels from the per-point distances
/// (sequential reductions: identical for any thread count).
void summarize(const PointCloud& map, const EvalParams& p, EvalResult& r) {
  double s = 0, sq = 0;
  for (double a : r.accuracy) {
    s += a;
    sq += a * a;
    r.accuracy_max = std::max(r.accuracy_max, a);
  }
  r.accuracy_mean = s / static_cast<double>(map.size());
  r.accuracy_rmse = std::sqrt(sq / static_cast<double>(map.size()));
  // The two medians (selections on copies) concurrently.
  p.parallel.invoke([&] { r.accuracy_median = median_of(r.accuracy); },
                    [&] { r.completeness_median = median_of(r.completeness); });
  r.deviation_pct = r.reference_diagonal > 0 ? 100.0 * r.accuracy_mean / r.reference_diagonal : 0.0;
  double c = 0;
  for (double x : r.completeness) {
    c += x;
    r.completeness_max = std::max(r.completeness_max, x);
  }
  const std::size_t nref = r.completeness.size();
  r.completeness_mean = c / static_cast<double>(nref);
  for (double tau : p.taus) {
    TauScores ts;
    ts.tau = tau;
    std::size_t a = 0, b = 0;
    for (double x : r.accuracy) a += x <= tau;
    for (double x : r.completeness) b += x <= tau;
    ts.precision = static_cast<double>(a) / static_cast<double>(map.size());
    ts.recall = static_cast<double>(b) / static_cast<double>(nref);
    ts.fscore = ts.precision + ts.recall > 0
                    ? 2 * ts.precision * ts.recall / (ts.precision + ts.recall)
                    : 0.0;
    r.per_tau.push_back(ts);
  }
  r.chamfer = r.accuracy_mean + r.completeness_mean;
  r.hausdorff = std::max(r.accuracy_max, r.completeness_max);
  if (const Attribute* lab = map.find_attribute(p.label_attribute)) {
    r.has_labels = true;
    double si = 0, so = 0;
    std::size_t ni = 0;
    for (std::size_t i = 0; i < map.size(); ++i) {
      if (lab->values[i] != 0) {
        ++r.labelled_outliers;
        so += r.accuracy[i];
      } else {
        ++ni;
        si += r.accuracy[i];
      }
    }
    r.inlier_accuracy_mean = ni ? si / static_cast<double>(ni) : 0.0;
    r.outlier_accuracy_mean =
        r.labelled_outliers ? so / static_cast<double>(r.labelled_outliers) : 0.0;
  }
}

}  // namespace

EvalResult evaluate(const PointCloud& map, const Reference& reference, const EvalParams& p) {
  map.validate();  // attributes as long as the positions (InputError otherwise)
  const auto t0 = std::chrono::steady_clock::now();
  check_params(p);
  const Reference::Impl& ref = *reference.impl_;
  if (ref.is_mesh &&
      (mesh_spacing(p) != ref.sample_spacing || p.max_mesh_samples != ref.max_samples))
    throw ParameterError(
        "evaluation: the reference was sampled for other parameters (taus or mesh sample spacing)");
  if (map.empty()) throw InputError("evaluation: the map has no points");
  EvalResult r;
  r.map_points = map.size();
  r.reference_triangles = ref.mesh->triangles.size();

  // Reference points for completeness (cloud points, or mesh samples), then the crop.
  const std::vector<char> keep = crop_mask(map, ref.points, p, r);
  std::vector<Eigen::Vector3f> rp;
  rp.reserve(ref.points.size());
  for (std::size_t i = 0; i < ref.points.size(); ++i)
    if (keep[i]) rp.push_back(ref.points[i]);
  if (rp.empty())
    throw InputError("evaluation: no reference points left after cropping (" + r.crop + ")");
  r.reference_points = rp.size();
  {
    PointCloud rc;
    rc.positions = rp;
    r.reference_diagonal = bounding_box(rc).diagonal();
  }
  if (!(r.reference_diagonal > 0))
    throw InputError("evaluation: every reference point (" + std::to_string(rp.size()) + ", " +
                     r.crop +
                     ") lies at one position: its bounding-box diagonal is 0, so deviation % "
                     "(accuracy over the diagonal) is undefined");
  // The map's tree (one thread) is built while the accuracy phase runs on the others.
  std::optional<search::KdTree> map_tree;
  p.parallel.invoke([&] { map_tree.emplace(map); },
                    [&] { accuracy_phase(map, ref, keep, rp.size() != ref.points.size(), p, r); });
  // Completeness: reference -> map.
  r.completeness.assign(rp.size(), 0.0);
  p.parallel.for_range(rp.size(), 1024, [&](std::size_t b, std::size_t e) {
    for (std::size_t i = b; i < e; ++i) {
      std::uint32_t idx;
      double d2;
      map_tree->nearest(rp[i], &idx, &d2);
      r.completeness[i] = std::sqrt(d2);
    }
  });
  summarize(map, p, r);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

EvalResult evaluate(const PointCloud& map, const TriangleMesh& ref, const EvalParams& p) {
  const auto t0 = std::chrono::steady_clock::now();
  check_params(p);
  if (map.empty()) {
    map.validate();
    throw InputError("evaluation: the map has no points");
  }
  EvalResult r = evaluate(map, Reference(ref, p), p);
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

}  // namespace slampost::metrics
