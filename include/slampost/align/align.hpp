#pragma once
/// @file align.hpp
/// Trajectory association and alignment with evo's semantics (evo_ape), the study's per-axis
/// scaling, and application of an alignment to a map.
///
/// Conventions: the alignment maps the ESTIMATE into the REFERENCE (ground-truth) frame:
/// y = diag(axis_scale) * (scale * R * x) + t. Distances are plain, in reference units.
#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "slampost/core/error.hpp"
#include "slampost/core/point_cloud.hpp"
#include "slampost/core/trajectory.hpp"

namespace slampost::align {

struct AssociationParams {
  double t_max_diff = 0.01;  ///< seconds; pairs with |dt| <= t_max_diff are kept (evo default)
  double t_offset = 0.0;     ///< seconds added to the estimate's stamps before matching
};

/// Index pairs (ref[i], est[i]). `by_index` when either trajectory has no stamps (KITTI).
struct Association {
  std::vector<std::uint32_t> ref, est;
  bool by_index = false;
  /// The factor the estimate's stamps were multiplied by before matching: 1, or 1e-9 / 1e9 when
  /// one file counts nanoseconds and the other seconds (see associate); `note` says so.
  double est_stamp_scale = 1.0;
  /// Poses of the shorter trajectory whose stamp another pose has too (duplicated poses): each
  /// stamp pairs once; `note` says so.
  std::size_t repeated_stamps = 0;
  std::string note;
  std::size_t size() const { return ref.size(); }
};

/// The factor (1, 1e-9 or 1e9) that brings the estimate's stamps into the reference's unit,
/// found from the two time spans: 1e-9 when the estimate's span is 1e7 to 1e11 times the
/// reference's (nanoseconds against seconds; a trajectory may cover only part of the other) and
/// at least 90 % of its converted stamps fall in the reference's range (widened by t_max_diff,
/// after t_offset); 1e9 the other way round; else 1. The usual case is nanoseconds counted
/// from 0, below the 1e14 above which the readers convert nanoseconds themselves.
double stamp_unit_factor(const Trajectory& ref, const Trajectory& est,
                         const AssociationParams& params);

/// evo's associate_trajectories: for every stamp of the SHORTER trajectory the nearest stamp
/// of the longer one (first on ties), kept when |dt| <= t_max_diff; a long stamp may be used by
/// several short ones. The estimate's stamps are first brought into the reference's unit
/// (stamp_unit_factor). Without stamps: pose i with pose i, equal lengths required.
/// Throws InputError when nothing matches (naming both time ranges and the options to try) or
/// the KITTI lengths differ.
Association associate(const Trajectory& ref, const Trajectory& est,
                      const AssociationParams& params = {});

/// The error for too few associated pairs (`pairs` of `of` possible): both time ranges and the
/// options that fix the usual causes.
InputError few_pairs_error(const Trajectory& ref, const Trajectory& est,
                           const AssociationParams& params, std::size_t pairs, std::size_t of);

enum class Method {
  Sim3,     ///< Umeyama with scale (evo -as)
  SE3,      ///< Umeyama, scale 1 (evo -a)
  PerAxis,  ///< Sim(3) rotation, then one least-squares scale per reference axis (the study's
            ///< Algorithm 2, see docs/ALIGNMENT.md)
  Origin,   ///< first estimated pose onto the first reference pose (evo --align_origin)
  None,     ///< identity
};
std::string_view to_string(Method m);
/// "sim3", "se3", "per-axis", "origin", "none"; throws ParameterError otherwise.
Method method_from_string(std::string_view s);

struct Alignment {
  Method method = Method::None;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  double scale = 1.0;
  Eigen::Vector3d axis_scale = Eigen::Vector3d::Ones();  ///< PerAxis only, else ones

  Eigen::Vector3d apply(const Eigen::Vector3d& p) const {
    return axis_scale.cwiseProduct(scale * (rotation * p)) + translation;
  }
};

/// Umeyama (1991) least squares, x (estimate) -> y (reference), exactly as evo computes it.
/// Throws InputError for fewer than 3 pairs or a degenerate (e.g. collinear) configuration.
Alignment umeyama(const std::vector<Eigen::Vector3d>& x, const std::vector<Eigen::Vector3d>& y,
                  bool with_scale);

struct ApeStats {
  std::size_t pairs = 0;
  double rmse = 0, mean = 0, median = 0, std = 0, min = 0, max = 0;
  std::vector<double> errors;  ///< per pair, plain distances
};

struct AlignParams {
  Method method = Method::Sim3;
  std::size_t n_to_align = 0;  ///< align on the first n pairs only (0 = all); APE uses all
  AssociationParams association;
};

struct AlignResult {
  Association association;
  Alignment alignment;
  ApeStats ape;  ///< translation part of the absolute pose error after alignment
};

AlignResult align_trajectories(const Trajectory& ref, const Trajectory& est,
                               const AlignParams& params = {});

/// The alignment and its error as JSON (what `slampost align --json` prints): the method, the
/// association (index / timestamps), the APE statistics (pairs, rmse, mean, median, std, min,
/// max; metres of the reference), the scale (and per-axis scales for PerAxis), the rotation as
/// three rows and the translation. Per-pair errors are left out.
void to_json(nlohmann::ordered_json& j, const AlignResult& r);

/// Statistics of |ref - A(est)| over the associated pairs (numpy conventions: population std,
/// median of an even count = mean of the two middle values).
ApeStats ape_translation(const Trajectory& ref, const Trajectory& est, const Association& a,
                         const Alignment& al);

/// The map (in the estimate's frame) brought into the reference frame: positions transformed,
/// normals rotated (and, for per-axis scaling, transformed by the inverse transpose and
/// renormalised). Other attributes are unchanged.
PointCloud apply(const Alignment& al, const PointCloud& cloud);
/// Positions transformed; orientations rotated by the alignment's rotation.
Trajectory apply(const Alignment& al, const Trajectory& traj);

}  // namespace slampost::align
